"""Make a recording by driving the sim with a simple open-loop tripod gait (no policy, no CPG).

For tests and benchmarks of `hexpipe compare`: the file has what a hexpipe run records
(`/joint_commands`, `/joint_states`, `/imu` with gravity in the accelerometer,
`/hexpipe/ground_truth`), written with hexpipe.logs' `McapRecorder`. Stepping mirrors the
replay's convention (a command holds from the step at its stamp), so replaying the file with
the same physics reproduces it up to the recorder's float precision.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hexpipe.robot.names import JOINT_NAMES, SENSOR_ACC, SENSOR_GYRO, SENSOR_QUAT, TRIPOD_GROUPS


def tripod_gait(t_s: np.ndarray, home_rad: np.ndarray, freq_hz: float = 1.0,
                hip_amp_rad: float = 0.25, lift_rad: float = 0.35,
                ankle_rad: float = 0.0) -> np.ndarray:
    """Joint targets (N, 18): hips swing forward while the knee lifts (and the ankle folds by
    `ankle_rad`), tripods in antiphase."""
    t = np.asarray(t_s, dtype=np.float64)
    q = np.tile(home_rad, (len(t), 1))
    for group, phase in zip(TRIPOD_GROUPS, (0.0, np.pi)):
        phi = 2 * np.pi * freq_hz * t + phase
        for leg in group:
            q[:, 3 * leg + 0] += -hip_amp_rad * np.cos(phi)  # back -> front during the swing
            q[:, 3 * leg + 1] += lift_rad * np.maximum(0.0, np.sin(phi))  # knee up in swing
            if ankle_rad:
                q[:, 3 * leg + 2] += ankle_rad * np.sin(phi)  # ankle: excites its servo too
    return q


def record_sim_gait(path: str | Path, duration_s: float = 10.0, model=None,
                    control_hz: float = 50.0, imu_every: int = 1, joints_every: int = 1,
                    freq_hz: float = 1.0, ramp_s: float = 1.0, latency_steps: int = 0,
                    positions_only: bool = False, imu: bool = True,
                    ground_truth: bool = True, ankle_rad: float = 0.0) -> Path:
    """Drive `model` (default: the flat scene, nominal physics) and write an MCAP to `path`.

    Commands go out at `control_hz`; the IMU and joint states are written every `imu_every`
    / `joints_every` control periods. The gait's amplitude ramps up over `ramp_s`.
    `latency_steps`: each command takes effect that many control periods after its stamp
    (action latency, for hexpipe calibrate's tests); `positions_only` leaves velocities out of
    /joint_states, `imu` / `ground_truth` False leave those topics out (a stripped robot log).
    """
    import mujoco

    from hexpipe.logs import topics
    from hexpipe.logs.recorder import McapRecorder

    if model is None:
        from hexpipe.robot.mjcf import load_model

        model = load_model()
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    act = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    qadr, vadr = model.jnt_qposadr[jid], model.jnt_dofadr[jid]

    def sens(name):
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        return slice(model.sensor_adr[s], model.sensor_adr[s] + model.sensor_dim[s])

    s_quat, s_gyro, s_acc = sens(SENSOR_QUAT), sens(SENSOR_GYRO), sens(SENSOR_ACC)
    home = model.key_ctrl[key][act].copy()
    steps = max(1, round(1.0 / (control_hz * model.opt.timestep)))
    n_ctrl = int(duration_s * control_hz)
    t_cmd = np.arange(n_ctrl) * steps * model.opt.timestep
    gait = tripod_gait(t_cmd, home, freq_hz=freq_hz, ankle_rad=ankle_rad)
    ramp = np.clip(t_cmd / ramp_s, 0.0, 1.0)[:, None] if ramp_s > 0 else 1.0
    targets = home + ramp * (gait - home)
    path = Path(path)
    meta = {"source": "hexpipe.analysis.sim_recording", "control_hz": control_hz,
            "gait_hz": freq_hz, "move_time_s": 0.0}  # commands held, not ramped
    with McapRecorder(path, metadata=meta) as rec:
        for i in range(n_ctrl):
            stamp_ns = round(data.time * 1e9)
            if i % joints_every == 0:
                rec.write_joint_state(topics.JOINT_STATES, stamp_ns, JOINT_NAMES,
                                      data.qpos[qadr],
                                      None if positions_only else data.qvel[vadr])
            if imu and i % imu_every == 0:
                rec.write_imu(stamp_ns, data.sensordata[s_quat], data.sensordata[s_gyro],
                              data.sensordata[s_acc])
            if ground_truth:
                rec.write_json(topics.GROUND_TRUTH, stamp_ns, {
                    "pos_world_m": data.qpos[0:3], "quat_wxyz": data.qpos[3:7],
                    "lin_vel_world_mps": data.qvel[0:3], "ang_vel_body_radps": data.qvel[3:6]})
            rec.write_joint_state(topics.JOINT_COMMANDS, stamp_ns, JOINT_NAMES, targets[i])
            data.ctrl[act] = targets[max(i - latency_steps, 0)]
            for _ in range(steps):
                mujoco.mj_step(model, data)
    return path
