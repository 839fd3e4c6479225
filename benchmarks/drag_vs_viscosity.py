"""Per-body drag (hexpipe.sim.drag.DragField, what a course uses) against MuJoCo's global
viscosity (what a single tall-grass scene uses), on the same tall-grass scene.

1. Forces: the generalized force of the drag against MuJoCo's `qfrc_fluid` at random states.
2. Behaviour: the same episodes (same seeds, open-loop CPG and, when given, a policy) with
   viscosity 3 Pa*s vs viscosity 0 + a uniform 3 Pa*s DragField; speed, reward, path and
   joint torques compared.
3. Cost: env steps per second of both (ratio; same run, same machine).

    PYTHONPATH=. python benchmarks/drag_vs_viscosity.py [--policy models/tall-grass] [--seconds 20]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def force_check(model, n: int = 50) -> float:
    import mujoco

    from hexpipe.sim.drag import DragField

    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    mu = float(model.opt.viscosity)
    field = DragField(np.array([0.0]), np.array([mu]))
    field.bind(model)
    worst = 0.0
    for _ in range(n):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[:2] += rng.uniform(-1, 1, 2)
        data.qvel[:] = rng.normal(0.0, 1.0, model.nv)
        mujoco.mj_forward(model, data)
        ref = data.qfrc_fluid.copy()
        f = field.forces(data)
        q = np.zeros(model.nv)
        for b in range(1, model.nbody):
            mujoco.mj_applyFT(model, data, f[b - 1, 0:3].copy(), f[b - 1, 3:6].copy(),
                              data.xipos[b].copy(), b, q)
        worst = max(worst, float(np.abs(q - ref).max() / max(np.abs(ref).max(), 1e-12)))
    return worst


def episode(env, act, seed: int):
    obs, _ = env.reset(seed=seed)
    xs, rewards, torques = [env.unwrapped.data.qpos[:3].copy()], [], []
    start = time.perf_counter()
    done = False
    while not done:
        action = np.zeros(2, np.float32) if act is None else act(obs)
        obs, r, term, trunc, info = env.step(action)
        xs.append(env.unwrapped.data.qpos[:3].copy())
        rewards.append(r)
        torques.append(env.unwrapped.data.actuator_force.copy())
        done = term or trunc
    wall = time.perf_counter() - start
    return np.array(xs), np.array(rewards), np.array(torques), wall, bool(info["fell"])


def make_env(seconds: float, use_field: bool, env_config: dict, scale: float = 1.0):
    from hexpipe.config import merge
    from hexpipe.sim.drag import DragField
    from hexpipe.sim.env import HexapodCPGEnv

    cfg = merge({k: v for k, v in env_config.items() if k != "terrain"},
                {"terrain": "tall-grass", "episode_s": seconds,
                 "randomization": {"enabled": False}})
    env = HexapodCPGEnv(config=cfg)
    env.unwrapped.model.opt.viscosity *= scale
    mu = float(env.unwrapped.model.opt.viscosity)
    if use_field:
        env.unwrapped.model.opt.viscosity = 0.0
        env.unwrapped.robot.drag = DragField(np.array([0.0]), np.array([mu]))
    return env, mu


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default=None)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--episodes", type=int, default=3)
    args = ap.parse_args()
    from hexpipe.analysis.rollout import load_policy

    loaded = load_policy(args.policy)
    base, mu = make_env(args.seconds, False, loaded.env_config)
    field, _ = make_env(args.seconds, True, loaded.env_config)
    # The chaos floor: MuJoCo's viscosity against itself with the drag 0.1 % larger.
    nudged, _ = make_env(args.seconds, False, loaded.env_config, scale=1.001)
    out = {"viscosity_pa_s": mu, "force_rel_error_max": force_check(base.unwrapped.model),
           "policy": loaded.source, "episodes": []}
    walls = {"viscosity": 0.0, "field": 0.0}
    for k in range(args.episodes):
        a = episode(base, loaded.act, seed=k)
        b = episode(field, loaded.act, seed=k)
        c = episode(nudged, loaded.act, seed=k)
        walls["viscosity"] += a[3]
        walls["field"] += b[3]
        n = min(len(a[0]), len(b[0]))
        dur = args.seconds
        row = {
            "seed": k,
            "speed_viscosity": float((a[0][-1, 0] - a[0][0, 0]) / dur),
            "speed_field": float((b[0][-1, 0] - b[0][0, 0]) / dur),
            "reward_viscosity": float(a[1].sum()), "reward_field": float(b[1].sum()),
            "final_xy_gap_m": float(np.linalg.norm(a[0][n - 1, :2] - b[0][n - 1, :2])),
            "path_rms_gap_m": float(np.sqrt(np.mean(np.sum((a[0][:n, :2] - b[0][:n, :2]) ** 2,
                                                          axis=1)))),
            "floor_final_xy_gap_m": float(np.linalg.norm(a[0][-1, :2] - c[0][-1, :2])),
            "floor_path_rms_gap_m": float(np.sqrt(np.mean(np.sum(
                (a[0][:n, :2] - c[0][:n, :2]) ** 2, axis=1)))) if len(c[0]) >= n else None,
            "reward_nudged": float(c[1].sum()),
            "torque_rms_viscosity": float(np.sqrt(np.mean(a[2] ** 2))),
            "torque_rms_field": float(np.sqrt(np.mean(b[2] ** 2))),
            "fell": [a[4], b[4]],
        }
        out["episodes"].append(row)
    rows = out["episodes"]
    out["mean_speed_viscosity"] = float(np.mean([r["speed_viscosity"] for r in rows]))
    out["mean_speed_field"] = float(np.mean([r["speed_field"] for r in rows]))
    out["mean_speed_rel_diff"] = (out["mean_speed_field"] - out["mean_speed_viscosity"]) / \
        out["mean_speed_viscosity"]
    out["mean_reward_viscosity"] = float(np.mean([r["reward_viscosity"] for r in rows]))
    out["mean_reward_field"] = float(np.mean([r["reward_field"] for r in rows]))
    for key in ("path_rms_gap_m", "final_xy_gap_m", "floor_path_rms_gap_m",
                "floor_final_xy_gap_m"):
        out["mean_" + key] = float(np.mean([r[key] for r in rows if r[key] is not None]))
    out["mean_abs_reward_gap_field"] = float(np.mean([abs(r["reward_field"] - r[
        "reward_viscosity"]) for r in rows]))
    out["mean_abs_reward_gap_floor"] = float(np.mean([abs(r["reward_nudged"] - r[
        "reward_viscosity"]) for r in rows]))
    out["step_time_ratio_field_over_viscosity"] = walls["field"] / walls["viscosity"]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
