"""What the shipped policies train on: heading-free and heading-relative attitude, windowed-speed
reward (and its speed scale), action-rate term, standing starts, the estimator's slip rejection
(issue 11)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import hexpipe.sim  # noqa: F401  (registers the env ids)
from hexpipe.control.estimator import BodyVelocityEstimator, EstimatorConfig
from hexpipe.control.quaternion import quat_mul, remove_yaw
from hexpipe.errors import HexpipeError
from hexpipe.sim.rewards import RewardConfig, SpeedWindow, reward_terms, reward_velocity


def _quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def _up_in_body(q):
    from hexpipe.control.estimator import quat_to_matrix

    return quat_to_matrix(q).T @ np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize("seed", range(5))
def test_remove_yaw_keeps_the_tilt_and_drops_the_heading(seed):
    rng = np.random.default_rng(seed)
    tilt = _quat([*rng.normal(size=2), 0.0], rng.uniform(0.0, 1.2))  # about a horizontal axis
    for yaw in (0.0, 0.7, -2.5, math.pi):
        q = quat_mul(_quat([0, 0, 1], yaw), tilt)  # heading on top of the tilt
        swing = remove_yaw(q)
        assert swing[3] == 0.0 and swing[0] >= 0.0
        np.testing.assert_allclose(swing, tilt * np.sign(tilt[0]), atol=1e-12)
        np.testing.assert_allclose(_up_in_body(swing), _up_in_body(q), atol=1e-12)
    np.testing.assert_allclose(remove_yaw(_quat([0, 0, 1], 1.0)), [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(remove_yaw(np.zeros(4)), [1, 0, 0, 0])


def test_heading_free_observation_in_the_env_ignores_the_gyro_heading():
    from hexpipe.control.pipeline import ObservationPipeline

    with pytest.raises(ValueError, match="attitude_obs"):
        ObservationPipeline(0.02, attitude_obs="yawless")
    obs = {}
    for mode in ("quat", "heading_free"):
        env = gym.make("hexpipe/HexapodCPG-v0", terrain="rocky", episode_s=2.0,
                       config={"sensors": {"attitude_obs": mode, "bus": "ideal"}})
        o, _ = env.reset(seed=0)
        for _ in range(60):
            o, *_ = env.step(np.array([0.0, 1.0]))  # a hard turn: the filter's yaw grows
        obs[mode] = o
        env.close()
    assert abs(obs["quat"][3]) > 0.02  # yaw shows in the full quaternion's z
    assert obs["heading_free"][3] == 0.0
    np.testing.assert_allclose(_up_in_body(obs["heading_free"][:4]),
                               _up_in_body(obs["quat"][:4]), atol=1e-5)
    np.testing.assert_array_equal(obs["heading_free"][4:], obs["quat"][4:])


def test_speed_window_averages_over_its_trailing_window():
    w = SpeedWindow(4, 0.5)
    w.reset(1.0)
    assert w.push(2.0) == pytest.approx(2.0)  # first step: that step's speed
    assert w.push(2.0) == pytest.approx(1.0)  # (2 - 1) / 1 s
    for x in (3.0, 4.0):
        w.push(x)
    assert w.push(9.0) == pytest.approx((9.0 - 2.0) / 2.0)  # window of 4 steps = 2 s
    one = SpeedWindow(1, 0.02)
    one.reset(0.0)
    one.push(0.002)
    assert one.push(0.003) == pytest.approx(0.05)
    with pytest.raises(ValueError):
        SpeedWindow(0, 0.02)


def test_reward_terms_include_the_action_rate():
    cfg = RewardConfig(lambda_v=50, lambda_theta=3, fall_penalty=50, lambda_action_rate=2.0)
    terms = reward_terms(0.1, 0.1, np.array([1.0, 0, 0, 0]), False, cfg, 0.25)
    assert terms["action_rate"] == pytest.approx(-0.5)
    assert terms["velocity"] == pytest.approx(50 * (1 - 1 / 1.1))


def test_env_reward_uses_the_windowed_speed_and_the_action_change():
    reward = {"speed_window_s": 1.0, "lambda_action_rate": 1.0}
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=3.0, reward=reward)
    env.reset(seed=1)
    u = env.unwrapped
    x0, speeds, actions = u.data.qpos[0], [], [np.zeros(2)]
    rng = np.random.default_rng(0)
    for k in range(80):
        a = rng.uniform(-1, 1, 2)
        _, r, _, _, info = env.step(a)
        n = min(k + 1, 50)
        v = (info["x"] - (x0 if k + 1 <= 50 else speeds[k - 50])) / (n * u.dt)
        speeds.append(info["x"])
        terms = info["reward_terms"]
        d = a - actions[-1]
        actions.append(a)
        assert terms["action_rate"] == pytest.approx(-float(d @ d))
        assert terms["velocity"] == pytest.approx(
            u.cfg.reward.lambda_v * (1 / (abs(v - 0.1) + 1) - 1 / 1.1))
        assert r == pytest.approx(sum(terms.values()))
    env.close()


def test_standing_start_grows_from_rest_and_bad_start_is_refused():
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=3.0)
    speeds = {}
    for start in ("standing", "walking"):
        env.reset(seed=2, options={"start": start})
        assert env.unwrapped.start == start
        x0 = env.unwrapped.data.qpos[0]
        for _ in range(15):
            env.step(np.zeros(2))
        speeds[start] = (env.unwrapped.data.qpos[0] - x0) / 0.3
    assert abs(speeds["standing"]) < 0.01 < speeds["walking"]
    with pytest.raises(HexpipeError, match="start"):
        env.reset(seed=2, options={"start": "running"})
    env.close()


def test_standing_start_prob_draws_only_when_set():
    a = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=1.0)
    b = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=1.0,
                 config={"standing_start_prob": 1.0})
    a.reset(seed=5)
    b.reset(seed=5)
    assert a.unwrapped.start == "walking" and b.unwrapped.start == "standing"
    # the old streams are kept when the share is 0: same seeds drawn as before the option
    assert a.unwrapped.robot_seed == b.unwrapped.robot_seed
    a.close()
    b.close()


def _feet_step(est, v_body, slip_leg=None, slip=0.0, dt=0.02):
    """Feed the estimator two frames whose stance feet move as on a body at v_body."""
    from hexpipe.robot.spec import JETHEXA

    q0 = np.array(JETHEXA.home_joint_rad, float)
    zeros = np.zeros(3)
    up = np.array([0.0, 0.0, 9.81])
    quat = np.array([1.0, 0, 0, 0])
    stance = np.ones(6, bool)
    est.update(zeros, up, quat, q0, stance, dt)
    # Move each foot by -v dt in the body frame via a finite-difference Jacobian.
    feet0 = JETHEXA.foot_positions_body(q0)
    q1 = q0.copy()
    for leg in range(6):
        target = -np.asarray(v_body) * dt + (np.array([slip, 0, 0]) * dt if leg == slip_leg
                                              else 0.0)
        sl = slice(3 * leg, 3 * leg + 3)
        jac = np.zeros((3, 3))
        for j in range(3):
            dq = q0.copy()
            dq[3 * leg + j] += 1e-6
            jac[:, j] = (JETHEXA.foot_positions_body(dq)[leg] - feet0[leg]) / 1e-6
        q1[sl] = q0[sl] + np.linalg.lstsq(jac, target, rcond=None)[0]
    return est.update(zeros, up, quat, q1, stance, dt)


def test_slip_rejection_drops_the_leg_that_disagrees():
    cfg = EstimatorConfig(leg_tau_s=1e-6)  # follow leg odometry at once
    plain = BodyVelocityEstimator(0.02, cfg)
    v = _feet_step(plain, [0.1, 0.0, 0.0], slip_leg=2, slip=-0.6)
    assert plain.legs_used == 6
    assert v[0] == pytest.approx(0.1 + 0.6 / 6, abs=2e-3)  # the slipping foot leaks in
    robust = BodyVelocityEstimator(0.02, EstimatorConfig(leg_tau_s=1e-6, slip_tol_mps=0.05))
    v = _feet_step(robust, [0.1, 0.0, 0.0], slip_leg=2, slip=-0.6)
    assert robust.legs_used == 5
    assert v[0] == pytest.approx(0.1, abs=2e-3)
    with pytest.raises(HexpipeError, match="slip_tol_mps"):
        from hexpipe.config import from_dict

        from_dict(EstimatorConfig, {"slip_tol_mps": -1.0}, "estimator")


def test_policy_spec_carries_the_attitude_observation_to_the_runtime():
    from hexpipe.control.policy_spec import PolicySpec

    spec, _ = PolicySpec.from_env({"sensors": {"attitude_obs": "heading_free"}})
    back = PolicySpec.from_metadata(spec.to_metadata())
    assert back.sensors.attitude_obs == "heading_free"
    # an older policy's metadata (no attitude_obs) keeps the full quaternion it trained on
    old = spec.to_dict()
    del old["sensors"]["attitude_obs"]
    assert PolicySpec.from_dict(old).sensors.attitude_obs == "quat"
    with pytest.raises(HexpipeError, match="attitude_obs"):
        PolicySpec.from_env({"sensors": {"attitude_obs": "no_yaw"}})


def _yaw(q):
    w, x, y, z = np.asarray(q, dtype=float)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_heading_relative_yaw_follows_the_true_heading_where_the_biased_filter_drifts():
    """A gyro bias of 0.03 rad/s about z drifts the full quaternion's yaw by ~0.3 rad in 10 s;
    heading_relative averages the stationary readings (the sensor model's bias + noise) into
    the bias first, so its yaw follows the true heading change from the walk's start."""
    params = {"gyro_bias_radps": [0.0, 0.0, 0.03]}
    err, bias = {}, {}
    for mode in ("quat", "heading_relative"):
        env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=10.0, config={
            "sensors": {"preset": "robot", "bus": "ideal", "attitude_obs": mode}}).unwrapped
        o, _ = env.reset(seed=3, options={"params": params})
        yaw0 = _yaw(env.data.qpos[3:7])
        if mode == "heading_relative":
            assert abs(o[3]) < 1e-9  # relative: no twist about z at the start
        for _ in range(500):
            o, *_ = env.step(np.array([0.0, 0.5]))  # turning: the heading changes
        true = (_yaw(env.data.qpos[3:7]) - yaw0 + math.pi) % (2 * math.pi) - math.pi
        err[mode] = abs(_yaw(o[:4]) - true)
        bias[mode] = env.pipeline.gyro_bias.copy(), env.robot._imu_bias[:3].copy()
        env.close()
    assert err["quat"] > 0.2
    assert err["heading_relative"] < 0.05
    est, true_bias = bias["heading_relative"]
    # 100 samples of the robot preset's 0.01 rad/s noise: residual ~0.001 rad/s per axis
    assert np.max(np.abs(est - true_bias)) < 0.005
    np.testing.assert_array_equal(bias["quat"][0], 0.0)  # quat mode: no bias estimate


