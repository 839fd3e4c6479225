"""The Gymnasium envs: API conformance, determinism, reward formula, robustness."""

import gymnasium as gym
import numpy as np
import pytest

import hexpipe.sim  # noqa: F401  (registers the env ids)
from hexpipe.control.observation import OBS_SIZE
from hexpipe.sim.rewards import RewardConfig, cost_orientation, reward_terms, reward_velocity

IDS = ("hexpipe/HexapodCPG-v0", "hexpipe/HexapodJoints-v0")


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(env_id, terrain="flat", episode_s=1.0)
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(env.unwrapped, warn=True)
    assert env.observation_space.shape == (OBS_SIZE,)
    assert env.action_space.shape == ((2,) if "CPG" in env_id else (18,))
    assert env.unwrapped.dt == pytest.approx(0.02)
    env.close()


def _rollout(env_id, seed, n=60, randomization=True, terrain="rocky"):
    env = gym.make(env_id, terrain=terrain, randomization=randomization, episode_s=5.0)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = [obs]
    for _ in range(n):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        trace.append(np.append(obs, reward))
        if term or trunc:
            break
    env.close()
    return trace


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory(env_id):
    a, b = _rollout(env_id, 3), _rollout(env_id, 3)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    c = _rollout(env_id, 4)
    assert not all(np.array_equal(x, y) for x, y in zip(a[1:], c[1:]))


@pytest.mark.parametrize("terrain", ["flat", "low-grass", "rocky", "tall-grass"])
def test_no_nan_over_random_runs(terrain):
    env = gym.make("hexpipe/HexapodCPG-v0", terrain=terrain, randomization=True, episode_s=4.0)
    rng = np.random.default_rng(0)
    for episode in range(2):
        env.reset(seed=episode)
        done = False
        while not done:
            obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 2))
            assert np.all(np.isfinite(obs)) and np.isfinite(reward)
            done = term or trunc
    env.close()


def test_reward_equals_paper_formula_on_hand_built_states():
    cfg = RewardConfig(lambda_v=2.0, lambda_theta=0.5, fall_penalty=7.0)
    # Standing still, level: r_v = 1/1.1 - 1/1.1 = 0, r_theta = 0.
    assert reward_velocity(0.0, 0.1) == pytest.approx(0.0)
    # On target: 1 - 1/1.1.
    assert reward_velocity(0.1, 0.1) == pytest.approx(1 - 1 / 1.1)
    # 0.3 m/s: 1/1.2 - 1/1.1.
    assert reward_velocity(0.3, 0.1) == pytest.approx(1 / 1.2 - 1 / 1.1)
    # A 0.2 rad yaw: q = (cos 0.1, 0, 0, sin 0.1) -> r_theta = 0.2; sign of q irrelevant.
    q = np.array([np.cos(0.1), 0, 0, np.sin(0.1)])
    assert cost_orientation(q) == pytest.approx(0.2)
    assert cost_orientation(-q) == pytest.approx(0.2)
    terms = reward_terms(0.1, 0.1, q, True, cfg)
    assert terms["velocity"] == pytest.approx(2.0 * (1 - 1 / 1.1))
    assert terms["orientation"] == pytest.approx(-0.5 * 0.2)
    assert terms["fall"] == pytest.approx(-7.0)


def test_env_reward_matches_its_terms_and_state():
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", randomization=False)
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(20):
        x0 = u.data.qpos[0]
        _, reward, _, _, info = env.step(np.zeros(2))
        v = (u.data.qpos[0] - x0) / u.dt
        expected = (10.0 * reward_velocity(v, 0.1) - 3.0 * cost_orientation(u.data.qpos[3:7]))
        assert reward == pytest.approx(expected)
        assert sum(info["reward_terms"].values()) == pytest.approx(reward)
    env.close()


def test_randomization_reported_and_applied():
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", randomization=True)
    _, info = env.reset(seed=1)
    params = info["randomization"]
    u = env.unwrapped
    assert 0.5 <= params["friction"] <= 1.25
    assert np.allclose(u.model.geom_friction[:, 0], params["friction"])
    nominal_kp = u._nominal.values["actuator_gainprm"][0, 0]
    assert u.model.actuator_gainprm[0, 0] == pytest.approx(nominal_kp * params["kp_scale"][0])
    # A second reset restores nominal first: no compounding.
    _, info2 = env.reset(seed=2)
    assert u.model.actuator_gainprm[0, 0] == pytest.approx(
        nominal_kp * info2["randomization"]["kp_scale"][0])
    env.close()


def test_fall_terminates():
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", randomization=False)
    env.reset(seed=0)
    u = env.unwrapped
    u.data.qpos[3:7] = [np.cos(0.75), np.sin(0.75), 0, 0]  # rolled 1.5 rad
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated and info["fell"]
    assert info["reward_terms"]["fall"] < 0
    env.close()


def test_render_rgb_array():
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # no GL context on this machine
        pytest.skip(f"rendering unavailable: {exc}")
    assert frame.shape == (240, 320, 3) and frame.std() > 1
    env.close()
