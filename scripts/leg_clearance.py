"""Closest approach of adjacent legs (their collision geoms) while a model walks: the sim lets
legs pass through each other (they collide only with the ground), so a gait shape with a longer
hip stroke is checked here. Runs the policy, then a sustained full turn command each way.

    .venv/bin/python scripts/leg_clearance.py models/rocky --terrain rocky
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
import yaml

from hexpipe.robot.names import LEGS
from hexpipe.runtime.policy import OnnxPolicy
from hexpipe.sim.env import HexapodCPGEnv

ADJACENT = (("LF", "LM"), ("LM", "LR"), ("RF", "RM"), ("RM", "RR"))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("--terrain", default="rocky")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--terrain-seed", type=int, default=900000)
    args = ap.parse_args(argv)
    env_cfg = yaml.safe_load((args.model / "config.yaml").read_text())["resolved_env"]
    env = HexapodCPGEnv(config={**env_cfg, "terrain": args.terrain, "episode_s": 60.0,
                                "randomization": {"enabled": False}})
    policy = OnnxPolicy(args.model / "policy.onnx")
    m = env.model
    geoms: dict[str, list[int]] = {}
    for g in range(m.ngeom):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
        leg = [n for n in LEGS if n in body.upper()]
        if m.geom_contype[g] and not m.geom_conaffinity[g] and leg:
            geoms.setdefault(leg[0], []).append(g)
    for label, action in (("policy", None), ("turn a1=+1", np.array([0.0, 1.0])),
                          ("turn a1=-1", np.array([0.0, -1.0]))):
        obs, _ = env.reset(seed=0, options={"terrain_seed": args.terrain_seed})
        closest = {pair: np.inf for pair in ADJACENT}
        for _ in range(args.steps):
            obs, *_ = env.step(policy(obs) if action is None else action)
            for pair in ADJACENT:
                for g1 in geoms[pair[0]]:
                    for g2 in geoms[pair[1]]:
                        closest[pair] = min(closest[pair],
                                            mujoco.mj_geomDistance(m, env.data, g1, g2, 0.3, None))
        print(f"{label}: " + ", ".join(f"{a}-{b} {1000 * v:.1f} mm"
                                       for (a, b), v in closest.items()))


if __name__ == "__main__":
    main()
