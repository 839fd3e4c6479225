"""What `hexpipe eval --video` costs: wall time of a filmed episode against the same episode
unfilmed, in one run, per terrain.

Reference: the open-loop episode's env steps (`HexapodCPG-v0`, robot defaults) without the
renderer. Filmed: the same episode with `analysis.video.EpisodeVideo` at 320x240 and 25 fps
into an MP4 (render + caption + H.264 encode; a frame every 2 policy steps). Reports the time
per frame, frames per second of rendering and the ratio filmed / plain; the MP4 size too.
Wall time (perf_counter): software GL (llvmpipe) renders on threads of its own.
Run: MUJOCO_GL=egl .venv/bin/python benchmarks/bench_video.py [--seconds 4] [--terrain rocky]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

import hexpipe.sim  # noqa: E402,F401  (registers the env ids)
from hexpipe.analysis import video as vid  # noqa: E402
from hexpipe.analysis.rollout import load_policy, run_episode  # noqa: E402


def bench(terrain: str, seconds: float, fmt: str) -> dict:
    env = gym.make("hexpipe/HexapodCPG-v0", terrain=terrain, randomization=False,
                   episode_s=seconds)
    policy = load_policy(None)
    run_episode(env, policy, seed=0, terrain_seed=900_000)  # warm: terrain built, caches hot
    t = time.perf_counter()
    run_episode(env, policy, seed=0, terrain_seed=900_000)
    plain_s = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"walk.{fmt}"
        t = time.perf_counter()
        with vid.VideoWriter(path) as writer:
            recorder = vid.EpisodeVideo(writer)
            run_episode(env, policy, seed=0, terrain_seed=900_000, video=recorder)
            recorder.close()
        filmed_s = time.perf_counter() - t
        size = path.stat().st_size
    env.close()
    per_frame = (filmed_s - plain_s) / writer.frames
    return {"terrain": terrain, "format": fmt, "episode_s": seconds, "frames": writer.frames,
            "plain_wall_s": plain_s, "filmed_wall_s": filmed_s,
            "ratio_filmed_over_plain": filmed_s / plain_s, "ms_per_frame": 1e3 * per_frame,
            "render_fps": 1.0 / per_frame if per_frame > 0 else None, "bytes": size,
            "load_avg": os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--terrain", action="append")
    parser.add_argument("--format", default="mp4", choices=("mp4", "gif"))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    vid.check_gl()
    rows = [bench(t, args.seconds, args.format) for t in args.terrain or ("flat", "tall-grass")]
    for r in rows:
        print(f"{r['terrain']:<11} {r['format']}: {r['frames']} frames, plain {r['plain_wall_s']:.2f} s,"
              f" filmed {r['filmed_wall_s']:.2f} s (x{r['ratio_filmed_over_plain']:.2f}), "
              f"{r['ms_per_frame']:.0f} ms/frame, {r['bytes'] / 1e3:.0f} kB, "
              f"load {r['load_avg']:.1f}")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
