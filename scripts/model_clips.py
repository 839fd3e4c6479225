"""Write models/<terrain>/walk.gif: a few seconds of each shipped policy walking, for
models/README.md (GitHub shows GIFs inline), and walk.json beside it (frames, size, the
policy's sha256). Run it after reshipping a model, then `scripts/models_readme.py`.

Each clip is `hexpipe eval --policy models/<terrain> --episodes 1 --sensing robot --episode-s
SECONDS --video models/<terrain>/walk.gif`: the first held-out terrain seed (900000), nominal
physics, the robot's sensing, a walking start; follow camera, SIZE pixels at FPS frames per
second of sim time.

Usage: MUJOCO_GL=egl .venv/bin/python scripts/model_clips.py [--models models] [--terrain rocky]
       [--seconds 4] [--fps 10] [--size 320x240]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

CLIP_NAME = "walk.gif"
CLIP_S = 4.0  # [s] of sim time
CLIP_FPS = 10.0  # --video renders 25; 10 keeps a 4 s tall-grass GIF under 1 MB (12.5: 1.05 MB)
CLIP_SIZE = (320, 240)


def model_dirs(models: Path, terrains: list[str] | None) -> list[Path]:
    found = sorted(p for p in models.iterdir() if (p / "policy.zip").is_file())
    if terrains:
        found = [p for p in found if p.name in terrains]
        missing = sorted(set(terrains) - {p.name for p in found})
        if missing:
            raise SystemExit(f"error: no model folder with a policy.zip for {', '.join(missing)}"
                             f" under {models}")
    return found


def make_clip(model: Path, seconds: float, fps: float, size: tuple[int, int],
              name: str = CLIP_NAME) -> dict:
    """Render one model's clip; returns the eval's video record (+ wall seconds)."""
    from hexpipe.stages import eval as stage

    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hexpipe-clip-") as tmp:
        m = stage.run(model.name, model, False, episodes=1, seed=0, out=Path(tmp),
                      episode_s=seconds, progress=sys.stderr.isatty(), sensing="robot",
                      video=model / name, video_fps=fps, video_size=size)
    record = {**m["video"], "path": f"{model.name}/{name}", "episode_s": seconds,
              "terrain_seed": m["per_episode"][0]["terrain_seed"], "sensing": "robot",
              "start": "walking", "policy": Path(m["policy"]).name,
              "policy_sha256": m["policy_sha256"]}
    # beside the clip: which policy it shows (tests/test_video.py refuses a stale clip)
    (model / (Path(name).stem + ".json")).write_text(json.dumps(record, indent=2) + "\n")
    return {**record, "wall_s": time.perf_counter() - t,
            "mean_forward_speed": m["mean_forward_speed"]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", type=Path, default=Path("models"))
    parser.add_argument("--terrain", action="append", help="only this model (repeatable)")
    parser.add_argument("--seconds", type=float, default=CLIP_S)
    parser.add_argument("--fps", type=float, default=CLIP_FPS)
    parser.add_argument("--size", default=f"{CLIP_SIZE[0]}x{CLIP_SIZE[1]}", help="WxH pixels")
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise SystemExit(f"error: --size {args.size!r} is not WIDTHxHEIGHT, e.g. 320x240") from None
    if not (16 <= width <= 1920 and 16 <= height <= 1080 and 0 < args.seconds <= 60
            and 1 <= args.fps <= 60):
        raise SystemExit("error: allowed: --size 16x16 .. 1920x1080, --seconds 0 .. 60, "
                         "--fps 1 .. 60")
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported
    from hexpipe.errors import HexpipeError

    for model in model_dirs(args.models, args.terrain):
        try:
            v = make_clip(model, args.seconds, args.fps, (width, height))
        except HexpipeError as exc:
            raise SystemExit(f"error: {model}: {exc}") from None
        print(f"{v['path']}: {v['frames']} frames {v['size'][0]}x{v['size'][1]} at "
              f"{v['fps']:g} fps, {v['bytes'] / 1e6:.2f} MB, {v['wall_s']:.0f} s wall "
              f"(speed {v['mean_forward_speed']:.3f} m/s)")


if __name__ == "__main__":
    main()
