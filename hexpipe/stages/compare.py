"""Stage `hexpipe compare`: replay a robot log through the sim and compare, or compare two logs.

    hexpipe compare run.mcap --terrain flat --out runs/compare      # sim vs real
    hexpipe compare a.mcap b.mcap --out runs/a_vs_b                 # log vs log, no sim

Flow (sim vs real): read (hexpipe.logs.read_log) -> clean and resample
(hexpipe.analysis.prepare) -> replay the recorded targets on the terrain with nominal physics
or `--params` (hexpipe.analysis.replay) -> align by cross-correlation and compare
(hexpipe.analysis.comparison) -> PNGs + report.html (interactive, with the headline gaps) +
metrics.json (hexpipe.analysis.report, the report module calibrate uses too).
Nothing is written until everything has been computed, so a failure leaves no partial output.
Every field of metrics.json is described in docs/compare.md.

`video` (a .mp4 or .gif path): the two sides rendered side by side (left: the log, right: the
sim; `video_layout="ghost"`: the sim as a translucent blue robot over the log's), kinematically
from each side's joint angles and attitude (a real log: the logged joint positions and the IMU
attitude); the base position is the side's own where it has one (sim recordings carry ground
truth), else the other side's (a real log has none: the real robot is drawn where the sim
replay is). See hexpipe.analysis.video.render_pair.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.errors import HexpipeError


@dataclass
class CompareConfig:
    """Everything that decides a comparison (written into metrics.json and config.json)."""

    log: str
    log_b: str | None = None  # second recording: log-vs-log mode, no sim
    out: str = "runs/compare"
    terrain: str | None = None  # terrain name or scene .xml; None: the log's recorded one
    seed: int = 0  # terrain seed
    params: str | None = None  # physical parameter set (YAML/JSON from hexpipe randomize)
    joints_topic: str | None = None
    commands_topic: str | None = None
    imu_topic: str | None = None
    joint_map: str | None = None  # hexpipe | jethexa | YAML path; None: detect
    grid_hz: float | None = None  # analysis rate; None: fastest of joints and IMU, <= 200 Hz
    max_lag_s: float = 0.5  # alignment search window (keep under half a gait period)
    v_tar_mps: float = 0.1  # target speed of the speed metrics
    move_time_s: float | None = None  # command ramp; None: log metadata, else 1 period
    settle_s: float = 1.0  # standing settle before the replay when the log has no pose
    imu_offset_s: float | None = None  # the IMU clock runs this far ahead of the joints'
    closed_loop_policy: str | None = None  # run this policy in sim over the log's time span


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


def _read(path: str, cfg: CompareConfig):
    from hexpipe.logs import read_log

    return read_log(path, joints_topic=cfg.joints_topic, commands_topic=cfg.commands_topic,
                    imu_topic=cfg.imu_topic, joint_map=cfg.joint_map)


def _move_time_s(cfg: CompareConfig, log, prepared) -> float:
    """Explicit option, else the recording's own `move_time_s`, else one command period
    (hexpipe run and the JetHexa SDK both move each servo over the command period)."""
    if cfg.move_time_s is not None:
        return float(cfg.move_time_s)
    for record in (log.metadata or {}).values():
        if isinstance(record, dict) and isinstance(record.get("move_time_s"), (int, float)):
            return float(record["move_time_s"])
    if prepared.commands.source != "commands" or len(prepared.commands.t_s) < 2:
        return 0.0
    return float(np.median(np.diff(prepared.commands.t_s)))


class _Progress:
    """rich progress bar for the replay (silent when not asked for)."""

    def __init__(self, enabled: bool, what: str = "replaying through sim") -> None:
        self.enabled = enabled
        self.what = what
        self._bar = self._task = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import Progress

            self._bar = Progress(transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.what, total=1.0)
        return self

    def update(self, done: int, total: int) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=done / max(total, 1))

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)


def recorded_terrain(path: str | Path) -> tuple[str | None, int | None, str]:
    """The terrain (and seed) a hexpipe recording says it ran on: (terrain, seed, source).

    A sim run records its terrain in `hexpipe.run` metadata (config.terrain / config.seed); a
    robot run records one only when given (`hexpipe run --backend hiwonder --terrain rocky`).
    Anything else (ROS bags, other writers, robot runs without one): (None, None, why)."""
    path = Path(path)
    if path.suffix != ".mcap" or not path.is_file():
        return None, None, "the log is not a hexpipe MCAP"
    try:
        from mcap.reader import make_reader

        from hexpipe.logs.metadata_codec import decode_metadata

        with open(path, "rb") as f:
            records = {m.name: decode_metadata(dict(m.metadata))
                       for m in make_reader(f).iter_metadata()}
    except Exception:  # noqa: BLE001 - unreadable metadata: the reader reports it later
        return None, None, "its metadata could not be read"
    config = (records.get("hexpipe.run") or {}).get("config")
    if not isinstance(config, dict) or not isinstance(config.get("terrain"), str):
        return None, None, "it records no terrain"
    seed = config.get("seed") if isinstance(config.get("seed"), int) else None
    if config.get("backend", "sim") != "sim" and config["terrain"] == "flat":
        return None, seed, "the robot run recorded no terrain"
    return config["terrain"], seed, "the log's metadata"


def resolve_terrain(cfg: CompareConfig, warn=None) -> CompareConfig:
    """cfg with its terrain filled in from the log when not given (warns when assuming flat)."""
    if cfg.terrain is not None or cfg.log_b is not None:
        return cfg if cfg.terrain is not None else replace(cfg, terrain="flat")
    import sys

    warn = warn or (lambda msg: print(msg, file=sys.stderr))
    terrain, seed, source = recorded_terrain(cfg.log)
    if terrain is None:
        warn(f"warning: no --terrain given and {source}: assuming flat ground (pass --terrain "
             "NAME for the ground the robot walked on)")
        return replace(cfg, terrain="flat")
    warn(f"terrain: {terrain} (seed {seed if seed is not None else cfg.seed}, from {source})")
    return replace(cfg, terrain=terrain, seed=seed if seed is not None else cfg.seed)


def run(cfg: CompareConfig, progress: bool = False, warn=None,
        video: str | Path | None = None, video_s: float | None = None,
        video_layout: str = "side") -> dict:
    """Run one comparison; writes metrics.json, config.json, report.html and PNGs to cfg.out
    (and the `video`, when given: its first `video_s` seconds, default all; `video_layout`
    "side" or "ghost").

    Returns the metrics dict (also with "timing_s" under "input")."""
    t_start = time.perf_counter()
    if video is not None:  # bad path or no GL: one line before the replay, not after
        from hexpipe.analysis import video as vid

        video = vid.check_path(video)
        if video_layout not in vid.LAYOUTS:
            raise HexpipeError(f"--video-layout = {video_layout!r} is not allowed; use one of "
                               f"{', '.join(vid.LAYOUTS)}")
        vid.check_gl()
    resolved = {"cfg": cfg if cfg.log_b is not None else None}

    def after_read(c: CompareConfig) -> CompareConfig:
        # the terrain comes from the log once it has read cleanly (bad logs: one error line)
        resolved["cfg"] = resolve_terrain(c, warn)
        return resolved["cfg"]

    timing: dict[str, float] = {}
    if cfg.closed_loop_policy is not None:
        if cfg.log_b is not None:
            raise HexpipeError("--closed-loop compares one log against the policy in sim; "
                               "don't also give a second log")
        result = _closed_loop(cfg, timing, after_read)
    elif cfg.log_b is not None:
        result = _log_vs_log(cfg, timing)
    else:
        result = _sim_vs_real(cfg, timing, progress, after_read)
    metrics, pair, labels, heightmap = result
    cfg = resolved["cfg"] or resolve_terrain(cfg, warn)
    out = Path(cfg.out)
    if out.exists() and not out.is_dir():
        raise HexpipeError(f"--out {out} is a file; give a directory for the report")
    if video is not None:
        t = time.perf_counter()
        metrics["input"]["video"] = _render_video(cfg, pair, labels, video, progress, video_s,
                                                  video_layout)
        timing["video"] = time.perf_counter() - t
    t = time.perf_counter()
    from hexpipe.analysis.report import write_figures, write_html

    title = (f"hexpipe compare: {Path(cfg.log).name} vs "
             f"{Path(cfg.log_b).name if cfg.log_b else 'sim (' + cfg.terrain + ')'}")
    with tempfile.TemporaryDirectory(prefix="hexpipe-compare-") as tmp:
        # Figures and the report go to a scratch folder first: a plotting failure leaves --out
        # untouched.
        figs = write_figures(Path(tmp), pair[0], pair[1], labels, cfg.v_tar_mps, *heightmap)
        timing["plots"] = time.perf_counter() - t
        t = time.perf_counter()
        metrics["input"]["timing_s"] = timing
        metrics = _jsonable(metrics)
        figs["report"] = write_html(Path(tmp) / "report.html", metrics, figs, labels, title,
                                    pair)
        timing["report_html"] = time.perf_counter() - t
        timing["total"] = time.perf_counter() - t_start
        metrics["input"]["timing_s"] = _jsonable(timing)
        out.mkdir(parents=True, exist_ok=True)
        for path in figs.values():
            (out / path.name).write_bytes(path.read_bytes())
    from hexpipe.atomic import write_text_atomic

    write_text_atomic(out / "metrics.json", jsonio.dumps(metrics, indent=2) + "\n")
    (out / "config.json").write_text(jsonio.dumps(_jsonable(asdict(cfg)), indent=2) + "\n")
    return metrics


def _render_video(cfg: CompareConfig, pair, labels, path: Path, progress: bool,
                  max_s: float | None = None, layout: str = "side") -> dict:
    """The aligned pair side by side on the comparison's terrain (see the module docstring)."""
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.analysis.video import render_pair

    params = None
    if cfg.params:
        from hexpipe.sim.params import load_params

        params = load_params(cfg.params)
    with tempfile.TemporaryDirectory(prefix="hexpipe-scene-") as tmp:
        try:
            model, _ = load_replay_model(cfg.terrain, cfg.seed, Path(tmp), params)
        except HexpipeError as exc:
            raise HexpipeError(f"--video: cannot build the scene to render ({exc})") from None
    with _Progress(progress, "rendering video") as bar:
        # the pair is (a, b, valid) since the report module; the video draws the two sides
        info = render_pair(model, pair[:2], labels, path, progress=bar.update, max_s=max_s,
                           layout=layout)
    return {"path": str(path), **info, "bytes": path.stat().st_size,
            "left": labels[0], "right": labels[1]}


