"""How far the observed yaw strays from the true heading change, per attitude input (the
open-loop CPG, `robot` sensor preset, LX bus, estimated velocity, held-out terrain seeds).
Usage: .venv/bin/python scripts/heading_drift.py [--terrain rocky] [--episodes 3] [--episode-s 20]
Prints per mode and episode: mean and final |yaw error| [rad], the bias estimate and the true
bias [rad/s] (docs/method.md "Heading-relative attitude")."""

from __future__ import annotations

import argparse
import math

import numpy as np

from hexpipe.sim.env import HexapodCPGEnv


def yaw(q) -> float:
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--terrain", default="rocky")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--episode-s", type=float, default=20.0)
    args = ap.parse_args()
    for mode in ("quat", "heading_relative"):
        env = HexapodCPGEnv(args.terrain, episode_s=args.episode_s, config={"sensors": {
            "preset": "robot", "bus": "lx115200", "lin_vel_source": "estimated",
            "attitude_obs": mode}})
        for ep in range(args.episodes):
            obs, _ = env.reset(seed=ep, options={"terrain_seed": 900000 + ep})
            y0, errs = yaw(env.data.qpos[3:7]), []
            done = False
            while not done:
                obs, _, term, trunc, _ = env.step(np.zeros(2))
                true = yaw(env.data.qpos[3:7]) - y0
                errs.append(abs((yaw(obs[:4]) - true + math.pi) % (2 * math.pi) - math.pi))
                done = term or trunc
            print(f"{mode:17s} episode {ep}: |yaw error| mean {np.mean(errs):.3f} final "
                  f"{errs[-1]:.3f} rad; bias estimate {np.round(env.pipeline.gyro_bias, 4)} "
                  f"true {np.round(env.robot._imu_bias[:3], 4)} rad/s")
        env.close()


if __name__ == "__main__":
    main()
