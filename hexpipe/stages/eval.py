"""Stage `hexpipe eval`: deterministic episodes on held-out terrain seeds -> metrics + plots.

Writes OUT/metrics.json (the paper's metrics, aggregated over episodes at the top level, per
episode under `per_episode`, plus the resolved config and the policy's sha256) and OUT/speed.png
(paper Fig. 15), OUT/stability.png (Figs. 16-18), OUT/path.png (Figs. 19-21).
Physics are nominal (no randomization): the point is to compare policies on equal footing.

Protocol options:
- `start`: "walking" (the CPG on its limit cycle at t = 0) or "standing" (the robot stands
  still, the CPG at rest; `time_to_target_speed_s` is then the paper's time from standstill).
- `sensing`: "robot" (joints round-robin on the LX bus, IMU + leg-odometry velocity: what the
  robot has) or "ideal" (every joint every step, the sim's velocimeter); both keep the
  sensor preset `sensors` (default: `robot` with `sensing`, else the policy's own).
- `params`: a fixed physical parameter set (e.g. calibrate's calibration.yaml).
- `config`: a training config (a run's or model's config.yaml, or a --config file) whose env
  section the episodes use instead of the policy's own: e.g. the open-loop CPG under a
  policy's reward weights, so the rewards compare. On a course (and with --policies) only its
  reward and v_tar_mps are taken (`eval_course.reward_of_config`): every controller keeps its
  own observation, the score is common.

Held out: metrics.json's `selection_overlap_terrain_seeds` lists the episodes' terrain seeds
that the policy's training also evaluated on to choose its best checkpoint (its config's
`eval_seed_base` + k; the trainer has used its own validation range since 2026-12-20, the
shipped models were chosen on 900000-900002); the CLI prints a note when it is not empty.

Video: `video` (a .mp4 or .gif path) renders the first `video_episodes` episodes, one after
the other, into one file with a follow camera (hexpipe.analysis.video), at `video_fps` frames
per second of sim time and `video_size` pixels; the renderer only reads the sim, so the
metrics are the same with and without it. metrics.json then records the video under `video`.
"""

from __future__ import annotations

from pathlib import Path

from hexpipe import jsonio
from hexpipe.cpg.controller import START_MODES
from hexpipe.errors import HexpipeError
from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE
from hexpipe.stages.eval_env import eval_env_config, make_out_dir

# What each `sensing` sets in the env's sensors section (the preset comes from `sensors`).
SENSING = {"robot": {"bus": "lx115200", "lin_vel_source": "estimated"},
           "ideal": {"bus": "ideal", "lin_vel_source": "true"}}


def open_loop_with_hold(gain: float):
    """The open-loop CPG (action 0) behind the heading hold at `gain` [1/rad]: nothing learned,
    the baseline a policy's learned part is measured against (docs/method.md "A tuned CPG with
    the heading hold")."""
    import numpy as np

    from hexpipe.analysis.rollout import LoadedPolicy
    from hexpipe.control.action_mapping import ACTION_SIZE, ActionMapping, HeadingHold

    if gain <= 0:
        raise HexpipeError("--hold needs a heading hold to apply: give --config with "
                           "env.action_mapping.heading_gain > 0 (e.g. a shipped model's "
                           "config.yaml)")

    def zero(obs):
        return np.zeros(ACTION_SIZE, dtype=np.float32)

    return LoadedPolicy(HeadingHold(zero, ActionMapping(heading_gain=gain)),
                        f"open-loop + heading hold {gain:g}", "cpg", {})