def test_set_gyro_bias_is_the_mean_and_refuses_bad_readings():
    from hexpipe.control.pipeline import ObservationPipeline

    p = ObservationPipeline(0.02, attitude_obs="heading_relative", gyro_bias_samples=7)
    assert p.needs_gyro_bias and p.gyro_bias_samples == 7
    assert not ObservationPipeline(0.02, attitude_obs="heading_free").needs_gyro_bias
    np.testing.assert_allclose(p.set_gyro_bias([[1, 2, 3], [3, 2, 1]]), [2, 2, 2])
    for bad in ([], [[np.nan, 0, 0]]):
        with pytest.raises(ValueError, match="stationary gyro"):
            p.set_gyro_bias(bad)
    p.reset()
    np.testing.assert_array_equal(p.gyro_bias, 0.0)  # a new run: estimate again


def test_control_loop_refuses_a_backend_that_cannot_read_the_gyro_at_rest():
    from hexpipe.control.cpg_config import controller_from_config
    from hexpipe.control.pipeline import ObservationPipeline
    from hexpipe.robot.spec import JETHEXA
    from hexpipe.runtime.loop import ControlLoop
    from hexpipe.runtime.safety import SafetyConfig, SafetyLayer
    from hexpipe.runtime.sim_backend import SimBackend

    class NoRestReadings:  # a backend without stationary_gyro
        name = "bare"

        def __init__(self):
            self._b = SimBackend(None)

        def __getattr__(self, name):
            if name == "stationary_gyro":
                raise AttributeError(name)
            return getattr(self._b, name)

    loop = ControlLoop(NoRestReadings(), controller_from_config({}, 0.02),
                       SafetyLayer(SafetyConfig(), JETHEXA.home_joint_rad),
                       ObservationPipeline(0.02, attitude_obs="heading_relative"),
                       rate_hz=50.0, nominal_rate_cpm=60.0, duration_s=0.1, realtime=False)
    with pytest.raises(HexpipeError, match="heading_relative"):
        loop.run()


