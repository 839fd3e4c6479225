"""The heading hold on the policy's a1 (action_mapping.heading_gain, docs/method.md "Heading
hold"): the sign steers back, the policy wrappers (and a training with it in the loop) apply it
and the open-loop CPG never sees it."""

import math

import numpy as np
import pytest

from hexpipe.control.action_mapping import ActionMapping, HeadingHold, yaw_rad


def _obs_with_yaw(yaw: float) -> np.ndarray:
    obs = np.zeros(46)
    obs[0], obs[3] = math.cos(yaw / 2), math.sin(yaw / 2)  # a rotation about z
    return obs


def test_steer_subtracts_gain_times_yaw_from_a1_and_clips():
    assert yaw_rad(_obs_with_yaw(0.3)) == pytest.approx(0.3)
    m = ActionMapping(heading_gain=0.5)
    np.testing.assert_allclose(m.steer(np.array([0.2, 0.1]), _obs_with_yaw(0.4)), [0.2, -0.1])
    np.testing.assert_allclose(m.steer(np.array([0.0, -0.9]), _obs_with_yaw(1.0)), [0.0, -1.0])
    raw = np.array([0.2, 0.1])
    assert ActionMapping().steer(raw, _obs_with_yaw(0.4)) is raw  # gain 0: untouched


def test_wrap_keeps_the_policy_when_off_and_delegates_its_attributes():
    def policy(obs):
        return np.array([0.0, 0.5])

    policy.metadata = {"a": 1}
    assert HeadingHold.wrap(policy, ActionMapping()) is policy
    assert HeadingHold.wrap(None, ActionMapping(heading_gain=1.0)) is None
    held = HeadingHold.wrap(policy, ActionMapping(heading_gain=1.0))
    assert held.metadata == {"a": 1}
    np.testing.assert_allclose(held(_obs_with_yaw(0.25)), [0.0, 0.25])


def _yaw_after(policy, seconds: float = 8.0) -> float:
    from hexpipe.sim.env import HexapodCPGEnv

    env = HexapodCPGEnv(terrain="flat", episode_s=seconds, config={
        "sensors": {"preset": "robot", "attitude_obs": "heading_relative"}})
    obs, _ = env.reset(seed=3)
    for _ in range(env.max_steps):
        obs, *_ = env.step(policy(obs))
    q = env.data.qpos[3:7]
    env.close()
    return math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))


def test_the_hold_steers_a_turning_policy_back_in_closed_loop():
    def turner(obs):  # a1 > 0 lengthens the right legs' stride: a turn to the left
        return np.array([0.0, 0.5], dtype=np.float32)

    free = _yaw_after(turner)
    held = _yaw_after(HeadingHold(turner, ActionMapping(heading_gain=2.0)))
    assert free > 0.3  # it turned left by more than 17 degrees
    assert abs(held) < 0.5 * free  # the hold pulled the heading back towards the start


def test_the_env_does_not_apply_it_so_the_open_loop_stays_the_baseline():
    from hexpipe.sim.env import HexapodCPGEnv

    def run(gain):
        env = HexapodCPGEnv(terrain="flat", episode_s=1.0, config={
            "sensors": {"attitude_obs": "heading_relative"},
            "action_mapping": {"heading_gain": gain}})
        env.reset(seed=0)
        for _ in range(env.max_steps):
            env.step(np.zeros(2, dtype=np.float32))
        out = env.data.qpos.copy()
        env.close()
        return out

    np.testing.assert_array_equal(run(0.0), run(0.5))


def test_training_runs_the_hold_in_the_loop_as_eval_and_run_apply_it():
    """A config with the hold trains with it (the agent acts through the same steer that
    `HeadingHold` applies after training), its open-loop baseline stays the plain CPG, and the
    joints controller, which has no a1, refuses it."""
    from dataclasses import replace

    from hexpipe.errors import HexpipeError
    from hexpipe.learn.trainer import make_env, resolve_train_config

    cfg = resolve_train_config({"terrain": "flat"}, {"env": {
        "episode_s": 2.0, "sensors": {"attitude_obs": "heading_relative"},
        "action_mapping": {"heading_gain": 2.0}}})
    cfg = replace(cfg, eval_episode_s=2.0)

    def turner(obs):
        return np.array([0.0, 0.5], dtype=np.float32)

    def rollout(env, policy):
        obs, _ = env.reset(seed=3, options={"terrain_seed": 0})
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(policy(obs))
            done = term or trunc
        out = env.unwrapped.data.qpos.copy()
        env.close()
        return out

    in_loop = rollout(make_env(cfg, evaluation=True), turner)
    plain = make_env(cfg, evaluation=True, heading_hold=False)
    wrapped = rollout(plain, HeadingHold(turner, ActionMapping(heading_gain=2.0)))
    np.testing.assert_array_equal(in_loop, wrapped)
    free = rollout(make_env(cfg, evaluation=True, heading_hold=False), turner)
    assert not np.array_equal(free, in_loop)  # the hold acted
    with pytest.raises(HexpipeError, match="joints"):
        resolve_train_config({"controller": "joints"},
                             {"env": {"action_mapping": {"heading_gain": 0.5}}})


