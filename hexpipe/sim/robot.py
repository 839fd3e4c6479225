"""`SimRobot`: the one simulated JetHexa. The training env (`hexpipe.sim.env`) is its Gymnasium
face, the `sim` backend of `hexpipe run` (`hexpipe.runtime.sim_backend`) its `Backend` face.

It owns the MuJoCo model and data and everything between the policy's joint targets and the
sensor frame the observation pipeline reads:

| stage            | model                                                                  |
|------------------|------------------------------------------------------------------------|
| action latency   | a command takes effect `action_latency_steps` commands later           |
| servo ramp       | SERVO_MOVE_TIME_WRITE: the position target moves linearly from where it |
|                  | is to the new target over `move_time_s`, one physics step at a time     |
| pushes           | every `push_interval_s`, U(0, push_force_n) N horizontally for          |
|                  | `push_duration_s`, direction U(0, 2 pi)                                 |
| joint readback   | the bus model (`hexpipe.control.bus_model`): which joints are read in   |
|                  | each period and when; each reading quantized to 0.24 deg, with noise    |
| IMU              | gyro + accel (gravity in it) through the MPU6050 DLPF (first-order lag),|
|                  | bias per episode + white noise; no orientation (the pipeline filters)   |
| velocimeter      | body velocity + noise (sim only; `lin_vel_source: true`)                |
| obs latency      | `read()` returns the frame `obs_latency_steps` reads old                |

The numbers come from `hexpipe.control.sensor_model` (presets) and the physical parameter set
(`hexpipe.sim.params.PhysicalParams`). All randomness comes from the generator given to
`reset`, in a fixed order, so two faces driven the same way see the same frames.
"""

from __future__ import annotations

import copy
from collections import deque

import mujoco
import numpy as np

from hexpipe.control.bus_model import HOUSEKEEPING, BusModel
from hexpipe.control.frame import SensorFrame
from hexpipe.control.periods import DEFAULT_POLICY_DT_S
from hexpipe.control.sensor_model import SensorConfig
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import (
    JOINT_NAMES,
    LEGS,
    SENSOR_ACC,
    SENSOR_GYRO,
    SENSOR_VEL,
    TORSO_BODY,
)
from hexpipe.sim.drag import DragField
from hexpipe.sim.params import PhysicalParams, as_params
from hexpipe.sim.randomization import NominalModel, apply_params

N_JOINTS = len(JOINT_NAMES)
BUS_CACHE_TICKS = 20_000  # bus ticks replayed from the cache (400 s at 50 Hz)
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS  # what `SimRobot.run` returns per step


def ramp_steps(move_time_s: float, dt_s: float) -> int:
    """Physics steps a SERVO_MOVE_TIME_WRITE move of `move_time_s` takes (at least one)."""
    return max(int(round(max(move_time_s, 0.0) / dt_s)), 1)


def servo_ramp(start: np.ndarray, target: np.ndarray, steps: int, out: np.ndarray) -> None:
    """The servo's position target after each of the `len(out)` physics steps that follow a
    move command, written into `out` (rows = steps): from `start` (the target in force) towards
    `target` by (target - start) / steps per step, exactly `target` from step `steps` on.

    The same numbers `SimRobot.advance` produces step by step (the sums are sequential: a
    cumulative sum, not start + k * delta), so a replay built from it drives the physics exactly
    as the robot's own `command` does."""
    n = len(out)
    ramp = min(steps - 1, n)
    if ramp > 0:
        acc = np.empty((ramp + 1, len(start)))
        acc[0] = start
        acc[1:] = (target - start) / steps
        np.cumsum(acc, axis=0, out=acc)
        out[:ramp] = acc[1:]
    if steps <= n:
        out[steps - 1:] = target


