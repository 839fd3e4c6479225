"""Stage `hexpipe eval`: deterministic episodes on held-out terrain seeds -> metrics + plots.

Writes OUT/metrics.json (the paper's metrics, aggregated over episodes at the top level, per
episode under `per_episode`, plus the resolved config and the policy's sha256) and OUT/speed.png
(paper Fig. 15), OUT/stability.png (Figs. 16-18), OUT/path.png (Figs. 19-21).
Physics are nominal (no randomization): the point is to compare policies on equal footing.
"""

from __future__ import annotations

from pathlib import Path

from hexpipe import jsonio
from hexpipe.errors import HexpipeError
from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE


def run(terrain: str, policy: Path | None, open_loop: bool, episodes: int = 5, seed: int = 0,
        out: Path | None = None, episode_s: float | None = 20.0, progress: bool = True,
        params: Path | None = None, sensors: str | None = None) -> dict:
    from hexpipe.stages import eval_course

    if eval_course.is_course_terrain(terrain):  # a mixed-terrain course (issue 14)
        return eval_course.run(terrain, policy, open_loop, episodes, seed, out, episode_s,
                               progress, params, sensors)
    if episode_s is None:
        episode_s = 20.0
    import gymnasium as gym

    import hexpipe
    import hexpipe.sim  # noqa: F401  (registers the env ids)
    from hexpipe.analysis.metrics import aggregate, trajectory_metrics
    from hexpipe.analysis.plots import plot_path_topview, plot_speed, plot_stability
    from hexpipe.analysis.rollout import heightmap, load_policy, run_episode
    from hexpipe.config import merge, to_dict
    from hexpipe.sim.env import resolve_config
    from hexpipe.terrain.names import resolve_name

    if open_loop == (policy is not None):
        raise HexpipeError("give exactly one of --policy PATH or --open-loop")
    if episodes < 1:
        raise HexpipeError(f"--episodes must be >= 1, got {episodes}")
    if episode_s <= 0:
        raise HexpipeError(f"--episode-s must be positive, got {episode_s}")
    if not 0 <= seed < 2**32 - episodes:
        raise HexpipeError(f"--seed = {seed} is out of range; allowed: 0 .. 2^32-1 (minus "
                           "--episodes)")
    from hexpipe.guards import route_mujoco_warnings

    route_mujoco_warnings()
    fixed = None
    if params is not None:  # e.g. hexpipe calibrate's calibration.yaml
        from hexpipe.sim.params import load_params

        fixed = load_params(params)
    terrain = resolve_name(terrain)
    loaded = load_policy(policy)
    base_env = {k: v for k, v in loaded.env_config.items() if k not in ("terrain",)}
    overrides: dict = {"terrain": terrain, "episode_s": episode_s,
                       "randomization": {"enabled": False}}
    if sensors is not None:  # the sensor preset to evaluate under (e.g. the robot's own)
        overrides["sensors"] = {"preset": sensors}
    env_cfg = resolve_config(merge(base_env, overrides))
    out = Path(out) if out is not None else Path("runs") / f"eval-{terrain}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HexpipeError(f"cannot create output directory '{out}': {exc.strerror}") from None
    env_id = ("hexpipe/HexapodCPG-v0" if loaded.controller == "cpg"
              else "hexpipe/HexapodJoints-v0")
    env = gym.make(env_id, config=env_cfg, max_episode_steps=int(round(
        env_cfg.episode_s / env_cfg.control.policy_dt_s)))
    trajectories, per_episode = [], []
    from rich.progress import Progress

    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(f"eval {terrain} ({loaded.source})", total=episodes)
        for k in range(episodes):
            traj = run_episode(env, loaded, seed=seed + k,
                               terrain_seed=EVAL_TERRAIN_SEED_BASE + seed + k, params=fixed)
            trajectories.append(traj)
            per_episode.append({**trajectory_metrics(traj, v_tar_mps=env_cfg.v_tar_mps),
                                "terrain_seed": EVAL_TERRAIN_SEED_BASE + seed + k})
            bar.advance(task)
    hm = heightmap(env.unwrapped.model)  # the last episode's terrain
    env.close()
    metrics = {**aggregate(per_episode), "terrain": terrain, "policy": loaded.source,
               "policy_sha256": loaded.sha256, "controller": loaded.controller,
               "open_loop": open_loop, "seed": seed, "per_episode": per_episode,
               "config": to_dict(env_cfg), "hexpipe_version": hexpipe.__version__}
    from hexpipe.atomic import write_text_atomic

    write_text_atomic(out / "metrics.json", jsonio.dumps(metrics, indent=2, default=float))
    labels = [f"seed {t.meta['terrain_seed']}" for t in trajectories]
    plot_speed(trajectories, out / "speed.png", v_tar_mps=env_cfg.v_tar_mps, labels=labels,
               title=f"Forward speed on {terrain} ({'open-loop CPG' if open_loop else 'policy'})")
    plot_stability(trajectories, out / "stability.png", labels=labels,
                   title=f"Body stability on {terrain}")
    plot_path_topview(trajectories[-1:], out / "path.png",
                      heightmap=None if hm is None else hm[0],
                      extent=None if hm is None else hm[1], labels=labels[-1:],
                      title=f"Path on {terrain} (terrain seed {labels[-1][5:]})")
    return metrics
