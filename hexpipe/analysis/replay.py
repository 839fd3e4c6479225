"""Replay a cleaned log through MuJoCo: the recorded joint targets drive the sim open loop.

The robot is the one simulated robot, `hexpipe.sim.robot.SimRobot` (the training env's and the
`sim` backend's): its model binding, parameter set, servo law and course drag.
- Scene: `load_replay_model` loads it as the sim env does (`hexpipe.sim.scene`: a terrain name
  or a course spec is built with its seed, a scene .xml is loaded as is, `flat` without the
  terrain package is the robot's flat scene), physics nominal or `params` applied with
  `hexpipe.sim.randomization.apply_params`.
- Start: the log's first joint angles and orientation; with ground truth (sim recordings) the
  exact world pose and velocities, otherwise the robot is set down at its standing height and
  settles for `settle_s` holding the first target (not part of the output).
- Drive: at the model timestep; recorded commands are held (zero-order hold) from their stamp,
  or ramped over `move_time_s` like SERVO_MOVE_TIME_WRITE with the robot's own servo law
  (`sim.robot.servo_ramp`, what `SimRobot.command` runs); recorded positions used as targets
  are interpolated linearly.
- Speed: `SimRobot.run` in chunks: `mujoco.rollout` (C++ loop, no Python per step), or a
  Python step loop on a course (its drag is applied per step). The state is kept only at the
  analysis grid, so a 10-minute log needs little memory.
The output is a `Trajectory` on the same grid as the real one, processed like the real IMU
(accelerometer -> gravity removed) so both sides go through identical code.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from hexpipe.analysis.prepare import CommandSchedule, InitialPose
from hexpipe.analysis.signals import quat_normalize, quat_to_rpy, remove_gravity
from hexpipe.analysis.trajectory import Trajectory
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES, SENSOR_ACC, SENSOR_GYRO, SENSOR_QUAT

FALL_TILT_RAD = 1.0  # roll or pitch beyond this (57 deg) counts as a fall


def load_replay_model(terrain: str, seed: int, work_dir: Path | None = None,
                      params: dict | None = None):
    """Compile the scene for `terrain` as the sim env does (`hexpipe.sim.scene.load_scene`: a
    name or a course spec is built with `seed`, a .xml path is loaded as is, `flat` without the
    terrain package is the robot's flat scene) and apply a parameter set (None: nominal).
    `work_dir` is not used any more (the scene builds in a temporary folder of its own).

    Returns (model, heightmap) with heightmap = (heights (rows, cols) [m], extent (xmin, xmax,
    ymin, ymax) [m]) of the scene's (first) heightfield, else None.
    """
    from hexpipe.analysis.rollout import heightmap
    from hexpipe.sim.scene import load_scene

    scene = load_scene(str(terrain), seed=seed)
    try:
        model = scene.model
    finally:
        scene.close()
    if params:
        from hexpipe.sim.randomization import apply_params

        apply_params(model, params)
    return model, heightmap(model)


class _ModelIndex:
    """Addresses of the named joints, actuators and sensors in a model."""

    def __init__(self, model) -> None:
        import mujoco

        def obj(kind, name):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise HexpipeError(f"the scene has no {kind.name[6:].lower()} '{name}'; build it "
                                   "with hexpipe's robot MJCF")
            return i

        jids = [obj(mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self.vadr = np.array([model.jnt_dofadr[j] for j in jids])
        self.act = np.array([obj(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES])

        def sens(name):
            s = obj(mujoco.mjtObj.mjOBJ_SENSOR, name)
            return slice(model.sensor_adr[s], model.sensor_adr[s] + model.sensor_dim[s])

        self.quat, self.gyro, self.acc = sens(SENSOR_QUAT), sens(SENSOR_GYRO), sens(SENSOR_ACC)
        self.key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        if model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise HexpipeError("the scene's first joint is not the torso's free joint")


def control_schedule(step_t_s: np.ndarray, dt_s: float, sched: CommandSchedule,
                     ctrl0: np.ndarray, move_time_s: float = 0.0) -> np.ndarray:
    """Joint targets (nstep, 18) for steps starting at `step_t_s` (see module docstring)."""
    from hexpipe.sim.robot import ramp_steps, servo_ramp

    nstep = len(step_t_s)
    if sched.source == "positions":
        # The target a step should reach is the recorded position at the step's end.
        out = np.empty((nstep, 18))
        for j in range(18):
            out[:, j] = np.interp(step_t_s + dt_s, sched.t_s, sched.q_rad[:, j])
        return out
    # Command k acts on the steps that start at or after its stamp.
    # (tolerance: stamps near epoch carry ~0.2 us of float64 rounding)
    first_step = np.searchsorted(step_t_s, sched.t_s - 0.01 * dt_s, side="left")
    out = np.empty((nstep, 18))
    current = np.asarray(ctrl0, dtype=np.float64).copy()
    at_start = np.flatnonzero(first_step <= 0)
    if len(at_start):  # the latest command at or before t0 is in force from the start
        current = sched.q_rad[at_start[-1]].copy()
    active = np.flatnonzero((first_step > 0) & (first_step < nstep))
    bounds = np.append(first_step[active], nstep)
    out[:bounds[0]] = current
    steps = ramp_steps(move_time_s, dt_s)  # 1: held from the command's step (no ramp)
    for n, k in enumerate(active):
        a, b = bounds[n], bounds[n + 1]
        if b <= a:  # a later command lands on the same step and wins
            continue
        # the move starts from the target in force (mid-move when the last one is not done)
        servo_ramp(out[a - 1], sched.q_rad[k], steps, out[a:b])
    return out


def replay(model, t_grid: np.ndarray, sched: CommandSchedule, init: InitialPose,
           move_time_s: float = 0.0, settle_s: float = 1.0, chunk_steps: int = 25_000,
           progress: Callable[[int, int], None] | None = None) -> Trajectory:
    """Run the sim robot over the grid's time span; returns the sim `Trajectory` on `t_grid`.

    `model` carries its physics (nominal, or a parameter set applied by `load_replay_model`);
    the robot runs it with the nominal parameter set on top (no latencies, noise or pushes:
    the log's own stamps carry the timing)."""
    import mujoco

    from hexpipe.control.sensor_model import SensorConfig
    from hexpipe.sim.robot import STATE_SPEC, SimRobot

    ix = _ModelIndex(model)
    dt = float(model.opt.timestep)
    k = round((t_grid[1] - t_grid[0]) / dt)
    if k < 1 or abs(k * dt - (t_grid[1] - t_grid[0])) > 1e-6 * dt:
        raise ValueError("grid step must be a whole number of model timesteps")
    robot = SimRobot(model, sensors=SensorConfig(bus="ideal"))
    robot.reset(None, np.random.default_rng(0))  # keyframe "home" (or the model's defaults)
    data = robot.data
    ctrl0 = np.clip(init.joint_pos_rad, robot.ctrl_lo, robot.ctrl_hi)
    data.qpos[ix.qadr] = init.joint_pos_rad
    data.qpos[3:7] = quat_normalize(init.quat_wxyz)[0]
    if init.pos_world_m is not None:
        data.qpos[0:3] = init.pos_world_m
    data.qvel[:] = 0.0
    if init.lin_vel_world_mps is not None:
        data.qvel[0:3] = init.lin_vel_world_mps
    if init.ang_vel_body_radps is not None:
        data.qvel[3:6] = init.ang_vel_body_radps
    if init.joint_vel_radps is not None:
        data.qvel[ix.vadr] = init.joint_vel_radps
    robot.hold(ctrl0)
    data.time = 0.0
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(model, data)
    if init.pos_world_m is None and settle_s > 0:
        robot.run(np.tile(ctrl0, (round(settle_s / dt), 1)))
        data.time = 0.0  # the settling does not count: the log starts now
    nstep = (len(t_grid) - 1) * k
    step_t = np.arange(nstep) * dt  # sim clock: 0 at t_grid[0]
    sched_sim = CommandSchedule(sched.t_s - t_grid[0], sched.q_rad, sched.source, sched.topic)
    lo, hi = robot.ctrl_lo, robot.ctrl_hi
    sched_sim.q_rad = np.clip(sched_sim.q_rad, lo, hi)
    ctrl = np.clip(control_schedule(step_t, dt, sched_sim, ctrl0, move_time_s), lo, hi)

    mujoco.mj_forward(model, data)
    samples_state = np.empty((len(t_grid), mujoco.mj_stateSize(model, STATE_SPEC)))
    samples_sens = np.empty((len(t_grid), model.nsensordata))
    mujoco.mj_getState(model, data, samples_state[0], STATE_SPEC)
    samples_sens[0] = data.sensordata
    done = 0
    while done < nstep:
        n = min(chunk_steps - chunk_steps % k, nstep - done) if chunk_steps >= k else k
        n = min(n, nstep - done)
        st, sd = robot.run(ctrl[done:done + n])
        # After step i (0-based within this chunk) the clock is at done + i + 1 steps.
        picks = np.arange(k - 1 - (done % k), n, k)
        j = (done + picks + 1) // k
        samples_state[j] = st[picks]
        samples_sens[j] = sd[picks]
        done += n
        _check_stable(model, data, st, done * model.opt.timestep)
        if progress is not None:
            progress(done, nstep)
    return _to_trajectory(model, ix, t_grid, samples_state, samples_sens, ctrl, k)


def _check_stable(model, data, states: np.ndarray, t_s: float) -> None:
    """Stop (SafetyStop, exit 3) when the replayed physics went unstable (hexpipe.guards)."""
    from hexpipe.errors import SafetyStop
    from hexpipe.guards import physics_unstable

    problem = physics_unstable(model, data)
    if problem is None and not np.isfinite(states).all():
        problem = "the replayed state holds NaN or Inf"
    if problem is not None:
        raise SafetyStop(f"replay: the simulation went unstable before t = {t_s:.2f} s "
                         f"({problem}); check --params (friction, masses, gains)")


def _to_trajectory(model, ix: _ModelIndex, t_grid, states, sens, ctrl_steps, k) -> Trajectory:
    qpos = states[:, 1:1 + model.nq]
    qvel = states[:, 1 + model.nq:1 + model.nq + model.nv]
    quat = quat_normalize(sens[:, ix.quat])
    acc_world = remove_gravity(sens[:, ix.acc], quat)
    jp, jv = qpos[:, ix.qadr], qvel[:, ix.vadr]
    # Servo torque from the position actuator law at each sample (rollout does not return
    # actuator forces): gain * ctrl + bias0 + bias1 * q + bias2 * qdot, clipped.
    step_idx = np.minimum(np.arange(len(t_grid)) * k, len(ctrl_steps) - 1)
    ctrl = ctrl_steps[step_idx]  # (joint order)
    gain = model.actuator_gainprm[ix.act, 0]
    bias = model.actuator_biasprm[ix.act, :3]
    torque = gain * ctrl + bias[:, 0] + bias[:, 1] * jp + bias[:, 2] * jv
    limited = model.actuator_forcelimited[ix.act].astype(bool)
    frc = model.actuator_forcerange[ix.act]
    torque = np.where(limited, np.clip(torque, frc[:, 0], frc[:, 1]), torque)
    rpy = quat_to_rpy(quat)
    fell = bool(np.any(np.abs(rpy[:, :2]) > FALL_TILT_RAD))
    mass = float(np.sum(model.body_mass[1:]))
    return Trajectory(t_s=np.asarray(t_grid, dtype=float), quat_wxyz=quat,
                      ang_vel_body_radps=sens[:, ix.gyro], pos_world_m=qpos[:, 0:3].copy(),
                      lin_vel_world_mps=qvel[:, 0:3].copy(), lin_acc_world_mps2=acc_world,
                      joint_pos_rad=jp.copy(), joint_vel_radps=jv.copy(), joint_torque_nm=torque,
                      joint_cmd_rad=ctrl, fell=fell, mass_kg=mass, meta={"label": "sim"})