def _sim_vs_real(cfg: CompareConfig, timing: dict, progress: bool, after_read=None):
    from hexpipe.analysis.comparison import compare_trajectories
    from hexpipe.analysis.prepare import prepare_log
    from hexpipe.analysis.replay import load_replay_model, replay

    t = time.perf_counter()
    log = _read(cfg.log, cfg)
    cfg = after_read(cfg) if after_read is not None else resolve_terrain(cfg)
    timing["read"] = time.perf_counter() - t
    t = time.perf_counter()
    from hexpipe.guards import route_mujoco_warnings

    route_mujoco_warnings()
    params = None
    if cfg.params:
        from hexpipe.sim.params import load_params

        params = load_params(cfg.params)
    with tempfile.TemporaryDirectory(prefix="hexpipe-scene-") as tmp:
        model, heightmap = load_replay_model(cfg.terrain, cfg.seed, Path(tmp), params)
    prepared = prepare_log(log, model_dt_s=float(model.opt.timestep), grid_hz=cfg.grid_hz,
                           imu_offset_s=cfg.imu_offset_s)
    timing["prepare"] = time.perf_counter() - t
    move_time_s = _move_time_s(cfg, log, prepared)
    t = time.perf_counter()
    with _Progress(progress) as bar:
        sim = replay(model, prepared.t_s, prepared.commands, prepared.init,
                     move_time_s=move_time_s, settle_s=cfg.settle_s, progress=bar.update)
    timing["replay"] = time.perf_counter() - t
    t = time.perf_counter()
    cmp = compare_trajectories(prepared.traj, sim, prepared.valid, cfg.max_lag_s, cfg.v_tar_mps)
    timing["compare"] = time.perf_counter() - t
    inp = {**prepared.info, "mode": "sim-vs-real",
           "issues": [i.to_dict() for i in prepared.issues],
           "replay": {"terrain": cfg.terrain, "seed": cfg.seed, "params": params.to_dict() if params else "nominal",
                      "move_time_s": move_time_s, "timestep_s": float(model.opt.timestep),
                      "settle_s": cfg.settle_s if prepared.init.pos_world_m is None else 0.0,
                      "sim_fell": sim.fell},
           "config": asdict(cfg)}
    metrics = {"input": inp, "alignment": cmp["alignment"], "real": cmp["ref"],
               "sim": cmp["other"], "diff": cmp["diff"], "joints": cmp["joints"]}
    ref_a, sim_a, valid_a = cmp["aligned"]
    return metrics, (ref_a, sim_a, valid_a), ("real", "sim"), heightmap or (None, None)