def test_speed_scale_sharpens_r_v_and_scale_1_is_the_papers():
    for v in (0.0, 0.05, 0.1, 0.13, 0.4):
        assert reward_velocity(v, 0.1, 1.0) == reward_velocity(v, 0.1)
        assert reward_velocity(v, 0.1) == 1 / (abs(v - 0.1) + 1) - 1 / 1.1
    assert reward_velocity(0.0, 0.1, 0.05) == pytest.approx(0.0)
    assert reward_velocity(0.1, 0.1, 0.05) == pytest.approx(1 - 1 / 3)
    # 0.02 m/s off the target costs twice the share of the peak of the paper's scale
    paper = 1 - reward_velocity(0.12, 0.1) / reward_velocity(0.1, 0.1)
    sharp = 1 - reward_velocity(0.12, 0.1, 0.05) / reward_velocity(0.1, 0.1, 0.05)
    assert sharp == pytest.approx(3 / 7) and paper == pytest.approx(11 / 51)
    cfg = RewardConfig(lambda_v=7.0, speed_scale_mps=0.05)
    assert reward_terms(0.1, 0.1, np.array([1.0, 0, 0, 0]), False, cfg)["velocity"] == \
        pytest.approx(7.0 * (1 - 1 / 3))
    with pytest.raises(HexpipeError, match="speed_scale_mps"):
        gym.make("hexpipe/HexapodCPG-v0", terrain="flat",
                 config={"reward": {"speed_scale_mps": 0.0}})


