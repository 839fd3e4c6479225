"""The fixed-rate on-robot control loop of `hexpipe run` (no torch, no mujoco).

One tick, every 1 / rate_hz seconds (the policy period from the policy's metadata):

    read sensors -> `ObservationPipeline.update` (THE pipeline, the env's too: per-joint
    velocities, attitude filter, stance from the commanded CPG phase, body-velocity estimator,
    `build_observation`) -> safety checks (NaN, stale, tilt) -> policy (ONNX) ->
    `ActionMapping` -> CPG (one period at its cpg_dt) -> `SafetyLayer.filter` (limits, rate,
    hold / stand-down) -> backend.command -> record -> backend.advance (sim physics; no-op on
    hardware) -> wait for the next deadline -> read sensors ...

The first tick uses the frame `backend.start()` returned (as the env's reset observation).

Pacing uses absolute deadlines t0 + k * period (no drift); the wait sleeps until shortly
before the deadline and spins the rest (`spin_s`), because `time.sleep` alone wakes up to a
millisecond late. A tick that starts more than one period late is an overrun that re-anchors
the schedule (the skipped deadlines are counted) instead of bursting to catch up.
`realtime=False` (sim only) skips the waits and runs as fast as the machine allows.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from hexpipe.control.action_mapping import ACTION_SIZE, ActionMapping
from hexpipe.control.estimator import BodyVelocityEstimator
from hexpipe.control.frame import joint_stamps  # noqa: F401 - re-exported
from hexpipe.control.pipeline import ObservationPipeline
from hexpipe.cpg.controller import START_MODES
from hexpipe.errors import HexpipeError
from hexpipe.logs import topics
from hexpipe.robot.names import JOINT_NAMES
from hexpipe.runtime.backend import Backend, SensorFrame
from hexpipe.runtime.safety import SafetyLayer, SafetyState


def percentile(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else float("nan")


@dataclass
class LoopTiming:
    """Per-tick wall-clock samples and their summary (what `hexpipe run` reports)."""

    period_s: float
    paced: bool
    tick_start_s: list[float] = field(default_factory=list)
    late_s: list[float] = field(default_factory=list)  # tick start - its deadline
    compute_s: list[float] = field(default_factory=list)  # read .. command sent
    policy_s: list[float] = field(default_factory=list)  # inference alone
    overruns: int = 0  # ticks that began more than one period after their deadline
    skipped_deadlines: int = 0

    def summary(self) -> dict:
        starts = np.asarray(self.tick_start_s)
        periods = np.diff(starts)
        err = np.abs(periods - self.period_s)
        ms = 1e3
        return {
            "paced": self.paced,
            "ticks": len(starts),
            "nominal_period_ms": self.period_s * ms,
            "period_ms_p50": percentile(periods, 50) * ms,
            "period_ms_p99": percentile(periods, 99) * ms,
            "period_ms_max": (float(periods.max()) * ms) if len(periods) else float("nan"),
            "period_error_ms_p50": percentile(err, 50) * ms,
            "period_error_ms_p99": percentile(err, 99) * ms,
            "period_error_ms_max": (float(err.max()) * ms) if len(err) else float("nan"),
            "late_ms_p99": percentile(np.asarray(self.late_s), 99) * ms,
            "compute_ms_p50": percentile(np.asarray(self.compute_s), 50) * ms,
            "compute_ms_p99": percentile(np.asarray(self.compute_s), 99) * ms,
            "compute_ms_max": (max(self.compute_s) * ms) if self.compute_s else float("nan"),
            "policy_ms_p50": percentile(np.asarray(self.policy_s), 50) * ms,
            "policy_ms_p99": percentile(np.asarray(self.policy_s), 99) * ms,
            "overruns": self.overruns,
            "skipped_deadlines": self.skipped_deadlines,
        }


class Pacer:
    """Absolute-deadline scheduler: sleep, then spin the last `spin_s` to the deadline."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep, spin_s: float = 0.001,
                 yield_in_spin: bool = False) -> None:
        self.period_s, self.clock, self.sleep, self.spin_s = period_s, clock, sleep, spin_s
        # A pure busy-wait keeps the CPU and the GIL (precise); yielding (sleep(0)) lets a
        # backend's bus thread run but may lose the CPU to another process for a time slice.
        self.yield_in_spin = yield_in_spin
        self.t0 = clock()
        self.k = 0

    def wait(self, timing: LoopTiming) -> None:
        """Block until the next deadline; record lateness and overruns into `timing`."""
        self.k += 1
        deadline = self.t0 + self.k * self.period_s
        now = self.clock()
        if now - deadline > self.period_s:
            # Late by more than a period: re-anchor instead of bursting through missed ticks.
            missed = int((now - deadline) // self.period_s)
            timing.overruns += 1
            timing.skipped_deadlines += missed
            self.t0, self.k = now, 0
            timing.late_s.append(now - deadline)
            return
        remaining = deadline - now
        if remaining > self.spin_s:
            self.sleep(remaining - self.spin_s)
        while self.clock() < deadline:
            if self.yield_in_spin:
                self.sleep(0)
        timing.late_s.append(max(self.clock() - deadline, 0.0))


def stance_mask_from_cpg(cpg) -> np.ndarray | None:
    """Which legs the CPG commands in stance now, or None if the CPG cannot say."""
    fn = getattr(getattr(cpg, "network", None), "hip_in_stance", None)
    if callable(fn):
        return np.asarray(fn(), dtype=bool).reshape(6)
    return None


@dataclass
class LoopResult:
    ticks: int
    duration_s: float  # backend clock
    end_reason: str  # duration | stand_down | safety_stop | abort
    timing: dict
    safety: dict


class ControlLoop:
    """Runs a backend with policy + CPG + safety at a fixed rate (see the module docstring)."""

    def __init__(self, backend: Backend, cpg, safety: SafetyLayer,
                 estimator: ObservationPipeline | BodyVelocityEstimator, *, rate_hz: float,
                 nominal_rate_cpm: float, policy: Callable[[np.ndarray], np.ndarray] | None = None,
                 mapping: ActionMapping | None = None, duration_s: float | None = None,
                 realtime: bool = True, recorder=None, rng: np.random.Generator | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep,
                 on_tick: Callable[[int, float], None] | None = None,
                 start: str = "walking") -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        if start not in START_MODES:
            raise ValueError(f"start must be one of {', '.join(START_MODES)}, got {start!r}")
        # "standing": the CPG at rest, the gait grows from standstill (as the env's standing
        # start, so a robot log of it measures the paper's time from standstill)
        self.start = start
        self.backend, self.cpg, self.safety = backend, cpg, safety
        self.policy, self.mapping = policy, mapping or ActionMapping()
        self.action_filter = self.mapping.make_filter()
        self.period_s = 1.0 / rate_hz
        if isinstance(estimator, BodyVelocityEstimator):  # the estimator alone: default pipeline
            pipeline = ObservationPipeline(self.period_s, "estimated", estimator.config)
        else:
            pipeline = estimator
        self.pipeline = pipeline
        self.estimator = pipeline.estimator
        self.nominal_rate_cpm = float(nominal_rate_cpm)
        self.duration_s, self.realtime, self.recorder = duration_s, realtime, recorder
        self.rng = rng or np.random.default_rng(0)
        self.clock, self.sleep, self.on_tick = clock, sleep, on_tick
        self.timing = LoopTiming(self.period_s, paced=realtime)
        self._stop_reason: str | None = None
        self._stop_wall_s: float | None = None  # clock() when the first stop request came
        self._abort = False

    # -- stop requests (signal handlers call these) ---------------------------------------------
    def request_stop(self, reason: str) -> None:
        """First call: controlled stand-down. A second call: end at once (hold)."""
        if self._stop_reason is None:
            self._stop_reason = reason
            self._stop_wall_s = self.clock()
        else:
            self._abort = True

    # -- the loop -------------------------------------------------------------------------------
    def run(self) -> LoopResult:
        backend = self.backend
        frame = backend.start()
        self.cpg.reset(self.rng)
        if self.start == "standing":
            self.cpg.start_at_rest()
        self.action_filter.reset()
        self.pipeline.reset()
        if self.pipeline.needs_gyro_bias:  # heading_relative: the gyro at rest before the walk
            stationary = getattr(backend, "stationary_gyro", None)
            if stationary is None:
                raise HexpipeError(f"the {backend.name} backend cannot read the gyro at rest, "
                                   "which this policy's attitude input (heading_relative) needs")
            self.gyro_bias = self.pipeline.set_gyro_bias(
                stationary(self.pipeline.gyro_bias_samples))
        self.safety.start(frame.stamp_s, frame.joint_pos_rad)
        t_begin = frame.stamp_s
        self._record_events()
        # Backends with their own threads (the hiwonder bus worker) need the GIL while we wait.
        threaded = bool(getattr(backend, "threaded", False))
        pacer = (Pacer(self.period_s, self.clock, self.sleep, yield_in_spin=threaded)
                 if self.realtime else None)
        end_reason = "duration"
        ticks = 0
        # Guards (hexpipe.guards): a sensor clock that stops (a stuck driver, a huge latency)
        # must not stop the run's own clock, so durations and hold / stand-down times run on
        # max(sensor time, tick count x period); and a stop request ends the loop within the
        # stand-down time + 1 s of wall-clock time whatever the backend does.
        last_stamp, stalled_ticks = frame.stamp_s, 0
        stall_limit = max(3, math.ceil(self.safety.config.stale_timeout_s / self.period_s))
        stop_wall_budget_s = self.safety.config.stand_down_s + 1.0
        try:
            while True:
                tick_start = self.clock()
                self.timing.tick_start_s.append(tick_start)
                if ticks > 0:
                    try:
                        frame = backend.read()
                    except Exception as exc:  # noqa: BLE001 - any driver failure: safety stop
                        # No reading, no control: the servos keep the last (safe) command.
                        self.safety.trip(frame.stamp_s, "sensor_error",
                                         error=f"{type(exc).__name__}: {exc}")
                        end_reason = "safety_stop"
                        break
                    stalled_ticks = stalled_ticks + 1 if frame.stamp_s <= last_stamp else 0
                    last_stamp = max(last_stamp, frame.stamp_s)
                now = max(frame.stamp_s, t_begin + ticks * self.period_s)
                if stalled_ticks > stall_limit:
                    self.safety.trip(now, "sensor_stalled", ticks=stalled_ticks)
                stance = stance_mask_from_cpg(self.cpg)
                obs = self.pipeline.update(frame, stance)
                quat, joint_vel, stance = (self.pipeline.quat, self.pipeline.joint_vel,
                                           self.pipeline.stance)
                self.safety.check(frame, quat)
                if self._stop_reason is not None:
                    self.safety.request_stand_down(now, self._stop_reason)
                if self.duration_s is not None and now - t_begin >= self.duration_s:
                    self.safety.request_stand_down(now, "duration")
                action = np.zeros(ACTION_SIZE)
                t_pol = self.clock()
                if self.policy is not None and self.safety.state == SafetyState.RUN:
                    action = np.asarray(self.policy(obs), dtype=np.float64).reshape(ACTION_SIZE)
                    if not np.all(np.isfinite(action)):
                        self.safety.trip(now, "nan_action", action=action.tolist())
                        action = np.zeros(ACTION_SIZE)
                self.timing.policy_s.append(self.clock() - t_pol)
                radius = (self.cpg.hip_radius_frac() if self.action_filter.needs_radius
                          else 1.0)
                # the CPG's N0 (a switched set sets the active policy's); an excitation
                # driver has none
                command = self.mapping.apply(self.action_filter(action, radius),
                                             getattr(self.cpg, "nominal_rate_cpm",
                                                     self.nominal_rate_cpm))
                # The CPG integrates one loop period at its own cpg_dt (as the sim env does).
                targets = self.cpg.step(self.period_s, command)
                safe = self.safety.filter(targets, now, self.period_s)
                backend.command(safe, self.period_s)
                self.timing.compute_s.append(self.clock() - tick_start)
                self._record_tick(frame, quat, joint_vel, obs, stance, action, command,
                                  targets, safe)
                ticks += 1
                if self.on_tick is not None:
                    self.on_tick(ticks, now - t_begin)
                if self._abort or (self._stop_wall_s is not None and self.clock()
                                   - self._stop_wall_s > stop_wall_budget_s):
                    end_reason = "abort"
                    break
                if self.safety.finished(now):
                    end_reason = ("safety_stop" if self.safety.state == SafetyState.HOLD
                                  else ("duration" if self._stop_reason is None
                                        else "stand_down"))
                    break
                backend.advance(self.period_s)
                unstable = _physics_problem(backend)
                if unstable is not None:
                    self.safety.trip(now, "sim_unstable", detail=unstable)
                    self._record_events()
                    end_reason = "safety_stop"
                    break
                if pacer is not None:
                    pacer.wait(self.timing)
        finally:
            self._record_events()
            backend.close()
        duration = (frame.stamp_s - t_begin) if frame is not None else 0.0
        return LoopResult(ticks=ticks, duration_s=float(duration), end_reason=end_reason,
                          timing=self.timing.summary(), safety=self.safety.summary())

    # -- recording ------------------------------------------------------------------------------
    def _record_events(self) -> None:
        events = self.safety.pop_events()
        if self.recorder is None:
            return
        for ev in events:
            self.recorder.write_json(topics.SAFETY, round(ev.stamp_s * 1e9), ev.to_dict())

    def _record_tick(self, frame: SensorFrame, quat: np.ndarray, joint_vel: np.ndarray,
                     obs: np.ndarray, stance: np.ndarray, action: np.ndarray, command,
                     targets: np.ndarray, safe: np.ndarray) -> None:
        rec = self.recorder
        if rec is None:
            self.safety.pop_events()
            return
        ns = round(frame.stamp_s * 1e9)
        js_ns = round(frame.joint_pos_stamp_s * 1e9)
        rec.write_joint_state(topics.JOINT_STATES, js_ns, JOINT_NAMES, frame.joint_pos_rad,
                              joint_vel)
        read_s = frame.extra.get("joint_pos_stamps_s") if frame.extra else None
        if read_s is not None:
            # each joint's own read time (round-robin bus), beside the message's oldest stamp
            offsets = np.asarray(read_s, dtype=np.float64) - js_ns * 1e-9
            rec.write_json(topics.JOINT_READ_STAMPS, js_ns, {"read_offset_s": offsets})
        rec.write_joint_state(topics.JOINT_COMMANDS, ns, JOINT_NAMES, safe)
        rec.write_imu(round(frame.imu_stamp_s * 1e9), quat, frame.gyro_body_radps,
                      frame.accel_body_mps2)
        rec.write_json(topics.OBSERVATION, ns, {
            "obs": obs, "stance": stance.tolist(), "lin_vel_est_mps": obs[4:7],
            "v_leg_mps": self.estimator.v_leg_mps,
            "tilt_deg": math.degrees(self.safety.last_tilt_rad)})
        rec.write_json(topics.ACTION, ns, {
            "action": action, "rate_cpm": command.rate_cpm, "hip_scale": command.hip_scale,
            "policy": self.policy is not None, "safety_state": self.safety.state.value})
        state = self.cpg.state_dict() if hasattr(self.cpg, "state_dict") else {}
        rec.write_json(topics.CPG_STATE, ns, {**state, "targets_rad": targets})
        decision = getattr(self.policy, "decision", None)  # a PolicySwitcher's last decision
        if decision is not None:
            rec.write_json(topics.TERRAIN, ns, decision)
        gt = frame.extra.get("ground_truth") if frame.extra else None
        if gt is not None:
            rec.write_json(topics.GROUND_TRUTH, ns, gt)
        self._record_events()


def _physics_problem(backend) -> str | None:
    """Sim backends say whether their physics is still sane (NaN state, MuJoCo warnings)."""
    check = getattr(backend, "physics_problem", None)
    return check() if check is not None else None


@contextmanager
def stop_signals(loop: ControlLoop) -> Iterator[None]:
    """SIGINT / SIGTERM -> `loop.request_stop` while the block runs (main thread only)."""
    def handler(signum, _frame) -> None:
        loop.request_stop(signal.Signals(signum).name)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