class SimRobot:
    """A MuJoCo JetHexa with the robot's servo bus and sensors (module docstring).

    Args:
        model: a compiled scene with hexpipe's robot in it.
        sensors: preset, bus and velocity source (`SensorConfig`).
        policy_dt_s: the control period the bus model schedules reads for.
        sim_dt_s: physics step [s] (None: the model's).
        faults: optional test faults (`hexpipe.runtime.config.SimFaults`-like: push_torque_nm,
            push_at_s, push_duration_s, freeze_imu_at_s, freeze_joints_at_s).
        ground_truth: put the truth into every frame's `extra["ground_truth"]` (recordings).
        keyframe: the start pose.
    """

    def __init__(self, model: mujoco.MjModel, *, sensors: SensorConfig | None = None,
                 policy_dt_s: float = DEFAULT_POLICY_DT_S, sim_dt_s: float | None = None, faults=None,
                 ground_truth: bool = False, keyframe: str = "home") -> None:
        self.sensors = sensors or SensorConfig()
        self.noise = self.sensors.noise
        self.policy_dt_s = float(policy_dt_s)
        self.faults = faults
        self.ground_truth = ground_truth
        self.keyframe = keyframe
        self.sim_dt_s = sim_dt_s
        self.bus = BusModel(self.sensors.bus, self.policy_dt_s)
        # The bus schedule is the same in every episode (the model restarts at reset): the
        # first BUS_CACHE_TICKS ticks are generated once, by a model of their own that is never
        # reset, and replayed grouped by physics step (`_bus_samples`); an episode that runs
        # longer continues live from a copy of that model's state at the cache's end.
        self._bus_source = BusModel(self.sensors.bus, self.policy_dt_s)
        self._bus_ticks: list[list[tuple[int, float]]] = []
        self._bus_plans: dict[int, list] = {}
        self._bus_snapshot: BusModel | None = None
        self._bus_live: BusModel | None = None
        self._bus_tick = 0
        self.params = PhysicalParams()
        self.bind(model)

    # ---- model binding ------------------------------------------------------------------------
    def bind(self, model: mujoco.MjModel) -> None:
        """(Re)bind everything that depends on the compiled model (after a terrain rebuild)."""
        self.model = m = model
        if self.sim_dt_s is not None:
            m.opt.timestep = self.sim_dt_s
        self.data = mujoco.MjData(m)
        self.dt_s = float(m.opt.timestep)
        self.nominal = NominalModel(m)

        def sensor(name: str) -> slice:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sid < 0:
                raise HexpipeError(f"scene has no sensor '{name}'; build it with hexpipe's "
                                   "robot MJCF (hexpipe robot / build-terrain)")
            return slice(int(m.sensor_adr[sid]), int(m.sensor_adr[sid] + m.sensor_dim[sid]))

        gyro, acc = sensor(SENSOR_GYRO), sensor(SENSOR_ACC)
        if gyro.stop != acc.start:
            raise HexpipeError("the scene's gyro and accelerometer sensors must be adjacent")
        self._s_imu = slice(gyro.start, acc.stop)  # gyro 3, accel 3
        self._s_vel = sensor(SENSOR_VEL)
        act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in JOINT_NAMES]
        if min(act) < 0:
            raise HexpipeError("scene lacks the 18 position actuators named like the joints")
        self._act = np.asarray(act)
        self._act_all = bool(np.array_equal(self._act, np.arange(m.nu)))
        self.ctrl_lo = m.actuator_ctrlrange[self._act, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[self._act, 1].copy()
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self._qadr_list = [int(a) for a in self._qadr]
        self._bus_plans = {}  # grouped by this model's physics step
        self._vadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
        self.torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        touch = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{leg}_foot_touch")
                 for leg in LEGS]
        self._s_touch = [int(m.sensor_adr[t]) for t in touch] if min(touch) >= 0 else None
        self._key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, self.keyframe)
        # MPU6050 DLPF as a first-order lag per physics step (accel and gyro delays).
        lag = np.repeat([self.noise.gyro_lag_s, self.noise.accel_lag_s], 3)
        self._dlpf_alpha = self.dt_s / (lag + self.dt_s)
        self._dlpf_weights: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._imu_buffers: dict[int, np.ndarray] = {}
        self._bind_terrain(m)

    def _bind_terrain(self, m: mujoco.MjModel) -> None:
        """What the scene says about its ground: a course's segments (labels along x) and the
        vegetation drag that depends on position (hexpipe.sim.drag; None: none or MuJoCo's
        global viscosity, as on single terrains)."""
        from hexpipe.terrain.course import course_from_model, terrain_name_of

        self.course = course_from_model(m)
        self.terrain_name = terrain_name_of(m)
        self.drag = DragField.from_model(m)

    def _imu_buffer(self, n: int) -> np.ndarray:
        """(n, 6) scratch for one period's raw IMU samples, and the DLPF weights for n."""
        if n not in self._imu_buffers:
            self._imu_buffers[n] = np.empty((n, 6))
            a = self._dlpf_alpha
            k = np.arange(n)[:, None]  # sample k of n: weight a (1 - a)^(n - 1 - k)
            self._dlpf_weights[n] = ((1.0 - a) ** n, a * (1.0 - a) ** (n - 1 - k))
        return self._imu_buffers[n]

    # ---- episode ------------------------------------------------------------------------------
    def reset(self, params: PhysicalParams | dict | None, rng: np.random.Generator) -> SensorFrame:
        """Apply `params`, go to the start pose, draw the episode's biases; the first frame."""
        p = self.params = as_params(params)
        self.rng = rng
        m, d = self.model, self.data
        apply_params(m, p, self.nominal)
        if self.drag is not None:
            self.drag.bind(m)  # coefficients from the (randomized) masses and inertias
        if self._key >= 0:
            mujoco.mj_resetDataKeyframe(m, d, self._key)
        else:
            mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        n = self.noise
        k = self._noise_scale = float(p.sensor_noise_scale)
        self._imu_bias = np.concatenate([
            rng.uniform(-n.gyro_bias_radps, n.gyro_bias_radps, 3) + np.asarray(p.gyro_bias_radps),
            rng.uniform(-n.accel_bias_mps2, n.accel_bias_mps2, 3)])
        self._imu_std = k * np.repeat([n.gyro_noise_radps, n.accel_noise_mps2], 3)
        self._vel_std = k * n.lin_vel_noise_mps
        self._joint_std = k * n.joint_noise_rad
        # DLPF state, settled at the start: a robot standing still (mj_forward leaves the
        # accelerometer unset before the first step).
        self._imu = np.zeros(6)
        if self.torso >= 0:
            self._imu[3:] = d.xmat[self.torso].reshape(3, 3).T @ np.array([0.0, 0.0, 9.81])
        self.targets = d.ctrl[self._act].copy()
        self._ramp_delta = np.zeros(N_JOINTS)
        self._ramp_left = 0
        self._commands: deque = deque([self.targets.copy()] * p.action_latency_steps)
        self._push_next_s = float(p.push_interval_s) if p.push_interval_s else np.inf
        self._push_until_s, self._push_force = -1.0, np.zeros(3)
        d.xfrc_applied[:] = 0.0
        self._frozen: dict[str, tuple] = {}
        self.bus.reset()
        self._bus_tick, self._bus_live = 0, None
        self._q_read = self._quantize(d.qpos[self._qadr] + self._joint_noise(N_JOINTS))
        self._q_stamp = np.full(N_JOINTS, float(d.time))  # start-up reads every servo once
        frame = self._sense()
        self._frames: deque = deque([frame] * (p.obs_latency_steps + 1),
                                    maxlen=p.obs_latency_steps + 1)
        return frame

    def stationary_gyro(self, n: int) -> np.ndarray:
        """`n` gyro readings of the robot standing still (n, 3) [rad/s]: the episode's bias
        plus the preset's white noise (the true rate is 0), from the robot's own stream --
        what averaging n real readings at rest before a walk leaves as the bias estimate."""
        return self._imu_bias[:3] + self.rng.standard_normal((int(n), 3)) * self._imu_std[:3]

    def command(self, joint_targets_rad: np.ndarray, move_time_s: float) -> None:
        """Start a servo move (the one commanded `action_latency_steps` calls ago)."""
        targets = np.minimum(np.maximum(joint_targets_rad, self.ctrl_lo), self.ctrl_hi)
        self._commands.append(targets)
        target = self._commands.popleft()
        ctrl = self.data.ctrl if self._act_all else self.data.ctrl[self._act]
        steps = ramp_steps(move_time_s, self.dt_s)
        self._ramp_delta = (target - ctrl) / steps
        self._ramp_left = steps
        self.targets = target

    def advance(self, dt_s: float) -> None:
        """Step physics for `dt_s`: servo ramp, pushes, DLPF, and this period's bus reads."""
        m, d = self.model, self.data
        n = max(int(round(dt_s / self.dt_s)), 1)
        self._maybe_push()
        samples = self._bus_samples(n)
        sd_imu = d.sensordata[self._s_imu]
        buf = self._imu_buffer(n)
        ctrl = d.ctrl
        torque = self._fault_torque_active()
        drag = self.drag
        t0 = float(d.time)
        step = mujoco.mj_step
        ramp_left, delta, act_all = self._ramp_left, self._ramp_delta, self._act_all
        noise = None
        if samples and self._joint_std > 0:  # one draw for the period's reads, in bus order
            noise = self._joint_noise(sum(len(g) for g in samples.values())).tolist()
        for i in range(n):
            if samples is not None and i in samples:
                self._sample(samples[i], t0, noise)
            if ramp_left > 0:
                ramp_left -= 1
                if ramp_left == 0:
                    self._set_ctrl(self.targets)
                elif act_all:
                    np.add(ctrl, delta, out=ctrl)
                else:
                    ctrl[self._act] += delta
            if torque:
                self._apply_fault_torque()
            if drag is None:
                step(m, d)
            else:
                drag.step(m, d)
            buf[i] = sd_imu
        self._ramp_left = ramp_left
        # The DLPF over this period's samples in one go: y_n = y_{n-1} + a (x_n - y_{n-1}).
        decay, weights = self._dlpf_weights[n]
        self._imu = decay * self._imu + (weights * buf).sum(axis=0)
        if samples is None:  # ideal bus: every joint at the end of the period
            self._q_read = self._quantize(d.qpos[self._qadr] + self._joint_noise(N_JOINTS))
            self._q_stamp[:] = float(d.time)
        elif n in samples:
            self._sample(samples[n], t0, noise)

    def hold(self, joint_targets_rad: np.ndarray) -> None:
        """Set the servo targets at once (no move in progress): a replay's start pose."""
        self.targets = np.minimum(np.maximum(joint_targets_rad, self.ctrl_lo), self.ctrl_hi)
        self._ramp_left = 0
        self._set_ctrl(self.targets)

    def run(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physics steps driven by given servo targets, one row of 18 per step (a replay of
        recorded commands: its schedule is built with `servo_ramp`, the law `command` runs).
        Fault torques and the course drag act as in `advance`; pushes, bus reads and sensor
        noise do not (the caller reads the physics itself).

        Returns the state (`STATE_SPEC`) and the sensordata after every step, (n, nstate) and
        (n, nsensordata). Without drag or fault torques the steps run in `mujoco.rollout` (no
        Python per step; the same numbers as stepping here, warm start included)."""
        m, d = self.model, self.data
        targets = np.minimum(np.maximum(np.asarray(targets, dtype=np.float64), self.ctrl_lo),
                             self.ctrl_hi)
        n = len(targets)
        states = np.empty((n, mujoco.mj_stateSize(m, STATE_SPEC)))
        sens = np.empty((n, m.nsensordata))
        if n == 0:
            return states, sens
        if self._act_all:
            controls = targets
        else:
            controls = np.tile(d.ctrl, (n, 1))
            controls[:, self._act] = targets
        torque = self._fault_torque_active()
        if self.drag is None and not torque and self._rollout() is not None:
            state0 = np.empty((1, states.shape[1]))
            mujoco.mj_getState(m, d, state0[0], STATE_SPEC)
            self._rollout().rollout(
                [m], [d], state0, controls[None], control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
                skip_checks=True, nstep=n, initial_warmstart=d.qacc_warmstart[None].copy(),
                state=states[None], sensordata=sens[None])
        else:
            ctrl = d.ctrl
            for i in range(n):
                ctrl[:] = controls[i]
                if torque:
                    self._apply_fault_torque()
                if self.drag is None:
                    mujoco.mj_step(m, d)
                else:
                    self.drag.step(m, d)
                mujoco.mj_getState(m, d, states[i], STATE_SPEC)
                sens[i] = d.sensordata
        self.targets = targets[-1].copy()
        self._ramp_left = 0
        return states, sens

    def _rollout(self):
        """A thread-less `mujoco.rollout.Rollout` (None where this MuJoCo has none)."""
        if not hasattr(self, "_rollout_pool"):
            try:
                from mujoco.rollout import Rollout

                self._rollout_pool = Rollout(nthread=0)
            except ImportError:
                self._rollout_pool = None
        return self._rollout_pool

    def read(self) -> SensorFrame:
        """The frame `obs_latency_steps` reads old (0: now)."""
        self._frames.append(self._sense())
        return self._frames[0]

    # ---- internals ----------------------------------------------------------------------------
    def _set_ctrl(self, values: np.ndarray) -> None:
        if self._act_all:
            self.data.ctrl[:] = values
        else:
            self.data.ctrl[self._act] = values

    def _quantize(self, q: np.ndarray) -> np.ndarray:
        step = self.noise.joint_resolution_rad
        return np.round(q / step) * step if step > 0 else q

    def _joint_noise(self, size: int):
        return self.rng.normal(0.0, self._joint_std, size) if self._joint_std > 0 else 0.0

    def _bus_samples(self, n: int) -> dict[int, list[tuple[int, float]]] | None:
        """{physics step index: (joints, offsets_s)}: the reads of this period (the bus
        model's next tick), each taken from the state at the last physics step at or before
        its reply's arrival."""
        if self.bus.kind == "ideal":
            return None
        tick = self._bus_tick
        self._bus_tick = tick + 1
        plan = self._bus_plans.get(n)
        if plan is not None and tick < len(plan):
            return plan[tick]
        if tick >= BUS_CACHE_TICKS:  # a long episode: on from the cache's end, live
            if self._bus_live is None:
                self._bus_live = copy.deepcopy(self._bus_snapshot)
            return self._group_reads(self._bus_live.tick(), n)
        raw = self._bus_ticks
        while len(raw) <= tick:
            raw.append(self._bus_source.tick())
            if len(raw) == BUS_CACHE_TICKS:
                self._bus_snapshot = copy.deepcopy(self._bus_source)
        plan = self._bus_plans.setdefault(n, [])
        while len(plan) <= tick:
            plan.append(self._group_reads(raw[len(plan)], n))
        return plan[tick]

    def _group_reads(self, reads: list[tuple[int, float]],
                     n: int) -> dict[int, list[tuple[int, float]]]:
        groups: dict[int, list[tuple[int, float]]] = {}
        for joint, offset in reads:
            if joint == HOUSEKEEPING:
                continue
            k = min(int(offset / self.dt_s + 1e-9), n)
            groups.setdefault(k, []).append((joint, float(offset)))
        return groups

    def _sample(self, reads: list[tuple[int, float]], t0: float,
                noise: list[float] | None) -> None:
        """The reads of one physics step (scalar: 1-2 joints, cheaper than fancy indexing);
        `noise`: the period's joint noise, consumed from the front."""
        qpos, qadr, step = self.data.qpos, self._qadr_list, self.noise.joint_resolution_rad
        q_read, q_stamp = self._q_read, self._q_stamp
        for j, offset in reads:
            q = float(qpos[qadr[j]]) + (noise.pop(0) if noise is not None else 0.0)
            q_read[j] = round(q / step) * step if step > 0 else q
            q_stamp[j] = t0 + offset

    def _maybe_push(self) -> None:
        p, d = self.params, self.data
        if p.push_force_n <= 0 or self.torso < 0:
            return
        t = float(d.time)
        if t >= self._push_next_s:
            angle = self.rng.uniform(0.0, 2.0 * np.pi)
            magnitude = self.rng.uniform(0.0, p.push_force_n)
            self._push_force = magnitude * np.array([np.cos(angle), np.sin(angle), 0.0])
            self._push_until_s = t + p.push_duration_s
            self._push_next_s = t + float(p.push_interval_s)
        d.xfrc_applied[self.torso, 0:3] = self._push_force if t < self._push_until_s else 0.0

    def _fault_torque_active(self) -> bool:
        f = self.faults
        return f is not None and f.push_at_s is not None and self.torso >= 0

    def _apply_fault_torque(self) -> None:
        f, d = self.faults, self.data
        pushing = f.push_at_s <= d.time < f.push_at_s + f.push_duration_s
        rot = d.xmat[self.torso].reshape(3, 3)
        d.xfrc_applied[self.torso, 3:6] = rot @ np.asarray(f.push_torque_nm) if pushing else 0.0

    def _sense(self) -> SensorFrame:
        d = self.data
        t = float(d.time)
        noise = self.rng.standard_normal(9)  # gyro 3, accel 3, velocimeter 3
        imu = self._imu + self._imu_bias + noise[:6] * self._imu_std
        vel = d.sensordata[self._s_vel] + noise[6:] * self._vel_std
        q, stamps = self._q_read.copy(), self._q_stamp.copy()
        gyro, accel, imu_stamp = imu[:3], imu[3:], t
        f = self.faults
        if f is not None:
            if f.freeze_joints_at_s is not None and t >= f.freeze_joints_at_s:
                q, stamps = self._freeze("joints", (q, stamps))
            if f.freeze_imu_at_s is not None and t >= f.freeze_imu_at_s:
                gyro, accel, imu_stamp = self._freeze("imu", (gyro, accel, t))
        extra = {"joint_pos_stamps_s": stamps, "lin_vel_body_mps": vel}
        if self.ground_truth:
            extra["ground_truth"] = self.truth_summary()
        return SensorFrame(stamp_s=t, joint_pos_rad=q,
                           joint_pos_stamp_s=float(np.minimum.reduce(stamps)),
                           gyro_body_radps=gyro, accel_body_mps2=accel, imu_stamp_s=imu_stamp,
                           quat_wxyz=None, extra=extra)

    def _freeze(self, key: str, values: tuple) -> tuple:
        """The first frozen reading is kept and returned from then on (a sensor that died)."""
        return self._frozen.setdefault(key, tuple(np.copy(v) if isinstance(v, np.ndarray)
                                                  else v for v in values))

    # ---- truth --------------------------------------------------------------------------------
    def truth_summary(self) -> dict:
        """World pose and velocity of the torso, body-frame velocity, foot contacts."""
        d = self.data
        gt = {"pos_world_m": d.qpos[0:3].copy(), "quat_wxyz": d.qpos[3:7].copy(),
              "lin_vel_world_mps": d.qvel[0:3].copy(),
              "lin_vel_body_mps": d.sensordata[self._s_vel].copy(),
              "ang_vel_body_radps": d.qvel[3:6].copy()}
        if self._s_touch is not None:
            gt["foot_contact"] = [bool(d.sensordata[a] > 0) for a in self._s_touch]
        if self.course is not None:
            gt["terrain_label"] = self.terrain_label()
        return gt

    def segment(self) -> int | None:
        """Index of the course segment under the torso (None: not a course)."""
        if self.course is None:
            return None
        return self.course.segment_at(float(self.data.qpos[0]))

    def terrain_label(self) -> str | None:
        """Ground-truth terrain under the torso: the course segment's label at the torso's x,
        or the single terrain's name (None for a scene that does not say)."""
        if self.course is None:
            return self.terrain_name
        return self.course.labels[self.course.segment_at(float(self.data.qpos[0]))]

    def joint_pos_true(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    def joint_vel_true(self) -> np.ndarray:
        return self.data.qvel[self._vadr].copy()

    def expected_joint_age_s(self) -> float:
        return self.bus.expected_joint_age_s()