def test_body_rate_term_penalises_roll_and_pitch_rates():
    """lambda_body_rate weighs w_x^2 + w_y^2 of the torso (the free joint's body-frame angular
    velocity), and is in the env's reward sum only when switched on."""
    cfg = RewardConfig(lambda_body_rate=2.0)
    assert reward_terms(0.1, 0.1, np.array([1.0, 0, 0, 0]), False, cfg, 0.0, 0.3)[
        "body_rate"] == pytest.approx(-0.6)
    rewards = {}
    for lam in (0.0, 2.0):
        env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=2.0,
                       reward={"lambda_body_rate": lam})
        env.reset(seed=3)
        u, out = env.unwrapped, []
        for _ in range(30):
            _, r, _, _, info = env.step(np.zeros(2))
            w = u.data.qvel[3:5]
            terms = info["reward_terms"]
            assert terms["body_rate"] == pytest.approx(-lam * float(w @ w))
            out.append((r, terms))
        rewards[lam] = out
    for (r0, t0), (r2, t2) in zip(rewards[0.0], rewards[2.0]):  # same physics, same seed
        assert r2 == pytest.approx(r0 + t2["body_rate"])
        assert r0 == t0["velocity"] + t0["orientation"] + t0["fall"] + t0["action_rate"]
    assert any(t["body_rate"] < 0 for _, t in rewards[2.0])
