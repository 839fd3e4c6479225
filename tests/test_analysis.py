"""Analysis room: metrics against synthetic signals with known answers, signals, plots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexpipe.analysis.metrics import (
    METRIC_NAMES,
    aggregate,
    count_exceedances,
    trajectory_metrics,
)
from hexpipe.analysis.signals import (
    cycle_average,
    moving_average,
    quat_to_rotmat,
    quat_to_rpy,
    remove_gravity,
    yaw_to_quat,
)
from hexpipe.analysis.trajectory import Trajectory

DT = 0.01  # [s] 100 Hz


def _still(n: int, yaw_rad: float = 0.0, **kw) -> Trajectory:
    t = np.arange(n) * DT
    return Trajectory(t_s=t, quat_wxyz=np.repeat(yaw_to_quat(yaw_rad), n, axis=0),
                      ang_vel_body_radps=np.zeros((n, 3)), **kw)


def test_vertical_accel_std_of_a_sine():
    t = np.arange(2000) * DT
    amp, f = 0.3, 2.0
    acc = np.zeros((len(t), 3))
    acc[:, 2] = amp * np.sin(2 * np.pi * f * t)
    m = trajectory_metrics(_still(len(t), lin_acc_world_mps2=acc))
    assert m["vertical_accel_std"] == pytest.approx(amp / math.sqrt(2), rel=0.01)


def test_exceedances_count_events_not_samples():
    t = np.arange(1000) * DT  # 10 s
    acc = np.zeros((len(t), 3))
    acc[:, 2] = 0.8 * np.sin(2 * np.pi * 1.0 * t)  # |a| > 0.5 twice per period
    m = trajectory_metrics(_still(len(t), lin_acc_world_mps2=acc))
    assert m["exceedances_per_10s"] == pytest.approx(20.0 * 10.0 / 9.99)  # duration t[-1]-t[0]
    assert count_exceedances(np.array([0, 1, 1, 0, -1, 0, 1]), 0.5) == 3
    assert count_exceedances(np.array([1.0, 0.0]), 0.5) == 1


def test_angular_accel_std_of_sine_rates():
    t = np.arange(3000) * DT
    b, f = 0.05, 1.5
    w = np.zeros((len(t), 3))
    w[:, 0] = b * np.sin(2 * np.pi * f * t)
    w[:, 1] = 2 * b * np.cos(2 * np.pi * f * t)
    traj = Trajectory(t_s=t, quat_wxyz=np.tile([1.0, 0, 0, 0], (len(t), 1)),
                      ang_vel_body_radps=w)
    m = trajectory_metrics(traj)
    expected = b * 2 * np.pi * f / math.sqrt(2)
    assert m["roll_angular_accel_std"] == pytest.approx(expected, rel=0.02)
    assert m["pitch_angular_accel_std"] == pytest.approx(2 * expected, rel=0.02)


def test_lateral_deviation_on_a_slanted_straight_line():
    # Heading 30 deg; the path drifts left linearly to 0.1 m at 2 m forward, then 0.6 m at 4 m:
    # only the first 2 m count.
    yaw = math.radians(30)
    fwd, left = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    s = np.linspace(0, 4.0, 801)
    lat = np.where(s <= 2.0, 0.05 * s, 0.1 + 0.25 * (s - 2.0))
    pos = np.zeros((len(s), 3))
    pos[:, :2] = np.array([1.0, -2.0]) + s[:, None] * fwd + lat[:, None] * left
    traj = _still(len(s), yaw_rad=yaw, pos_world_m=pos)
    m = trajectory_metrics(traj)
    assert m["max_lateral_deviation_m"] == pytest.approx(0.1, abs=1e-3)
    assert m["max_lateral_deviation_episode_m"] == pytest.approx(0.6, abs=1e-3)
    assert m["lateral_window_complete"] == 1
    short = trajectory_metrics(_still(391, yaw_rad=yaw, pos_world_m=pos[:391]))
    assert short["lateral_window_complete"] == 0  # stopped at 1.95 m: the window is not passed
    assert m["mean_forward_speed"] == pytest.approx(4.0 / traj.duration_s)
    assert m["speed_error"] == pytest.approx(abs(4.0 / traj.duration_s - 0.1))


def test_time_to_target_on_a_ramp():
    t = np.arange(600) * DT  # 6 s
    v = np.clip(0.1 * t, 0.0, 0.1)  # 0 -> 0.1 m/s over 1 s, then held
    vel = np.zeros((len(t), 3))
    vel[:, 0] = v
    m = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel), v_tar_mps=0.1)
    # the 1 s centred mean (settle_speed_window_s) of this ramp reaches 0.09 at
    # t = 0.5 + 1 - sqrt(0.2) (the window straddles the ramp's end; the raw ramp: 0.9 s)
    assert m["time_to_target_speed_s"] == pytest.approx(1.5 - math.sqrt(0.2), abs=0.011)
    raw = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel), v_tar_mps=0.1,
                             settle_speed_window_s=0.0)
    assert raw["time_to_target_speed_s"] == pytest.approx(0.9, abs=0.011)
    assert raw["time_to_reach_target_speed_s"] == pytest.approx(0.9, abs=0.011)
    assert m["mean_forward_speed"] == pytest.approx(np.mean(v))
    # Passing through the band is not reaching the target: it must stay (settle_hold_s).
    over = vel.copy()
    over[:, 0] = np.clip(0.1 * t, 0.0, 0.2)
    through = trajectory_metrics(_still(len(t), lin_vel_world_mps=over), v_tar_mps=0.1)
    assert through["time_to_target_speed_s"] is None
    # ... while the paper's reading (first reach, then oscillate near it) counts the crossing
    # (the centred mean of a ramp that keeps rising is the ramp: 0.09 m/s at 0.9 s)
    assert through["time_to_reach_target_speed_s"] == pytest.approx(0.9, abs=0.011)
    back = vel.copy()
    back[:, 0] = np.where(t < 3.0, np.clip(0.1 * t, 0.0, 0.2), 0.1)  # overshoot, then settle
    assert trajectory_metrics(_still(len(t), lin_vel_world_mps=back), v_tar_mps=0.1)[
        "time_to_target_speed_s"] == pytest.approx(3.4, abs=0.011)  # 1 s centred mean: the
    # 0.2 m/s part is under a tenth of the window from t = 3 + 0.5 - 0.1
    # Entering the band in the last samples is not a settle: the hold must fit in the episode
    # (it used to read as settled at t_end, the "19.9 s" of the 2026-12-19 standing evals).
    late = vel.copy()
    late[:, 0] = np.where(t < 5.5, 0.05, 0.1)
    assert trajectory_metrics(_still(len(t), lin_vel_world_mps=late), v_tar_mps=0.1,
                              settle_speed_window_s=0.0)["time_to_target_speed_s"] is None
    early = late.copy()
    early[:, 0] = np.where(t < 4.9, 0.05, 0.1)  # in the band for the last 1.1 s: settled
    assert trajectory_metrics(_still(len(t), lin_vel_world_mps=early), v_tar_mps=0.1,
                              settle_speed_window_s=0.0)["time_to_target_speed_s"] == (
        pytest.approx(4.9, abs=0.011))
    # Never reaching the target gives None, not a number.
    m2 = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel * 0.1), v_tar_mps=0.1)
    assert m2["time_to_target_speed_s"] is None and m2["speed_rms_error"] is None


def test_time_to_target_averages_over_the_actual_gait_cycle():
    """A gait slowed to 0.86 Hz (the shipped low-grass policy's) surges at twice that: a 1 s
    mean leaves the surge in and the speed never stays within 10 %; one actual cycle of the
    CPG's phase removes it, and the speed settles as soon as the ramp does."""
    t = np.arange(2000) * DT  # 20 s
    rate_hz = 0.86
    phase = 2 * np.pi * rate_hz * t
    surge = 0.1 * np.sin(2 * phase)  # the tripod surge: two steps a cycle
    vel = np.zeros((len(t), 3))
    vel[:, 0] = np.clip(0.1 * t, 0.0, 0.1) + surge
    nominal = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel), v_tar_mps=0.1)
    assert nominal["time_to_target_speed_s"] is None  # +-0.014 m/s left after 1 s smoothing
    cyc = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel,
                                    gait_phase_rad=np.angle(np.exp(1j * phase))), v_tar_mps=0.1)
    assert cyc["time_to_target_speed_s"] == pytest.approx(1.0, abs=0.2)
    # the cycle mean of a sine at the cycle rate (or twice it) is 0 away from the ends
    mean = cycle_average(surge, t, phase)
    n = int(round(1 / rate_hz / DT))
    assert np.max(np.abs(mean[n:-n])) < 1e-3
    # at 1 Hz it is the nominal 1 s mean (trapezoid vs sample mean: within a sample's share)
    one = cycle_average(surge, t, 2 * np.pi * t)
    assert np.max(np.abs(one - moving_average(surge, 100))[100:-100]) < 2e-3
    # a phase that does not advance gives no cycle: None, and the metric falls back to 1 s
    assert cycle_average(surge, t, np.zeros_like(t)) is None
    flat = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel,
                                     gait_phase_rad=np.zeros_like(t)), v_tar_mps=0.1)
    assert flat["time_to_target_speed_s"] == nominal["time_to_target_speed_s"]


