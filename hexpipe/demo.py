"""`make demo` / `hexpipe demo`: the whole pipeline on built-in defaults, in a few minutes.

build-terrain rocky -> export the shipped rocky policy to ONNX (parity checked) -> run it on the
sim backend for 30 s recording MCAP -> inspect the recording -> compare it against sim ->
print where the report is. Each stage is the real `hexpipe` command, run as a subprocess, so what
the demo shows is exactly what a user types. Everything goes under OUT (default runs/demo/).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.rule import Rule

from hexpipe.errors import HexpipeError


def _stages(out: Path, model: Path, terrain: str, seconds: float) -> list[tuple[str, list]]:
    onnx = out / "policy.onnx"
    return [
        ("build the terrain", ["build-terrain", terrain, "--out", str(out / "terrain")]),
        ("export the shipped policy to ONNX (parity vs torch)",
         ["export", str(model), "--out", str(onnx), "--terrain", terrain]),
        (f"run it on the sim backend for {seconds:g} s, recording MCAP",
         ["run", "--backend", "sim", "--policy", str(onnx), "--terrain",
          str(out / "terrain" / "scene.xml"), "--duration", str(seconds), "--record",
          str(out / "run.mcap"), "--fast", "--force"]),  # the demo's own recording: a re-run replaces it
        ("inspect the recording", ["inspect", str(out / "run.mcap")]),
        ("compare the recording against sim",
         ["compare", str(out / "run.mcap"), "--terrain", str(out / "terrain" / "scene.xml"),
          "--out", str(out / "compare")]),
    ]


def run(out: Path = Path("runs/demo"), model: Path = Path("models/rocky"),
        terrain: str = "rocky", seconds: float = 30.0) -> Path:
    console = Console()
    if not (Path(model) / "policy.zip").is_file():
        raise HexpipeError(f"no shipped policy at '{model}/policy.zip'; train one with "
                           f"`hexpipe train --terrain {terrain}` or pass --model")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stages = _stages(out, Path(model), terrain, seconds)
    start = time.perf_counter()
    for k, (title, args) in enumerate(stages, 1):
        console.print(Rule(f"[bold]{k}/{len(stages)}[/] {title}"))
        console.print(f"[dim]$ hexpipe {' '.join(args)}[/]")
        result = subprocess.run([sys.executable, "-m", "hexpipe.cli", *args])
        if result.returncode != 0:
            raise HexpipeError(f"demo stage {k} ({title}) failed with exit code "
                               f"{result.returncode}; see its message above")
    report = out / "compare" / "report.html"
    console.print(Rule("[bold green]done"))
    console.print(f"pipeline finished in {time.perf_counter() - start:.0f} s")
    console.print(f"report:    {report}")
    console.print(f"metrics:   {out / 'compare' / 'metrics.json'}")
    console.print(f"recording: {out / 'run.mcap'}  (open it in Foxglove / PlotJuggler)")
    return report


def main() -> None:  # `python -m hexpipe.demo`
    try:
        run()
    except HexpipeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