def _closed_loop(cfg: CompareConfig, timing: dict, after_read=None):
    """The policy runs in sim (the sim backend of `hexpipe run`, same loop as on the robot) for
    the log's duration from the standing pose; then the two recordings are compared like two
    logs. Unlike the open-loop replay, sim here makes its own decisions, so the difference shows
    how the whole closed loop (policy + CPG + physics) drifts from the real run."""
    from dataclasses import replace

    from hexpipe.runtime.config import RunConfig
    from hexpipe.stages.run import run as run_loop

    t = time.perf_counter()
    log = _read(cfg.log, cfg)
    cfg = after_read(cfg) if after_read is not None else resolve_terrain(cfg)
    stamps = log.joints.t_s
    duration_s = float(stamps[-1] - stamps[0])
    if duration_s <= 0:
        raise HexpipeError(f"'{cfg.log}' spans no time ({len(stamps)} joint samples); "
                           "a closed-loop comparison needs a recording of some length")
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    record = out / "closed_loop_sim.mcap"
    summary = run_loop(RunConfig(backend="sim", policy=cfg.closed_loop_policy,
                                 terrain=cfg.terrain, duration_s=duration_s,
                                 record=str(record), params=cfg.params, realtime=False,
                                 seed=cfg.seed), progress=False)
    if summary["end_reason"] == "safety_stop":
        from hexpipe.errors import SafetyStop

        trips = ", ".join(t["reason"] for t in summary["safety"]["trips"])
        raise SafetyStop(f"the closed-loop sim run stopped early ({trips}); its comparison "
                         "would be meaningless: check --params and the policy")
    timing["closed_loop_sim"] = time.perf_counter() - t
    metrics, pair, _, heightmap = _log_vs_log(replace(cfg, log_b=str(record)), timing)
    metrics["input"]["mode"] = "closed-loop"
    metrics["input"]["closed_loop"] = {"policy": cfg.closed_loop_policy,
                                       "sim_recording": str(record), "duration_s": duration_s}
    pair[0].meta["label"], pair[1].meta["label"] = "real", "sim (closed loop)"
    return metrics, pair, ("real", "sim (closed loop)"), heightmap


