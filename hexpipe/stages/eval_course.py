"""`hexpipe eval --terrain course[...]`: episodes on a mixed-terrain course.

Writes what `hexpipe eval` writes (OUT/metrics.json with the paper's metrics aggregated and per
episode, speed.png, stability.png) and, for the course: `course` (segments, boundaries),
`per_segment` (speed, time, distance, reward, falls per segment, averaged over the episodes that
reached it), `boundary_crossings` (when the torso crossed each boundary), each episode's own
`segments` / `boundary_crossings` / `active_share` / `finished` (reached the finish line,
`analysis.course.FINISH_MARGIN_M` before the far end), and OUT/path.png: the paths coloured by
segment (plus OUT/path_active.png, coloured by active policy, when more than one policy acted).

The terrain: `course` (low-grass, rocky, tall-grass, 3 m each), `course:SEQUENCE` or
`course:SEQUENCE:SEGMENT_M` (a new course per episode from the held-out terrain seeds), or a
built course's scene.xml (that one course every episode).

Structure (so a switching evaluation plugs in without a rewrite): `prepare` resolves the env
config and makes the env, `evaluate` runs episodes with any action source
(`hexpipe.analysis.course.ActionSource`: `SinglePolicy` here, a classifier-driven switcher
elsewhere) and writes the outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hexpipe import jsonio
from hexpipe.errors import HexpipeError
from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE
from hexpipe.stages.eval_env import eval_env_config, make_out_dir

# Default episode: the time a robot at EPISODE_MARGIN x the target speed takes from the spawn
# point to the finish line. So controllers up to that speed all walk the whole episode (equal
# durations: their summed rewards compare; a finish line that ends a faster one early would
# cut its reward, a longer episode walked it off the far edge), and one at the target speed
# gets 80 % of the way, well into the last segment.
EPISODE_MARGIN = 1.25


def is_course_terrain(terrain: str) -> bool:
    from hexpipe.terrain.course import is_course

    return is_course(terrain) or str(terrain).endswith(".xml")


def default_episode_s(terrain: str, v_tar_mps: float) -> float:
    """The time to the finish line at 1.25 x the target speed (see EPISODE_MARGIN)."""
    from hexpipe.terrain.course import is_course, layout, parse_course_spec

    if v_tar_mps <= 0:
        return 20.0
    if is_course(terrain):
        lay = layout(parse_course_spec(terrain))
    else:  # a built course's scene.xml
        lay = _layout_of_scene(terrain)
        if lay is None:
            return 20.0
    from hexpipe.analysis.course import FINISH_MARGIN_M

    far = lay.end_m[-1] - FINISH_MARGIN_M
    return float(round(far / (EPISODE_MARGIN * v_tar_mps)))


def _layout_of_scene(path: str):
    if not Path(path).is_file():
        return None
    from hexpipe.sim.scene import load_xml
    from hexpipe.terrain.course import course_from_model

    return course_from_model(load_xml(path))


@dataclass
class CourseEval:
    env: Any
    env_cfg: Any
    env_id: str
    out: Path
    terrain: str
    params: Any  # a fixed PhysicalParams or None


def reward_of_config(config: Path | None) -> dict | None:
    """The reward a `--config` file scores with: its env `reward` section resolved in full (every
    field, defaults filled in) and `v_tar_mps`; None without a file.

    On a course every controller keeps its own observation and sensing (the kept rocky policy
    observes the full quaternion, the grass policies the heading-free one) and only the score
    is made common, so the rows of a comparison are on one reward scale."""
    if config is None:
        return None
    from hexpipe.config import load_yaml, to_dict
    from hexpipe.sim.env import resolve_config

    data = load_yaml(config)  # refuses a missing file or a non-mapping in one line
    env = data.get("resolved_env") or data.get("env") or {}
    if not isinstance(env, dict):
        raise HexpipeError(f"--config {config}: its env section is not a mapping")
    picked = {k: env[k] for k in ("reward", "v_tar_mps") if k in env}
    if not picked:
        raise HexpipeError(f"--config {config} has no env.reward or env.v_tar_mps to score "
                           "with; give a training config such as configs/shipped.yaml")
    resolved = to_dict(resolve_config(picked))
    return {"reward": resolved["reward"], "v_tar_mps": resolved["v_tar_mps"]}


def prepare(terrain: str, env_config: dict, controller: str, episode_s: float | None,
            out: Path | None, params: Path | None = None,
            sensors: str | None = None, reward: dict | None = None) -> CourseEval:
    """Validate, resolve the env config (the policy's own, on this course) and make the env.

    `reward` (`reward_of_config`) replaces the policy's reward section and v_tar_mps."""
    import gymnasium as gym

    import hexpipe.sim  # noqa: F401  (registers the env ids)
    from hexpipe.guards import route_mujoco_warnings
    from hexpipe.sim.env import resolve_config
    from hexpipe.terrain.course import is_course, parse_course_spec

    if is_course(terrain):
        parse_course_spec(terrain)  # a bad spec is one line before anything runs
    elif not Path(terrain).is_file():
        raise HexpipeError(f"scene file '{terrain}' does not exist; build a course with "
                           "`hexpipe build-terrain course` or pass --terrain course")
    route_mujoco_warnings()
    fixed = None
    if params is not None:
        from hexpipe.sim.params import load_params

        fixed = load_params(params)
    base_env = {k: v for k, v in env_config.items() if k not in ("terrain",)}
    if reward is not None:  # one score for every controller (the whole section, not merged)
        base_env = {**base_env, **reward}
    v_tar = resolve_config(base_env).v_tar_mps
    if episode_s is None:
        episode_s = default_episode_s(terrain, v_tar)
    if episode_s <= 0:
        raise HexpipeError(f"--episode-s must be positive, got {episode_s}")
    env_cfg = eval_env_config(base_env, terrain, episode_s,
                              {"preset": sensors} if sensors is not None else None)
    name = "course" if is_course(terrain) else Path(terrain).parent.name or "course"
    out = make_out_dir(out, Path("runs") / f"eval-{name}")
    env_id = "hexpipe/HexapodCPG-v0" if controller == "cpg" else "hexpipe/HexapodJoints-v0"
    env = gym.make(env_id, config=env_cfg, max_episode_steps=int(round(
        env_cfg.episode_s / env_cfg.control.policy_dt_s)))
    if env.unwrapped.robot.course is None:
        env.close()
        raise HexpipeError(f"'{terrain}' is not a course scene (its model carries no segments); "
                           "build one with `hexpipe build-terrain course`")
    return CourseEval(env=env, env_cfg=env_cfg, env_id=env_id, out=out, terrain=terrain,
                      params=fixed)

def evaluate(ce: CourseEval, source, episodes: int, seed: int, progress: bool = True,
             describe: dict | None = None) -> dict:
    """Run `episodes` with `source`, write metrics.json and the plots; returns the metrics."""
    import hexpipe
    from hexpipe.analysis.course import (
        aggregate_crossings,
        aggregate_segments,
        boundary_crossings,
        hfield_pieces,
        plot_course_path,
        run_course_episode,
        segment_metrics,
    )
    from hexpipe.analysis.metrics import aggregate, trajectory_metrics
    from hexpipe.analysis.plots import plot_speed, plot_stability
    from hexpipe.config import to_dict

    env, cfg = ce.env, ce.env_cfg
    eps, per_episode, seg_rows, cross_rows = [], [], [], []
    layout = None
    from rich.progress import Progress

    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(f"eval {ce.terrain}", total=episodes)
        for k in range(episodes):
            terrain_seed = EVAL_TERRAIN_SEED_BASE + seed + k
            ep = run_course_episode(env, source, seed=seed + k, terrain_seed=terrain_seed,
                                    params=ce.params)
            layout = env.unwrapped.robot.course  # this episode's course
            segs, cross = segment_metrics(ep, layout), boundary_crossings(ep, layout)
            eps.append(ep)
            seg_rows.append(segs)
            cross_rows.append(cross)
            names = list(dict.fromkeys(ep.active))
            per_episode.append({**trajectory_metrics(ep.traj, v_tar_mps=cfg.v_tar_mps),
                                "terrain_seed": terrain_seed, "finished": ep.finished,
                                "segments": segs,
                                "boundary_crossings": cross,
                                "active_share": {n: ep.active[1:].count(n) / max(
                                    1, len(ep.active) - 1) for n in names},
                                **({"extra": ep.extra} if ep.extra else {})})
            bar.advance(task)
    pieces = hfield_pieces(env.unwrapped.model)  # the last episode's course
    env.close()
    flat = [{k: v for k, v in m.items() if k not in ("segments", "boundary_crossings",
                                                      "active_share", "extra", "finished")}
            for m in per_episode]
    metrics = {**aggregate(flat), "terrain": ce.terrain, **(describe or {}),
               "finished": int(sum(m["finished"] for m in per_episode)),
               "seed": seed, "course": layout.to_dict(),
               "per_segment": aggregate_segments(seg_rows),
               "boundary_crossings": aggregate_crossings(cross_rows),
               "per_episode": per_episode, "config": to_dict(cfg),
               "hexpipe_version": hexpipe.__version__}
    from hexpipe.atomic import write_text_atomic

    out = ce.out
    write_text_atomic(out / "metrics.json", jsonio.dumps(metrics, indent=2, default=float))
    labels = [f"seed {e.traj.meta['terrain_seed']}" for e in eps]
    trajs = [e.traj for e in eps]
    what = (describe or {}).get("policy", "policy")
    plot_speed(trajs, out / "speed.png", v_tar_mps=cfg.v_tar_mps, labels=labels,
               title=f"Forward speed on {ce.terrain} ({what})")
    plot_stability(trajs, out / "stability.png", labels=labels,
                   title=f"Body stability on {ce.terrain}")
    plot_course_path(eps[-1:], layout, out / "path.png", color_by="segment", pieces=pieces,
                     title=f"Path on {ce.terrain} (terrain seed {labels[-1][5:]}), by segment")
    if len({a for e in eps for a in e.active}) > 1:
        plot_course_path(eps[-1:], layout, out / "path_active.png", color_by="active",
                         pieces=pieces, title=f"Path on {ce.terrain} (terrain seed "
                         f"{labels[-1][5:]}), by active policy")
    return metrics


def run(terrain: str, policy: Path | None, open_loop: bool, episodes: int = 5, seed: int = 0,
        out: Path | None = None, episode_s: float | None = None, progress: bool = True,
        params: Path | None = None, sensors: str | None = None,
        config: Path | None = None) -> dict:
    """One policy (or the open-loop CPG) on a course; `config`: score with its reward
    (`reward_of_config`)."""
    from hexpipe.analysis.course import SinglePolicy
    from hexpipe.analysis.rollout import load_policy

    if open_loop == (policy is not None):
        raise HexpipeError("give exactly one of --policy PATH or --open-loop")
    if episodes < 1:
        raise HexpipeError(f"--episodes must be >= 1, got {episodes}")
    if not 0 <= seed < 2**32 - episodes:
        raise HexpipeError(f"--seed = {seed} is out of range; allowed: 0 .. 2^32-1 (minus "
                           "--episodes)")
    reward = reward_of_config(config)
    loaded = load_policy(policy)
    ce = prepare(terrain, loaded.env_config, loaded.controller, episode_s, out, params, sensors,
                 reward)
    name = "open-loop" if open_loop else (Path(policy).stem if Path(policy).is_file()
                                          else Path(policy).name)
    source = SinglePolicy(loaded, name, ce.env.action_space.shape)
    return evaluate(ce, source, episodes, seed, progress,
                    describe={"policy": loaded.source, "policy_sha256": loaded.sha256,
                              "controller": loaded.controller, "open_loop": open_loop,
                              "policies": {name: loaded.source},
                              "reward_config": None if config is None else str(config)})
