"""Where and why a policy stalls on rough ground (docs/method.md "Stalls").

Runs `hexpipe eval`'s own episodes (the same env, policy loader, seeds and nominal physics, the
robot's sensing, walking start) and watches each one: a stall is a stretch of at least
`--min-stall-s` where the torso's trailing 1.5 s forward speed (ground truth) is below
`--stall-mps`. For each stall it reports what the policy saw (the estimator's body-x
velocity, the observation's obs[4]) against the truth, the torso height, and which leg touches
something during its swing (the CPG's phase) with the mean contact normal: a mostly horizontal
normal is a foot against a rock face, a vertical one a foot scuffing or slipping on a top.

`--burst-lift F` re-runs every episode that stalled with an oracle recovery: 1 s into the
stall (ground truth picks the moment: this asks whether a higher step *can* free the robot,
not whether it can be detected), the CPG's knee lift x F for `--burst-s`, then back.

    PYTHONPATH=. python scripts/stall_study.py --policy models/rocky --terrain rocky \
        --seed 0 --episodes 10 [--burst-lift 1.3] [--out docs/stall_study.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

TRAILING_S = 1.5  # the stall's speed window [s]
# over the ground at least this fast during a "stall" along the start heading: it walks, but the
# other way (it turned) [m/s]
TURNED_MPS = 0.05


def trailing_speed_mps(x_m: np.ndarray, dt_s: float, window_s: float = TRAILING_S) -> np.ndarray:
    """(x[t] - x[t - window]) / window, shorter at the start [m/s]."""
    n = max(1, int(round(window_s / dt_s)))
    x = np.asarray(x_m, dtype=float)
    back = np.maximum(np.arange(len(x)) - n, 0)
    span = np.maximum(np.arange(len(x)) - back, 1) * dt_s
    return (x - x[back]) / span


def stall_events(x_m: np.ndarray, dt_s: float, stall_mps: float = 0.03,
                 min_stall_s: float = 1.0, skip_s: float = 2.0) -> list[tuple[int, int]]:
    """[start, end) tick ranges where the trailing speed stays below `stall_mps` for at least
    `min_stall_s`, ignoring the first `skip_s` (the window is not full yet)."""
    slow = trailing_speed_mps(x_m, dt_s) < stall_mps
    slow[: int(round(skip_s / dt_s))] = False
    events, k = [], 0
    while k < len(slow):
        if slow[k]:
            j = k
            while j < len(slow) and slow[j]:
                j += 1
            if (j - k) * dt_s >= min_stall_s:
                events.append((k, j))
            k = j
        else:
            k += 1
    return events


class Watcher:
    """`run_episode`'s per-step hook (the video interface: begin, step): what the robot
    touches, what the estimator says, and (optionally) an oracle knee-lift burst."""

    def __init__(self, burst_at_tick: int | None = None, burst_ticks: int = 0,
                 lift: float = 1.0) -> None:
        self.burst_at, self.burst_ticks, self.lift = burst_at_tick, burst_ticks, lift

    def begin(self, env, _title: str) -> None:
        import mujoco

        from hexpipe.robot.names import LEGS

        u = env.unwrapped
        self.x, self.v_true, self.v_est, self.z, self.swing, self.touch = [], [], [], [], [], []
        self.xy, self.yaw = [], []
        tibia = {mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_tibia"): i
                 for i, leg in enumerate(LEGS)}
        self._leg_of_body = np.full(u.model.nbody, -1)
        for body, leg in tibia.items():
            self._leg_of_body[body] = leg
        self._mapping = u.cpg.mapping
        self._k = 0

    def step(self, env) -> None:
        from hexpipe.control.estimator import quat_to_matrix

        u = env.unwrapped
        d = u.data
        rot = quat_to_matrix(d.qpos[3:7])
        self.x.append(float(d.qpos[0]))
        self.xy.append(d.qpos[0:2].copy())
        self.yaw.append(float(np.arctan2(rot[1, 0], rot[0, 0])))
        self.v_true.append(float(rot[:, 0] @ d.qvel[0:3]))
        self.v_est.append(float(u.pipeline.lin_vel[0]))
        self.z.append(float(d.qpos[2]))
        self.swing.append(~u._stance_mask())
        normals = np.full((6, 3), np.nan)
        for c in d.contact[: d.ncon]:
            for g in (c.geom1, c.geom2):
                leg = self._leg_of_body[u.model.geom_bodyid[g]]
                if leg >= 0:
                    normals[leg] = np.abs(c.frame[:3])  # the sign depends on the geom order
        self.touch.append(normals)
        self._k += 1
        if self.burst_at is not None:
            if self._k == self.burst_at:
                u.cpg.set_mapping(dataclasses.replace(
                    self._mapping, knee_lift_rad=self._mapping.knee_lift_rad * self.lift))
            elif self._k == self.burst_at + self.burst_ticks:
                u.cpg.set_mapping(self._mapping)


def describe(w: Watcher, start: int, end: int, dt_s: float) -> dict:
    """One stall event's numbers (ticks [start, end) of the watcher's arrays)."""
    from hexpipe.robot.names import LEGS

    swing = np.array(w.swing[start:end])
    touch = np.array(w.touch[start:end])
    touching = ~np.isnan(touch[:, :, 0])
    share = (swing & touching).sum(0) / np.maximum(swing.sum(0), 1)
    leg = int(np.argmax(share))
    sel = swing[:, leg] & touching[:, leg]
    normal = touch[sel, leg].mean(0) if sel.any() else np.full(3, np.nan)
    horizontal = float(np.hypot(normal[0], normal[1]))
    xy = np.asarray(w.xy)
    ground = float(np.linalg.norm(xy[end - 1] - xy[start]) / max((end - 1 - start) * dt_s, dt_s))
    if ground >= TURNED_MPS:
        kind = "turned away (walks, not along the start heading)"
    elif share[leg] >= 0.3 and horizontal > 0.5:
        kind = "stuck: a foot against a rock face"
    else:
        kind = "stuck: feet slipping or scuffing (no rock face)"
    return {"start_s": round(start * dt_s, 2), "duration_s": round((end - start) * dt_s, 2),
            "ground_speed_mps": ground,
            "heading_deg": float(np.degrees(np.mean(w.yaw[start:end]) - w.yaw[0])),
            "true_mps": float(np.mean(w.v_true[start:end])),
            "estimate_mps": float(np.mean(w.v_est[start:end])),
            "torso_z_m": float(np.mean(w.z[start:end])),
            "swing_contact_share": {LEGS[i]: round(float(share[i]), 2) for i in range(6)},
            "worst_leg": LEGS[leg], "worst_leg_normal_abs": [round(float(v), 2) for v in normal],
            "kind": kind}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", type=Path, default=Path("models/rocky"))
    ap.add_argument("--terrain", default="rocky")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--episode-s", type=float, default=20.0)
    ap.add_argument("--stall-mps", type=float, default=0.03)
    ap.add_argument("--min-stall-s", type=float, default=1.0)
    ap.add_argument("--burst-lift", type=float, default=None)
    ap.add_argument("--burst-s", type=float, default=3.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    import gymnasium as gym

    import hexpipe.sim  # noqa: F401 - registers the envs
    from hexpipe.analysis.rollout import load_policy, run_episode
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE
    from hexpipe.stages.eval import SENSING
    from hexpipe.stages.eval_env import eval_env_config

    loaded = load_policy(args.policy)
    cfg = eval_env_config(loaded.env_config, args.terrain, args.episode_s,
                          {**SENSING["robot"], "preset": "robot"})
    dt = cfg.control.policy_dt_s
    env = gym.make("hexpipe/HexapodCPG-v0", config=cfg,
                   max_episode_steps=int(round(cfg.episode_s / dt)))
    rows = []
    for k in range(args.episodes):
        seed, terrain_seed = args.seed + k, EVAL_TERRAIN_SEED_BASE + args.seed + k
        w = Watcher()
        run_episode(env, loaded, seed=seed, terrain_seed=terrain_seed, start="walking", video=w)
        x = np.array(w.x)
        row = {"terrain_seed": terrain_seed, "speed_mps": float((x[-1] - x[0]) / (len(x) * dt)),
               "stalls": [describe(w, a, b, dt) for a, b in
                          stall_events(x, dt, args.stall_mps, args.min_stall_s)]}
        if args.burst_lift and row["stalls"]:
            first = row["stalls"][0]
            at = int(round((first["start_s"] + 1.0) / dt))
            wb = Watcher(at, int(round(args.burst_s / dt)), args.burst_lift)
            run_episode(env, loaded, seed=seed, terrain_seed=terrain_seed, start="walking",
                        video=wb)
            xb = np.array(wb.x)
            after = min(at + int(round(args.burst_s / dt)), len(x) - 1, len(xb) - 1)
            row["burst"] = {"lift_scale": args.burst_lift, "at_s": round(at * dt, 2),
                            "x_end_of_burst_m": [round(float(x[after]), 3),
                                                 round(float(xb[after]), 3)],
                            "speed_mps": [row["speed_mps"],
                                          float((xb[-1] - xb[0]) / (len(xb) * dt))]}
        rows.append(row)
        print(f"{terrain_seed}: {row['speed_mps']:.3f} m/s, {len(row['stalls'])} stall(s)",
              flush=True)
    env.close()
    print("\n| terrain seed | speed [m/s] | stall: start / length [s] | over the ground [m/s], "
          "heading [deg] | body-x: true / estimate [m/s] | torso z [m] | worst swing leg "
          "(share, abs normal) | kind | burst: x at its end, speed (without -> with) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        for s in r["stalls"]:
            b = r.get("burst")
            bt = (f"{b['x_end_of_burst_m'][0]:.2f} -> {b['x_end_of_burst_m'][1]:.2f} m, "
                  f"{b['speed_mps'][0]:.3f} -> {b['speed_mps'][1]:.3f}") if b else "-"
            print(f"| {r['terrain_seed']} | {r['speed_mps']:.3f} | {s['start_s']:.1f} / "
                  f"{s['duration_s']:.1f} | {s['ground_speed_mps']:.3f}, {s['heading_deg']:+.0f} | "
                  f"{s['true_mps']:.3f} / {s['estimate_mps']:.3f} | "
                  f"{s['torso_z_m']:.3f} | {s['worst_leg']} ({s['swing_contact_share'][s['worst_leg']]:.2f}, "
                  f"{s['worst_leg_normal_abs']}) | {s['kind']} | {bt} |")
    if args.out:
        out = {"command": "PYTHONPATH=. python scripts/stall_study.py " + " ".join(
                   f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                   if v is not None and k != "out") + f" --out {args.out}",
               "policy_sha256": loaded.sha256, "episodes": rows}
        args.out.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
