"""`hexpipe export` stage: SB3 model -> policy.onnx (+ TensorRT engine or device bundle).

Writes, for `--out models/rocky/policy.onnx`:
  policy.onnx            opset 13, obs [1, 46] -> action [1, 2], metadata hexpipe.* inside
  policy.onnx.json       parity report + metadata (the config that produced it)
  policy.engine          (--format tensorrt, where trtexec exists) verified TensorRT engine
  policy_tensorrt/       (--format tensorrt) build_engine.sh, verify_engine.py, saved inputs
                         and reference outputs: build and verify on the robot
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from hexpipe import jsonio
from hexpipe.errors import HexpipeError

FORMATS = ("onnx", "tensorrt")


def default_out_path(model: Path) -> Path:
    """models/rocky -> models/rocky/policy.onnx; foo.zip -> foo.onnx."""
    return model / "policy.onnx" if model.is_dir() else model.with_suffix(".onnx")


def run(model: str | Path, fmt: str = "onnx", out: str | Path | None = None, fp16: bool = False,
        rollout_obs: str | Path | None = None, terrain: str | None = None, n_obs: int = 1000,
        seed: int = 0, console: Any | None = None) -> dict:
    """Export MODEL, print the report, return it (see the module docstring for the files)."""
    from rich.console import Console

    console = console or Console(soft_wrap=True)  # long paths stay on one line
    _check_options(fmt, fp16, n_obs)
    model = Path(model)
    out_path = Path(out) if out is not None else default_out_path(model)
    if out_path.suffix == ".engine":
        out_path = out_path.with_suffix(".onnx")
    from hexpipe.export.onnx_export import export_onnx_with_data

    with console.status("exporting") as status:
        report, inputs, outputs = export_onnx_with_data(
            model, out_path, rollout_obs=rollout_obs, terrain=terrain, n_random=n_obs,
            n_rollout=n_obs, seed=seed, progress=lambda msg: status.update(msg))
        if fmt == "tensorrt":
            status.update("TensorRT")
            _add_tensorrt(report, out_path, inputs, outputs, fp16)
    print_report(report, console)
    return report


def _check_options(fmt: str, fp16: bool, n_obs: int) -> None:
    if fmt not in FORMATS:
        raise HexpipeError(f"--format {fmt!r} is unknown; use one of {', '.join(FORMATS)}")
    if fp16 and fmt != "tensorrt":
        raise HexpipeError("--fp16 applies to TensorRT engines; add --format tensorrt")
    if n_obs < 1000:
        raise HexpipeError(f"--n-obs {n_obs} is too few; parity needs >= 1000 per source")


def _add_tensorrt(report: dict, onnx_path: Path, inputs, outputs, fp16: bool) -> None:
    """The TensorRT bundle (and engine where trtexec exists) into `report` and its JSON."""
    report["tensorrt"] = _tensorrt(onnx_path, inputs, outputs, fp16, report)
    Path(report["report_json"]).write_text(
        jsonio.dumps({k: v for k, v in report.items() if k != "report_json"}, indent=2,
                     sort_keys=True, default=str) + "\n")


def run_open_loop(model: str | Path | None, config: str | Path | None, fmt: str = "onnx",
                  out: str | Path | None = None, fp16: bool = False,
                  rollout_obs: str | Path | None = None, terrain: str | None = None,
                  n_obs: int = 1000, seed: int = 0, console: Any | None = None) -> dict:
    """`hexpipe export --open-loop --config CFG --out F.onnx`: the open-loop CPG behind CFG's
    heading hold as a policy file (hexpipe.export.open_loop), its TensorRT bundle with
    --format tensorrt."""
    from rich.console import Console

    from hexpipe.export.open_loop import export_open_loop

    console = console or Console(soft_wrap=True)
    if model is not None:
        raise HexpipeError("--open-loop exports no MODEL; drop it (the open loop comes from "
                           "--config)")
    if config is None or out is None:
        raise HexpipeError("--open-loop needs --config FILE (e.g. models/low-grass/"
                           "tuned_cpg.yaml) and --out FILE.onnx")
    if rollout_obs is not None or terrain is not None:
        raise HexpipeError("--rollout-obs and --terrain choose a policy's parity observations; "
                           "drop them for --open-loop (its action is 0 for every observation)")
    _check_options(fmt, fp16, n_obs)
    out_path = Path(out)
    report, inputs, outputs = export_open_loop(config, out_path, n_random=n_obs, seed=seed)
    if fmt == "tensorrt":
        _add_tensorrt(report, out_path, inputs, outputs, fp16)
    print_report(report, console)
    return report


def _tensorrt(onnx_path: Path, inputs, outputs, fp16: bool, report: dict) -> dict:
    """Bundle always; engine + verification too where trtexec exists."""
    from hexpipe import __version__
    from hexpipe.export import tensorrt

    bundle = onnx_path.with_name(onnx_path.stem + "_tensorrt")
    tmp = bundle.with_name(f".{bundle.name}.tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        info = tensorrt.write_bundle(onnx_path, tmp, inputs, outputs, fp16,
                                     report["source_sha256"], __version__)
        if bundle.exists():
            shutil.rmtree(bundle)
        tmp.rename(bundle)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    info["bundle_dir"] = str(bundle)
    info["fp16"] = fp16
    info["tolerance"] = tensorrt.TOL_FP16 if fp16 else tensorrt.TOL_FP32
    trtexec = tensorrt.find_trtexec()
    info["trtexec"] = trtexec
    if trtexec is None:
        info["engine"] = None
        info["status"] = (f"trtexec not found here: wrote the device bundle; on the robot run "
                          f"`bash {bundle.name}/build_engine.sh` to build and verify the engine")
        return info
    engine = onnx_path.with_suffix(".engine")
    verify = tensorrt.build_and_verify(trtexec, bundle, engine, fp16)
    info["engine"] = str(engine)
    info["verify"] = verify
    if not verify.get("ok"):
        engine.unlink(missing_ok=True)
        raise HexpipeError(f"TensorRT engine parity failed ({verify.get('max_abs_diff', '?')} > "
                           f"{info['tolerance']}); see {bundle / 'verify_report.json'}")
    info["status"] = f"engine built and verified ({verify.get('backend')})"
    return info


def print_report(report: dict, console: Any) -> None:
    """The parity report as a table people read."""
    from rich.table import Table

    console.print(f"[bold]{report['onnx']}[/]  ({report['algorithm']}, "
                  f"opset {report['graph']['opset']}, shapes {report['graph']['shapes']}, "
                  f"source sha256 {report['source_sha256'][:16]}...)")
    parity = report.get("parity")
    if parity:
        table = Table(title="parity: onnxruntime vs "
                      + parity.get("reference", "torch (SB3 predict, deterministic)"))
        for col in ("source", "n", "max |diff|", "mean |diff|", "action range"):
            table.add_column(col)
        for kind, src in parity["sources"].items():
            table.add_row(kind, str(src["n"]), f"{src['max_abs_diff']:.2e}",
                          f"{src['mean_abs_diff']:.2e}",
                          f"[{src['action_range'][0]:.3f}, {src['action_range'][1]:.3f}]")
        console.print(table)
        for kind, src in parity["sources"].items():
            console.print(f"  {kind}: {src['detail']}")
        verdict = "[green]OK[/]" if parity["ok"] else "[red]FAIL[/]"
        console.print(f"parity {verdict}: max |diff| {parity['max_abs_diff']:.2e} <= "
                      f"{parity['tolerance']:g} on {parity['n']} observations; rollout source: "
                      f"{parity['rollout_source']}")
        for note in parity["notes"]:
            console.print(f"  note: {note}")
    for note in report.get("defaults_used", []):
        console.print(f"  default: {note}")
    trt = report.get("tensorrt")
    if trt:
        console.print(f"TensorRT ({'FP16' if trt['fp16'] else 'FP32'}, tol {trt['tolerance']:g}):"
                      f" {trt['status']}")
        console.print(f"  bundle: {trt['bundle_dir']}")
    console.print(f"report: {report['report_json']}")
