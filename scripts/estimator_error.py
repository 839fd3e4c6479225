"""Body-velocity estimator error against ground truth (docs/method.md "Body-velocity estimator").

Each row: a terrain and a driver (the open-loop CPG or the shipped policy of that terrain, with
its action filter), nominal physics, the robot's sensing (`robot` preset, LX bus round-robin,
`lin_vel_source: estimated`), `--episode-s` episodes on held-out terrain seeds. The error is the
observation's body-x velocity (what the policy sees: `BodyVelocityEstimator`, IMU prediction +
stance-leg odometry) minus the true body-x velocity (the torso's world velocity rotated into the
body frame), from t = 1 s on (the estimator's start-up excluded); once with the shipped estimator
and once with slip rejection (`estimator.slip_tol_mps`, item 2's foot-velocity consistency).
Beside it, the mean body-x world velocity of the feet the CPG calls stance and that touch the
ground (MuJoCo's own foot velocity): leg odometry assumes it is 0, and the bias follows it.
Rocky terrain seed 0 (the demo's, `make demo`) is its own row.

    PYTHONPATH=. python scripts/estimator_error.py [--episodes 3] [--episode-s 10] \
        [--slip-tol 0.05] [--out docs/estimator_error.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import yaml

TERRAINS = ("low-grass", "rocky", "tall-grass")
MODELS = Path("models")


def _env(terrain: str, base: dict, episode_s: float, slip_tol: float):
    from hexpipe.config import merge
    from hexpipe.sim.env import HexapodCPGEnv
    from hexpipe.stages.eval_env import eval_env_config

    base = merge(base, {"estimator": {"slip_tol_mps": float(slip_tol)}})
    cfg = eval_env_config(base, terrain, episode_s,
                          {"preset": "robot", "bus": "lx115200", "lin_vel_source": "estimated"})
    return HexapodCPGEnv(config=cfg)


def stance_feet_vx_mps(env, rot: np.ndarray) -> list[float]:
    """Body-x world velocity [m/s] of each foot the CPG calls stance that touches something.

    Leg odometry assumes a stance foot is static in the world; this is how far that holds in
    the sim (a foot site's velocity, MuJoCo's own, not the estimator's)."""
    import mujoco

    from hexpipe.robot.names import FOOT_SITES

    m, d = env.model, env.data
    touching = set(m.geom_bodyid[d.contact.geom.ravel()].tolist())  # bodies of every contact
    stance = env._stance_mask()
    vel6 = np.zeros(6)
    out = []
    for leg, site in enumerate(FOOT_SITES):
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        if stance[leg] and int(m.site_bodyid[sid]) in touching:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, vel6, 0)
            out.append(float(rot[:, 0] @ vel6[3:]))  # world linear velocity along body x
    return out


def episode_error(env, policy, seed: int, terrain_seed: int) -> dict:
    """(estimate - truth) of body-x velocity over one episode after 1 s, and the mean body-x
    velocity of the stance feet on the ground over the same steps."""
    from hexpipe.control.estimator import quat_to_matrix

    obs, _ = env.reset(seed=seed, options={"terrain_seed": terrain_seed})
    est, true, t, feet = [], [], [], []
    zero = np.zeros(2, dtype=np.float32)
    for _ in range(env.max_steps):
        action = zero if policy is None else policy(obs)
        obs, _, term, trunc, _ = env.step(action)
        truth = env.truth()
        rot = quat_to_matrix(truth["quat_wxyz"])
        est.append(float(obs[4]))  # the observation's lin_vel_body.x
        true.append(float(rot[:, 0] @ truth["lin_vel_world_mps"]))  # body x axis in the world
        t.append(truth["t_s"])
        if truth["t_s"] >= t[0] + 1.0 - 1e-9:
            feet.extend(stance_feet_vx_mps(env, rot))
        if term or trunc:
            break
    est, true, t = np.array(est), np.array(true), np.array(t)
    keep = t >= t[0] + 1.0
    err = est[keep] - true[keep]
    return {"true_mps": float(true[keep].mean()), "bias_mps": float(err.mean()),
            "rmse_mps": float(np.sqrt(np.mean(err ** 2))), "n": int(keep.sum()),
            "stance_foot_vx_mps": float(np.mean(feet)) if feet else float("nan"),
            "n_feet": len(feet)}