def run(terrain: str, policy: Path | None, open_loop: bool, episodes: int = 5, seed: int = 0,
        out: Path | None = None, episode_s: float | None = None, progress: bool = True,
        params: Path | None = None, sensors: str | None = None, start: str = "walking",
        sensing: str | None = None, config: Path | None = None, video: Path | None = None,
        video_episodes: int = 1, video_fps: float | None = None,
        video_size: tuple[int, int] | None = None, hold: bool = False) -> dict:
    from hexpipe.stages import eval_course

    if eval_course.is_course_terrain(terrain):  # a mixed-terrain course (issue 14)
        if video is not None:
            raise HexpipeError("--video is not supported on a course yet; evaluate a single "
                               "terrain to render one")
        if hold:
            raise HexpipeError("--hold is not supported on a course; evaluate a single terrain")
        if start != "walking" or sensing is not None:
            raise HexpipeError("eval on a course supports --start walking only and no "
                               "--sensing; drop them or evaluate a single terrain")
        return eval_course.run(terrain, policy, open_loop, episodes, seed, out, episode_s,
                               progress, params, sensors, config)
    if episode_s is None:
        episode_s = 20.0
    import gymnasium as gym

    import hexpipe
    import hexpipe.sim  # noqa: F401  (registers the env ids)
    from hexpipe.analysis.metrics import aggregate, trajectory_metrics
    from hexpipe.analysis.plots import plot_path_topview, plot_speed, plot_stability
    from hexpipe.analysis.rollout import heightmap, load_policy, run_episode
    from hexpipe.config import to_dict
    from hexpipe.platform_info import platform_info
    from hexpipe.terrain.names import resolve_name

    if open_loop == (policy is not None):
        raise HexpipeError("give exactly one of --policy PATH or --open-loop")
    if hold and not open_loop:
        raise HexpipeError("--hold puts the open-loop CPG behind the config's heading hold; "
                           "give it with --open-loop (a policy carries its own hold)")
    if start not in START_MODES:
        raise HexpipeError(f"--start = {start!r} is not allowed; use one of "
                           f"{', '.join(START_MODES)}")
    if sensing is not None and sensing not in SENSING:
        raise HexpipeError(f"--sensing = {sensing!r} is not allowed; use one of "
                           f"{', '.join(SENSING)}")
    if episodes < 1:
        raise HexpipeError(f"--episodes must be >= 1, got {episodes}")
    if episode_s <= 0:
        raise HexpipeError(f"--episode-s must be positive, got {episode_s}")
    if not 0 <= seed < 2**32 - episodes:
        raise HexpipeError(f"--seed = {seed} is out of range; allowed: 0 .. 2^32-1 (minus "
                           "--episodes)")
    if video is not None:
        from hexpipe.analysis import video as vid

        video = vid.check_path(video)
        if not 1 <= video_episodes <= episodes:
            raise HexpipeError(f"--video-episodes must be in 1 .. --episodes ({episodes}), got "
                               f"{video_episodes}")
        vid.check_frames(video, int(video_episodes * (episode_s * (video_fps or vid.DEFAULT_FPS)
                                                      + 1)))
        vid.check_gl()
    from hexpipe.guards import route_mujoco_warnings

    route_mujoco_warnings()
    fixed = None
    if params is not None:  # e.g. hexpipe calibrate's calibration.yaml
        from hexpipe.sim.params import load_params

        fixed = load_params(params)
    terrain = resolve_name(terrain)
    loaded = load_policy(policy)
    env_source = loaded.env_config
    if config is not None:
        from hexpipe.config import load_yaml

        train_cfg = load_yaml(config)  # refuses a missing file or a non-mapping in one line
        env_source = train_cfg.get("resolved_env") or train_cfg.get("env") or {}
    sensor_overrides = None
    if sensing is not None:  # the robot's sensing or an ideal one, robot preset by default
        sensor_overrides = {**SENSING[sensing], "preset": sensors or "robot"}
    elif sensors is not None:  # the sensor preset to evaluate under (e.g. the robot's own)
        sensor_overrides = {"preset": sensors}
    env_cfg = eval_env_config(env_source, terrain, episode_s, sensor_overrides)
    if hold:  # the baseline "tuned CPG + heading hold": what the policy adds beyond those two
        loaded = open_loop_with_hold(env_cfg.action_mapping.heading_gain)
    out = make_out_dir(out, Path("runs") / f"eval-{terrain}")
    env_id = ("hexpipe/HexapodCPG-v0" if loaded.controller == "cpg"
              else "hexpipe/HexapodJoints-v0")
    env = gym.make(env_id, config=env_cfg, max_episode_steps=int(round(
        env_cfg.episode_s / env_cfg.control.policy_dt_s)))
    trajectories, per_episode = [], []
    from contextlib import ExitStack

    from rich.progress import Progress

    with ExitStack() as stack:
        bar = stack.enter_context(Progress(disable=not progress, transient=True))
        task = bar.add_task(f"eval {terrain} ({loaded.source})", total=episodes)
        recorder = None
        if video is not None:
            writer = stack.enter_context(vid.VideoWriter(video, video_fps or vid.DEFAULT_FPS))
            frames = bar.add_task(f"video {video.name}", total=int(
                video_episodes * env_cfg.episode_s * writer.fps) + video_episodes)
            recorder = vid.EpisodeVideo(writer, video_size or vid.DEFAULT_SIZE,
                                        title=f"{terrain} {'open loop' if open_loop else 'policy'}",
                                        on_frame=lambda: bar.advance(frames))
            stack.callback(recorder.close)
        for k in range(episodes):
            traj = run_episode(env, loaded, seed=seed + k,
                               terrain_seed=EVAL_TERRAIN_SEED_BASE + seed + k, params=fixed,
                               start=start, video=recorder if k < video_episodes else None)
            trajectories.append(traj)
            per_episode.append({**trajectory_metrics(traj, v_tar_mps=env_cfg.v_tar_mps),
                                "terrain_seed": EVAL_TERRAIN_SEED_BASE + seed + k})
            bar.advance(task)
    hm = heightmap(env.unwrapped.model)  # the last episode's terrain
    env.close()
    # terrain seeds that also chose this checkpoint (its training's validation episodes)
    overlap = sorted(set(loaded.validation_terrain_seeds)
                     & {EVAL_TERRAIN_SEED_BASE + seed + k for k in range(episodes)})
    metrics = {**aggregate(per_episode), "terrain": terrain, "policy": loaded.source,
               "policy_sha256": loaded.sha256, "controller": loaded.controller,
               "open_loop": open_loop, "hold": hold, "seed": seed, "start": start,
               "sensing": sensing,
               "per_episode": per_episode, "selection_overlap_terrain_seeds": overlap,
               "config": to_dict(env_cfg), "hexpipe_version": hexpipe.__version__,
               "platform": platform_info()}  # a policy's exact numbers hold on this platform
    if video is not None:
        metrics["video"] = {"path": str(video), "episodes": video_episodes,
                            "frames": writer.frames, "fps": writer.fps,
                            "size": list(writer.size), "bytes": video.stat().st_size}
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