def test_speed_rms_error_after_settling():
    t = np.arange(1000) * DT
    vel = np.zeros((len(t), 3))
    vel[:, 0] = 0.1 + 0.02 * np.sign(np.sin(2 * np.pi * 0.1 * t + 0.3))  # square wave
    m = trajectory_metrics(_still(len(t), lin_vel_world_mps=vel), v_tar_mps=0.1,
                           speed_window_s=0.0)
    assert m["speed_rms_error"] == pytest.approx(0.02, rel=1e-6)


def test_cost_of_transport_and_reward():
    n = 200
    kw = {"joint_torque_nm": np.ones((n, 18)), "joint_vel_radps": np.full((n, 18), -2.0),
              "mass_kg": 2.0, "reward": np.full(n, 0.5)}
    vel = np.zeros((n, 3))
    vel[:, 0] = 0.1
    m = trajectory_metrics(_still(n, lin_vel_world_mps=vel, **kw))
    assert m["cost_of_transport"] == pytest.approx(36.0 / (2.0 * 9.81 * 0.1))
    assert m["mean_episode_reward"] == pytest.approx(0.5 * n)


def test_yaw_rate_unwraps_and_missing_fields_are_none():
    t = np.arange(2000) * DT  # 20 s at 0.5 rad/s: 10 rad, several wraps
    traj = Trajectory(t_s=t, quat_wxyz=yaw_to_quat(0.5 * t), ang_vel_body_radps=np.zeros((2000, 3)),
                      fell=True)
    m = trajectory_metrics(traj)
    assert m["mean_yaw_rate"] == pytest.approx(0.5, rel=1e-6)
    assert m["falls"] == 1
    for name in ("mean_forward_speed", "max_lateral_deviation_m", "vertical_accel_std",
                 "cost_of_transport", "mean_episode_reward"):
        assert m[name] is None
    assert set(m) == set(METRIC_NAMES)