def driver(terrain: str, who: str):
    """The model's env (its resolved env, terrain left out) and its ONNX policy, or None for the
    open-loop CPG."""
    from hexpipe.runtime.policy import OnnxPolicy

    folder = MODELS / terrain
    config = yaml.safe_load((folder / "config.yaml").read_text())
    base = {k: v for k, v in config["resolved_env"].items() if k != "terrain"}
    return base, (OnnxPolicy(folder / "policy.onnx") if who == "policy" else None)


def pooled_error(terrain: str, base: dict, policy, seeds: list[int], episode_s: float,
                 slip_tol: float, prepare=None) -> tuple[dict, list[dict]]:
    """`episode_error` over `seeds`, pooled by step count; `prepare(env)` may change the env
    first (scripts/estimator_stance_study.py). Returns the pooled error and the episodes."""
    env = _env(terrain, base, episode_s, slip_tol)
    if prepare is not None:
        prepare(env)
    eps = [episode_error(env, policy, k, s) for k, s in enumerate(seeds)]
    env.close()
    n = sum(e["n"] for e in eps)
    return {"true_mps": sum(e["true_mps"] * e["n"] for e in eps) / n,
            "bias_mps": sum(e["bias_mps"] * e["n"] for e in eps) / n,
            "rmse_mps": float(np.sqrt(sum(e["rmse_mps"] ** 2 * e["n"] for e in eps) / n))}, eps


def row(terrain: str, who: str, seeds: list[int], episode_s: float, slip_tol: float) -> dict:
    base, policy = driver(terrain, who)
    out = {"terrain": terrain, "driver": who, "terrain_seeds": seeds}
    for name, tol in (("shipped", 0.0), ("slip_rejection", slip_tol)):
        pooled, eps = pooled_error(terrain, base, policy, seeds, episode_s, tol)
        out[name] = {"slip_tol_mps": tol, **pooled}
        if tol == 0.0:
            nf = sum(e["n_feet"] for e in eps)
            out[name]["stance_foot_vx_mps"] = (
                sum(e["stance_foot_vx_mps"] * e["n_feet"] for e in eps if e["n_feet"]) / nf
                if nf else None)
    return out


def main() -> None:
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--episode-s", type=float, default=10.0)
    parser.add_argument("--slip-tol", type=float, default=0.05)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    held = [EVAL_TERRAIN_SEED_BASE + k for k in range(args.episodes)]
    rows = [row(t, who, held, args.episode_s, args.slip_tol)
            for t in TERRAINS for who in ("open-loop", "policy")]
    rows.append(row("rocky", "policy", [0], args.episode_s, args.slip_tol))  # the demo's seed
    print("| terrain (terrain seeds), driver | true speed [m/s] | bias [m/s] | RMSE [m/s] | "
          f"slip rejection (tol {args.slip_tol} m/s): bias / RMSE | stance feet on the ground: "
          "body-x velocity [m/s] |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        s, j = r["shipped"], r["slip_rejection"]
        seeds = r["terrain_seeds"]
        label = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"{seeds[0]}"
        print(f"| {r['terrain']} ({label}), {r['driver']} | {s['true_mps']:.3f} | "
              f"{s['bias_mps']:+.3f} | {s['rmse_mps']:.3f} | {j['bias_mps']:+.3f} / "
              f"{j['rmse_mps']:.3f} | {s['stance_foot_vx_mps']:+.3f} |")
    if args.out:
        args.out.write_text(json.dumps({"episodes": args.episodes, "episode_s": args.episode_s,
                                        "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
