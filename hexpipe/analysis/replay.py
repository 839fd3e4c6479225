"""Replay a cleaned log through MuJoCo: the recorded joint targets drive the sim open loop.

- Scene: `load_replay_model` builds it like the sim env (`hexpipe.terrain.build(name, seed)`,
  a scene .xml as is, or the robot package's flat scene), physics nominal or
  `params` applied with `hexpipe.sim.randomization.apply_params`.
- Start: the log's first joint angles and orientation; with ground truth (sim recordings) the
  exact world pose and velocities, otherwise the robot is set down at its standing height and
  settles for `settle_s` holding the first target (not part of the output).
- Drive: at the model timestep; recorded commands are held (zero-order hold) from their stamp,
  or ramped linearly over `move_time_s` like SERVO_MOVE_TIME_WRITE (the runtime's sim backend
  does the same); recorded positions used as targets are interpolated linearly.
- Speed: `mujoco.rollout` in chunks (C++ loop, no Python per step); the state is kept only at
  the analysis grid, so a 10-minute log needs little memory.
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


def load_replay_model(terrain: str, seed: int, work_dir: Path, params: dict | None = None):
    """Compile the scene for `terrain` (as the sim env does: a name is built with
    `hexpipe.terrain.build(name, seed)`, a .xml path is loaded as is, `flat` without the
    terrain package is the robot's flat scene) and apply a parameter set (None: nominal).

    Returns (model, heightmap) with heightmap = (heights (rows, cols) [m], extent (xmin, xmax,
    ymin, ymax) [m]) of a built heightfield terrain, else None.
    """
    import mujoco

    heightmap = None
    from hexpipe.terrain.course import is_course

    if is_course(terrain):
        raise HexpipeError(f"'{terrain}' is a course whose vegetation drag is applied by the "
                           "simulated robot, which this open-loop replay does not run; compare "
                           "it with --closed-loop --policy policy.onnx")
    if str(terrain).endswith(".xml"):
        scene = Path(terrain)
        if not scene.is_file():
            raise HexpipeError(f"scene file '{scene}' does not exist; build it with "
                               "`hexpipe build-terrain` or pass a terrain name")
    else:
        from hexpipe.terrain.names import resolve_name

        name = resolve_name(terrain)
        try:
            from hexpipe.terrain import build, load_height_map
        except ImportError:
            if name != "flat":
                raise HexpipeError(f"terrain '{name}' needs the hexpipe.terrain package; "
                                   "use --terrain flat or a scene .xml") from None
            build = None
        if build is None:
            scene = None
        else:
            scene = build(name, seed=seed, out_dir=Path(work_dir) / "terrain", preview=False)
            hm = load_height_map(scene.parent)
            if hm.heights_m is not None:
                heightmap = (hm.heights_m, hm.extent_m)
    if scene is None:
        from hexpipe.robot.mjcf import load_model

        model = load_model()
    else:
        try:
            model = mujoco.MjModel.from_xml_path(str(scene))
        except ValueError as exc:
            detail = " ".join(str(exc).split())[:300]
            raise HexpipeError(f"cannot load scene '{scene}' ({detail}); rebuild it with "
                               "`hexpipe build-terrain`") from None
    from hexpipe.terrain.course import drag_profile_of

    drag = drag_profile_of(model)
    if drag is not None and drag[1].max() > 0:  # a course (issue 14): drag lives in SimRobot
        raise HexpipeError(f"'{terrain}' is a course whose vegetation drag is applied by the "
                           "simulated robot, which this open-loop replay does not run; compare "
                           "it with --closed-loop --policy policy.onnx")
    if params:
        from hexpipe.sim.randomization import apply_params

        apply_params(model, params)
    return model, heightmap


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
    for n, k in enumerate(active):
        a, b = bounds[n], bounds[n + 1]
        if b <= a:  # a later command lands on the same step and wins
            continue
        if move_time_s > 0:
            start_value = out[a - 1]
            alpha = np.clip((step_t_s[a:b] + dt_s - step_t_s[a]) / move_time_s, 0.0, 1.0)
            out[a:b] = start_value + alpha[:, None] * (sched.q_rad[k] - start_value)
        else:
            out[a:b] = sched.q_rad[k]
    return out


def replay(model, t_grid: np.ndarray, sched: CommandSchedule, init: InitialPose,
           move_time_s: float = 0.0, settle_s: float = 1.0, chunk_steps: int = 25_000,
           progress: Callable[[int, int], None] | None = None) -> Trajectory:
    """Run the sim over the grid's time span; returns the sim `Trajectory` on `t_grid`."""
    import mujoco
    from mujoco import rollout

    ix = _ModelIndex(model)
    dt = float(model.opt.timestep)
    k = round((t_grid[1] - t_grid[0]) / dt)
    if k < 1 or abs(k * dt - (t_grid[1] - t_grid[0])) > 1e-6 * dt:
        raise ValueError("grid step must be a whole number of model timesteps")
    data = mujoco.MjData(model)
    if ix.key >= 0:
        mujoco.mj_resetDataKeyframe(model, data, ix.key)
    else:
        mujoco.mj_resetData(model, data)
    ctrl0 = np.clip(init.joint_pos_rad, model.actuator_ctrlrange[ix.act, 0],
                    model.actuator_ctrlrange[ix.act, 1])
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
    data.ctrl[ix.act] = ctrl0
    data.time = 0.0
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)

    ctrl_full = np.tile(data.ctrl, (1, 1))[0].copy()
    if init.pos_world_m is None and settle_s > 0:
        nsettle = round(settle_s / dt)
        states, _ = rollout.rollout(model, data, state[None], ctrl_full[None, None, :],
                                    nstep=nsettle)
        state = states[0, -1].copy()
        state[0] = 0.0  # the settling does not count: the log starts now
    nstep = (len(t_grid) - 1) * k
    step_t = np.arange(nstep) * dt  # sim clock: 0 at t_grid[0]
    sched_sim = CommandSchedule(sched.t_s - t_grid[0], sched.q_rad, sched.source, sched.topic)
    ctrl = control_schedule(step_t, dt, sched_sim, ctrl0, move_time_s)
    lo, hi = model.actuator_ctrlrange[ix.act, 0], model.actuator_ctrlrange[ix.act, 1]
    ctrl = np.clip(ctrl, lo, hi)

    nstate = len(state)
    samples_state = np.empty((len(t_grid), nstate))
    samples_sens = np.empty((len(t_grid), model.nsensordata))
    samples_state[0] = state
    mujoco.mj_setState(model, data, state, spec)
    mujoco.mj_forward(model, data)
    samples_sens[0] = data.sensordata
    full_ctrl = np.tile(data.ctrl, (nstep, 1))
    full_ctrl[:, ix.act] = ctrl
    done = 0
    while done < nstep:
        n = min(chunk_steps - chunk_steps % k, nstep - done) if chunk_steps >= k else k
        n = min(n, nstep - done)
        st, sd = rollout.rollout(model, data, state[None], full_ctrl[None, done:done + n])
        # After step i (0-based within this chunk) the clock is at done + i + 1 steps.
        picks = np.arange(k - 1 - (done % k), n, k)
        j = (done + picks + 1) // k
        samples_state[j] = st[0, picks]
        samples_sens[j] = sd[0, picks]
        state = st[0, -1].copy()
        done += n
        _check_stable(model, data, st, done * model.opt.timestep)
        if progress is not None:
            progress(done, nstep)
    return _to_trajectory(model, ix, t_grid, samples_state, samples_sens, full_ctrl, k)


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


def _to_trajectory(model, ix: _ModelIndex, t_grid, states, sens, full_ctrl, k) -> Trajectory:
    qpos = states[:, 1:1 + model.nq]
    qvel = states[:, 1 + model.nq:1 + model.nq + model.nv]
    quat = quat_normalize(sens[:, ix.quat])
    acc_world = remove_gravity(sens[:, ix.acc], quat)
    jp, jv = qpos[:, ix.qadr], qvel[:, ix.vadr]
    # Servo torque from the position actuator law at each sample (rollout does not return
    # actuator forces): gain * ctrl + bias0 + bias1 * q + bias2 * qdot, clipped.
    step_idx = np.minimum(np.arange(len(t_grid)) * k, len(full_ctrl) - 1)
    ctrl = full_ctrl[step_idx][:, ix.act]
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