def _log_vs_log(cfg: CompareConfig, timing: dict):
    from hexpipe.analysis.comparison import compare_trajectories
    from hexpipe.analysis.prepare import prepare_log

    t = time.perf_counter()
    log_a, log_b = _read(cfg.log, cfg), _read(cfg.log_b, cfg)
    timing["read"] = time.perf_counter() - t
    t = time.perf_counter()
    dt_s = 0.002  # grid steps stay multiples of the sim step, as in sim-vs-real mode
    pa = prepare_log(log_a, dt_s, cfg.grid_hz, cfg.imu_offset_s)
    pb = prepare_log(log_b, dt_s, pa.info["grid_hz"], cfg.imu_offset_s)
    n = min(len(pa.t_s), len(pb.t_s))
    # Each log on its own clock: start both at their first common sample, then let the
    # cross-correlation find the remaining lag.
    ta, tb = pa.traj.slice(0, n), pb.traj.slice(0, n)
    tb.t_s = ta.t_s.copy()
    valid = pa.valid[:n] & pb.valid[:n]
    timing["prepare"] = time.perf_counter() - t
    t = time.perf_counter()
    cmp = compare_trajectories(ta, tb, valid, cfg.max_lag_s, cfg.v_tar_mps)
    timing["compare"] = time.perf_counter() - t
    for p in (pa, pb):
        p.info["issues"] = [i.to_dict() for i in p.issues]
    inp = {"mode": "log-vs-log", "a": pa.info, "b": pb.info, "config": asdict(cfg),
           "common_duration_s": ta.duration_s}
    metrics = {"input": inp, "alignment": cmp["alignment"], "a": cmp["ref"], "b": cmp["other"],
               "diff": cmp["diff"], "joints": cmp["joints"]}
    ref_a, other_a, valid_a = cmp["aligned"]
    ref_a.meta["label"], other_a.meta["label"] = "a", "b"
    return metrics, (ref_a, other_a, valid_a), ("a", "b"), (None, None)