def test_acceleration_is_derived_from_position_when_missing():
    t = np.arange(1500) * DT
    pos = np.zeros((len(t), 3))
    amp, f = 0.01, 1.0  # z = A sin(wt): a = -A w^2 sin(wt), std A w^2 / sqrt(2)
    pos[:, 2] = amp * np.sin(2 * np.pi * f * t)
    m = trajectory_metrics(_still(len(t), pos_world_m=pos))
    assert m["vertical_accel_std"] == pytest.approx(amp * (2 * np.pi * f) ** 2 / math.sqrt(2),
                                                    rel=0.02)


def test_remove_gravity_on_a_tilted_robot_at_rest():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4))
    rot = quat_to_rotmat(q)
    f_body = np.einsum("nji,j->ni", rot, np.array([0.0, 0.0, 9.81]))  # R^T (0, 0, g)
    np.testing.assert_allclose(remove_gravity(f_body, q), 0.0, atol=1e-9)


def test_rpy_round_trip_and_rotmat_orthonormal():
    q = yaw_to_quat(np.array([0.3, -2.0]))
    np.testing.assert_allclose(quat_to_rpy(q)[:, 2], [0.3, -2.0])
    rot = quat_to_rotmat(np.random.default_rng(1).normal(size=(10, 4)))
    np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.tile(np.eye(3), (10, 1, 1)),
                               atol=1e-12)


