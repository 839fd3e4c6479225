"""Stage `hexpipe run`: drive a backend (MuJoCo stand-in or the JetHexa) with policy + CPG.

Composes: the policy (`runtime.policy.OnnxPolicy`; its metadata gives the CPG config, the
action mapping and the control periods), the CPG (`cpg.CPGController`), the estimator, the
safety layer, a backend (`runtime.sim_backend` or `runtime.hiwonder`), an optional MCAP
recorder (`logs.recorder.McapRecorder`), and `runtime.loop.ControlLoop`.

Artifacts (with `--record run.mcap`): the recording, whose metadata holds the resolved run
config, the policy's metadata, the backend description and, at the end, the loop timing; and
`run.summary.json` beside it with the timing, the safety summary and the config.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from hexpipe.config import to_dict
from hexpipe.control.action_mapping import HeadingHold
from hexpipe.control.pipeline import ObservationPipeline
from hexpipe.control.policy_spec import PolicySpec
from hexpipe.cpg.controller import START_MODES
from hexpipe.errors import HexpipeError
from hexpipe.robot.spec import JETHEXA
from hexpipe.runtime.config import BACKENDS, RunConfig
from hexpipe.runtime.loop import ControlLoop, LoopResult, stop_signals
from hexpipe.runtime.safety import SafetyConfig, SafetyLayer


def _env_defaults() -> PolicySpec:
    """Open loop: the CPG, periods and mapping the env trains with by default."""
    from hexpipe.config import to_dict
    from hexpipe.sim.env_config import EnvConfig  # pure dataclasses, no mujoco

    return PolicySpec.from_env(to_dict(EnvConfig()))[0]


def control_spec_from_metadata(meta: dict, path: str) -> PolicySpec:
    """The policy contract an exported policy carries (`PolicySpec.from_metadata`)."""
    return PolicySpec.from_metadata(meta, f"policy {path}")


def _open_backend(cfg: RunConfig, period_s: float):
    if cfg.backend == "sim":
        from hexpipe.guards import route_mujoco_warnings
        from hexpipe.runtime.sim_backend import open_sim

        route_mujoco_warnings()
        # --params is validated on load (hexpipe.sim.params.load_params): no backstop needed.
        return open_sim(cfg.terrain, cfg.seed, cfg.sensors, cfg.faults, cfg.params, period_s)
    from hexpipe.runtime.hiwonder import bringup
    from hexpipe.runtime.hiwonder.backend import open_hiwonder

    h = cfg.hiwonder
    holders = bringup.port_holders(h.serial_port)  # e.g. the JetHexa's own ROS servo driver
    if holders:
        raise HexpipeError(bringup.port_busy_message(h.serial_port, holders))
    return open_hiwonder(serial_port=h.serial_port, i2c_bus=h.i2c_bus,
                         calibration_path=h.calibration)


def readback_aware_safety(safety: SafetyConfig, backend, period_s: float) -> SafetyConfig:
    """Widen the stale-sensor timeout to what the backend's readback can deliver.

    The hiwonder backend reads the servos round-robin (the bus cannot read all 18 every 20 ms),
    so its oldest joint reading is `expected_joint_age_s(period)` old by design (~0.12 s at
    50 Hz); a timeout below that would trip on every tick. The estimate is wire time only
    (on the emulated bus of a loaded 2-core machine we measured p99 0.2-0.3 s against
    0.12 s), so the limit is 2 x that plus one period.
    """
    age = getattr(backend, "expected_joint_age_s", None)
    if not callable(age):
        return safety
    needed = 2.0 * float(age(period_s)) + period_s
    if safety.stale_timeout_s >= needed:
        return safety
    return dataclasses.replace(safety, stale_timeout_s=needed)


def _validate(cfg: RunConfig) -> None:
    if cfg.backend not in BACKENDS:
        raise HexpipeError(f"unknown backend '{cfg.backend}'; use one of {', '.join(BACKENDS)}")
    if cfg.open_loop and cfg.policy:
        raise HexpipeError("--open-loop runs without a policy; drop --policy or --open-loop")
    if bool(cfg.policies) != bool(cfg.classifier):
        raise HexpipeError("policy switching needs both --policies DIR and --classifier "
                           "classifier.onnx")
    if cfg.policies and (cfg.policy or cfg.open_loop):
        raise HexpipeError("--policies/--classifier pick the policy; drop --policy/--open-loop")
    if cfg.excite and (cfg.policy or cfg.policies or cfg.open_loop):
        raise HexpipeError("--excite drives the joints itself; drop --policy/--policies/"
                           "--open-loop")
    if cfg.start not in START_MODES:
        raise HexpipeError(f"--start {cfg.start!r} is not a start; use one of "
                           f"{', '.join(START_MODES)}")
    if cfg.excite and cfg.start != "walking":
        raise HexpipeError("--excite drives the joints without the CPG; drop --start")
    if cfg.excite and cfg.duration_s is not None:
        raise HexpipeError("--excite runs for --seconds; drop --duration")
    if cfg.excite:
        _excitation_spec(cfg)  # pattern / kind errors before the backend opens
    elif not cfg.open_loop and not cfg.policy and not cfg.policies:
        raise HexpipeError("give --policy policy.onnx (from `hexpipe export`), or --open-loop "
                           "to run the CPG alone")
    if cfg.backend != "sim" and not cfg.realtime:
        raise HexpipeError("--fast is for the sim backend only; a real robot runs in real time")
    if cfg.backend != "sim" and cfg.params:
        raise HexpipeError("--params sets sim physics; it has no meaning on the hiwonder backend")
    if cfg.duration_s is not None and cfg.duration_s <= 0:
        raise HexpipeError("--duration must be positive (seconds)")
    if cfg.rt_priority is not None and not 1 <= cfg.rt_priority <= 99:
        raise HexpipeError("--rt-priority must be 1..99 (SCHED_FIFO priority)")
    if cfg.rate_hz is not None and not 1.0 <= cfg.rate_hz <= 1000.0:
        raise HexpipeError("--rate must be between 1 and 1000 Hz")
    if cfg.record:
        parent = Path(cfg.record).resolve().parent
        if not parent.is_dir():
            raise HexpipeError(f"folder '{parent}' for --record does not exist; create it first")


def _excitation_spec(cfg: RunConfig):
    from hexpipe.control.excitation import make_spec
    from hexpipe.robot.names import JOINT_NAMES

    return make_spec(cfg.excite, cfg.excite_joints, cfg.excite_amplitude_rad,
                     cfg.excite_seconds, JOINT_NAMES, cfg.safety.max_joint_speed_radps)


def summary_path(record: str | Path) -> Path:
    p = Path(record)
    return p.with_name(p.stem + ".summary.json")


def run(cfg: RunConfig, progress: bool = True) -> dict:
    """Run the loop; returns the summary dict (also written beside the recording)."""
    from hexpipe import guards

    _validate(cfg)
    duration = cfg.resolved_duration_s
    sd = cfg.safety
    guards.set_signal_grace(sd.stand_down_s + sd.hold_s + 2.0)  # the stand-down must finish
    # Start-up (policy, model) + the run + stand-down; --fast sim runs at >= 1x real time.
    # No duration (the robot, until Ctrl-C): no limit.
    limit = None if duration is None else 60.0 + duration + sd.stand_down_s + sd.hold_s
    with guards.wall_limit(limit if limit is not None else math.inf,
                           f"run of {duration} s did not end within {limit or 0:.0f} s of "
                           "wall-clock time (its duration + stand-down + 60 s)"):
        return _run(cfg, progress)


def _run(cfg: RunConfig, progress: bool) -> dict:
    policy = None
    policy_meta: dict = {}
    switcher = None
    if cfg.classifier:
        from hexpipe.stages.switching import open_switching

        switcher, spec, policy_meta = open_switching(cfg.policies, cfg.classifier,
                                                     cfg.hysteresis, cfg.blend_ticks)
        policy = switcher
        source, estimator = "policy metadata (switched set)", spec.estimator
    elif cfg.policy:
        from hexpipe.runtime.policy import OnnxPolicy

        policy = OnnxPolicy(cfg.policy)
        policy_meta = policy.metadata
        spec = control_spec_from_metadata(policy_meta, cfg.policy)
        policy = HeadingHold.wrap(policy, spec.action_mapping)  # as in `hexpipe eval`
        source, estimator = "policy metadata", spec.estimator
    else:
        spec = _env_defaults()
        source, estimator = "env defaults (open loop)", cfg.estimator
    cpg = spec.make_cpg()
    excitation = None
    if cfg.excite:
        # Excitation recording: the driver stands in for the CPG; same loop, same safety path.
        from hexpipe.control.excitation import ExcitationDriver
        from hexpipe.robot.names import JOINT_NAMES

        excitation = _excitation_spec(cfg)
        nominal_rate_cpm = cpg.gait.rate_cpm
        cpg = ExcitationDriver(excitation, JETHEXA.home_joint_rad, JOINT_NAMES)
        source = "excitation (no policy, no CPG)"
    else:
        nominal_rate_cpm = cpg.gait.rate_cpm
    rate_hz = cfg.rate_hz or 1.0 / spec.control.policy_dt_s
    period_s = 1.0 / rate_hz
    # The policy's own pipeline settings; a velocimeter exists only in sim ("true" falls back
    # to the estimator on the robot, whose frames carry none).
    pipeline = ObservationPipeline(period_s, spec.lin_vel_source, estimator,
                                   attitude_tau_s=spec.sensors.attitude_tau_s,
                                   attitude_obs=spec.sensors.attitude_obs,
                                   gyro_bias_samples=spec.sensors.gyro_bias_samples)
    if switcher is not None:  # the one CPG runs through every switch; the loop's pipeline
        switcher.bind(cpg, pipeline)  # gives the accelerometer
    backend = _open_backend(cfg, period_s)
    safety_cfg = readback_aware_safety(cfg.safety, backend, period_s)
    safety = SafetyLayer(safety_cfg, rest_pose_rad=JETHEXA.home_joint_rad)
    describe = backend.describe() if hasattr(backend, "describe") else {"backend": backend.name}
    run_meta = {"config": cfg.to_dict(), "safety": safety_cfg.to_dict(), "rate_hz": rate_hz,
                "control": to_dict(spec.control), "control_source": source,
                "policy_spec": spec.to_dict(), "cpg": cpg.to_config(),
                "action_mapping": spec.action_mapping.to_dict(), "backend": describe,
                "policy_path": cfg.policy}
    if excitation is not None:
        run_meta["excitation"] = excitation.to_dict()
    recorder = None
    if cfg.record:
        from hexpipe.logs.recorder import McapRecorder

        # Robot: log times in Unix ns (lines up with other recordings); the loop keeps its
        # monotonic clock, and the offset between the two is in the metadata. Sim: sim time.
        offset_ns = 0
        if cfg.backend != "sim":
            offset_ns = time.time_ns() - time.monotonic_ns()
        run_meta["clock"] = {"log_time": "unix" if offset_ns else "sim",
                             "monotonic_to_log_offset_ns": offset_ns}
        recorder = McapRecorder(cfg.record, metadata=run_meta, time_offset_ns=offset_ns)
        if policy_meta:
            recorder.add_metadata("hexpipe.policy", policy_meta)
        if excitation is not None:
            recorder.add_metadata("hexpipe.excitation", excitation.to_dict())
    loop = ControlLoop(backend, cpg, safety, pipeline, rate_hz=rate_hz,
                       nominal_rate_cpm=nominal_rate_cpm, policy=policy,
                       mapping=spec.action_mapping,
                       duration_s=cfg.resolved_duration_s, realtime=cfg.realtime,
                       recorder=recorder, rng=np.random.default_rng(cfg.seed),
                       start=cfg.start)
    try:
        result = _run_with_progress(loop, cfg.resolved_duration_s, progress, cfg.rt_priority)
    finally:
        if recorder is not None:
            try:
                recorder.add_metadata("hexpipe.loop_timing", loop.timing.summary())
                recorder.add_metadata("hexpipe.safety", safety.summary())
            finally:
                recorder.close()
    summary = {"end_reason": result.end_reason, "ticks": result.ticks,
               "duration_s": result.duration_s, "rate_hz": rate_hz, "timing": result.timing,
               "safety": result.safety, "record": cfg.record, "config": run_meta}
    if switcher is not None:
        summary["switching"] = {"classifier": switcher.classifier.describe(),
                                "initial": switcher.logic.initial,
                                "final_policy": switcher.active, "switches": switcher.switches}
    if cfg.record:
        from hexpipe import jsonio
        from hexpipe.atomic import write_text_atomic

        write_text_atomic(summary_path(cfg.record),
                          jsonio.dumps(summary, indent=2, default=_jsonable))
    return summary


def _jsonable(x):
    return x.tolist() if hasattr(x, "tolist") else str(x)


@contextmanager
def realtime_priority(priority: int | None) -> Iterator[None]:
    """Run the block under SCHED_FIFO `priority` (Linux; root or CAP_SYS_NICE), then restore.

    On a loaded machine the default scheduler lets other processes delay a tick by
    milliseconds; a real-time priority is what keeps the period on time on the robot.
    """
    if priority is None:
        yield
        return
    if not hasattr(os, "sched_setscheduler"):
        raise HexpipeError("--rt-priority needs Linux (sched_setscheduler); run without it")
    old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (PermissionError, OSError) as exc:
        raise HexpipeError(f"cannot switch to real-time priority {priority} ({exc.strerror}); "
                           "run as root / grant CAP_SYS_NICE, or drop --rt-priority") from None
    try:
        yield
    finally:
        os.sched_setscheduler(0, old_policy, old_param)


def _run_with_progress(loop: ControlLoop, duration_s: float | None, progress: bool,
                       rt_priority: int | None = None) -> LoopResult:
    with stop_signals(loop), realtime_priority(rt_priority):
        if not progress:
            return loop.run()
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        columns = [TextColumn("[bold]hexpipe run"), BarColumn(),
                   TextColumn("{task.completed:.1f}/{task.total} s" if duration_s else
                              "{task.completed:.1f} s (Ctrl-C: stand down)"),
                   TimeElapsedColumn()]
        with Progress(*columns, transient=True) as bar:
            task = bar.add_task("run", total=duration_s)

            def on_tick(tick: int, t_s: float) -> None:
                if tick % 25 == 0:
                    bar.update(task, completed=t_s)

            loop.on_tick = on_tick
            return loop.run()


def format_summary(summary: dict) -> list[str]:
    """Human-readable lines for the end of `hexpipe run`."""
    t, s = summary["timing"], summary["safety"]
    lines = [(f"end: {summary['end_reason']} after {summary['ticks']} ticks "
             f"({summary['duration_s']:.2f} s backend time) at {summary['rate_hz']:.1f} Hz")]
    if t["paced"]:
        lines.append(f"period p50 {t['period_ms_p50']:.3f} ms, p99 {t['period_ms_p99']:.3f} ms, "
                     f"|error| p99 {t['period_error_ms_p99']:.3f} ms, overruns {t['overruns']}")
    else:
        lines.append("unpaced (--fast): period stats are compute time only")
    lines.append(f"compute p50 {t['compute_ms_p50']:.3f} ms, p99 {t['compute_ms_p99']:.3f} ms; "
                 f"policy p50 {t['policy_ms_p50']:.3f} ms")
    if summary.get("switching"):
        sw = summary["switching"]
        path = " -> ".join([sw["initial"]] + [x["to"] for x in sw["switches"]])
        lines.append(f"terrain switching: {len(sw['switches'])} switches ({path})")
    trips = ", ".join(tr["reason"] for tr in s["trips"]) or "none"
    lines.append(f"safety: final state {s['final_state']}, trips: {trips}, clamps "
                 f"{s['clamp_counts']}")
    if summary.get("record"):
        lines.append(f"recorded: {summary['record']} (+ {summary_path(summary['record']).name})")
    return lines