def test_set_heading_gain_writes_the_env_and_the_shipping_note(tmp_path):
    from script_module import load_script

    from hexpipe.config import dump_yaml, load_yaml
    from hexpipe.errors import HexpipeError

    script = load_script("set_heading_gain")
    model = tmp_path / "m"
    model.mkdir()
    dump_yaml({"resolved_env": {"action_mapping": {"filter_alpha": 0.1},
                                "sensors": {"attitude_obs": "heading_relative"}}},
              model / "config.yaml")
    script.set_gain(model, 0.5, "why")
    cfg = load_yaml(model / "config.yaml")
    assert cfg["resolved_env"]["action_mapping"] == {"filter_alpha": 0.1, "heading_gain": 0.5}
    assert cfg["shipping"]["heading_gain"] == 0.5
    dump_yaml({"resolved_env": {"sensors": {"attitude_obs": "heading_free"}}},
              model / "config.yaml")
    with pytest.raises(HexpipeError, match="heading_free"):
        script.set_gain(model, 0.5, "why")
    with pytest.raises(HexpipeError, match="out of range"):
        script.set_gain(model, 11.0, "why")


def test_with_heading_gain_sets_the_env_every_consumer_reads_and_checks_the_range():
    """The one way scripts set the hold on a trained policy's config (set_heading_gain,
    bench_train --ship-heading-gain): load_policy's env, the original untouched."""
    from hexpipe.control.action_mapping import with_heading_gain
    from hexpipe.sim.env import resolve_config

    config = {"terrain": "rocky", "resolved_env": {"action_mapping": {"filter_alpha": 0.1}}}
    got = with_heading_gain(config, 0.5)
    assert got["resolved_env"]["action_mapping"] == {"filter_alpha": 0.1, "heading_gain": 0.5}
    assert config["resolved_env"]["action_mapping"] == {"filter_alpha": 0.1}
    assert resolve_config(got["resolved_env"]).action_mapping.heading_gain == 0.5
    with pytest.raises(ValueError, match="heading_gain"):
        with_heading_gain(config, -0.1)


def test_hexpipe_run_records_the_held_action_of_a_shipped_policy(tmp_path):
    """`hexpipe run` wraps the policy from its PolicySpec, as `hexpipe eval` does: the logged
    action is the raw policy output on the logged observation, steered."""
    import json
    from pathlib import Path

    from mcap.reader import make_reader

    from hexpipe.logs import topics
    from hexpipe.runtime.config import RunConfig
    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.stages.run import run

    onnx = Path(__file__).resolve().parents[1] / "models" / "rocky" / "policy.onnx"
    raw = OnnxPolicy(onnx)
    mapping = raw.spec.action_mapping
    assert mapping.heading_gain > 0
    rec = tmp_path / "run.mcap"
    run(RunConfig(policy=str(onnx), terrain="flat", duration_s=2.0, realtime=False,
                  record=str(rec)), progress=False)
    with open(rec, "rb") as f:
        msgs = [(ch.topic, json.loads(m.data)) for _, ch, m in make_reader(f).iter_messages()
                if ch.message_encoding == "json"]
    obs = [m["obs"] for t, m in msgs if t == topics.OBSERVATION]
    act = [m for t, m in msgs if t == topics.ACTION]
    steered = [k for k in range(20, 90) if act[k]["policy"]]
    assert len(steered) > 50
    diffs = []
    for k in steered:
        o = np.array(obs[k])
        np.testing.assert_allclose(act[k]["action"], mapping.steer(raw(o), o), atol=1e-6)
        diffs.append(abs(act[k]["action"][1] - float(raw(o)[1])))
    assert max(diffs) > 1e-5  # the hold acted (the heading moves while it walks)