def test_aggregate_means_stds_and_falls():
    a = {"mean_forward_speed": 0.1, "falls": 1, "time_to_target_speed_s": None}
    b = {"mean_forward_speed": 0.3, "falls": 0, "time_to_target_speed_s": 2.0}
    out = aggregate([a, b])
    assert out["episodes"] == 2 and out["falls"] == 1
    assert out["mean_forward_speed"] == pytest.approx(0.2)
    assert out["mean_forward_speed_std"] == pytest.approx(0.1)
    assert out["time_to_target_speed_s"] == 2.0 and out["time_to_target_speed_s_n"] == 1
    assert aggregate([]) == {"episodes": 0}


def test_trajectory_validation():
    with pytest.raises(ValueError, match="strictly increasing"):
        Trajectory(t_s=[0.0, 0.0, 1.0], quat_wxyz=np.ones((3, 4)),
                   ang_vel_body_radps=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="joint_pos_rad"):
        _still(5, joint_pos_rad=np.zeros((5, 17)))
    traj = _still(10, pos_world_m=np.zeros((10, 3)))
    part = traj.slice(2, 6)
    assert len(part) == 4 and part.pos_world_m.shape == (4, 3)


def test_plots_write_pngs(tmp_path):
    from hexpipe.analysis.plots import (
        plot_joint_overlays,
        plot_path_topview,
        plot_speed,
        plot_stability,
    )

    t = np.arange(300) * DT
    pos = np.zeros((300, 3))
    pos[:, 0] = 0.1 * t
    pos[:, 1] = 0.01 * np.sin(t)
    traj = _still(300, pos_world_m=pos, joint_pos_rad=np.zeros((300, 18)))
    hm = np.random.default_rng(0).random((20, 30))
    paths = [
        plot_speed([traj, traj], tmp_path / "speed.png", labels=["a", "b"]),
        plot_stability(traj, tmp_path / "stab.png"),
        plot_path_topview([traj], tmp_path / "path.png", heightmap=hm, extent=(-1, 2, -1, 1)),
        plot_joint_overlays(t, {"sim": np.zeros((300, 18)), "real": np.ones((300, 18))},
                            tmp_path / "joints.png", legs=[0, 1]),
    ]
    for p in paths:
        assert p.exists() and p.read_bytes()[:4] == b"\x89PNG"


def test_time_to_target_smooths_over_one_gait_period():
    """A gait whose speed swings +-30 % at the 1 Hz stride rate around v_tar has reached v_tar:
    the 1 s (one gait period) mean settles at once, the 0.5 s one never does."""
    t = np.arange(800) * DT
    vel = np.zeros((len(t), 3))
    vel[:, 0] = 0.1 * (1 + 0.3 * np.sin(2 * np.pi * 1.0 * t))
    traj = _still(len(t), lin_vel_world_mps=vel)
    assert trajectory_metrics(traj, v_tar_mps=0.1)["time_to_target_speed_s"] < 0.6
    assert trajectory_metrics(traj, v_tar_mps=0.1,
                              settle_speed_window_s=0.5)["time_to_target_speed_s"] is None
