"""Handover starts in training (learn.handover): a training episode that starts mid-walk under
another terrain's policy is the switcher's handover, to the last bit; bad settings are refused
in one line; the trainer's evaluation stays a plain start."""

from pathlib import Path

import numpy as np
import pytest

from hexpipe.config import load_yaml

ROOT = Path(__file__).resolve().parents[1]
LEAD, AGENT = ROOT / "models" / "low-grass", ROOT / "models" / "rocky"
LEAD_S = 1.0


# the tuned CPG as a policy file (hexpipe export --open-loop): a lead at another nominal rate
TUNED_LEAD = LEAD / "tuned_cpg.onnx"


def _train_cfg(lead=LEAD, **handover):
    from hexpipe.learn.trainer import resolve_train_config

    env = load_yaml(AGENT / "config.yaml")["env"]  # the shipped rocky policy's training env, flat ground
    env = {**env, "episode_s": 1.6,  # with its shipped hold, in the loop
           "action_mapping": {**env["action_mapping"], "heading_gain": 0.5}}
    return resolve_train_config({"terrain": "flat"}, {"env": env, "handover": {
        "policies": [str(lead)], "prob": 1.0, "min_s": LEAD_S, "max_s": LEAD_S, **handover}})


def _switched_qpos(env, seed: int, lead_steps: int, lead=LEAD / "policy.onnx") -> np.ndarray:
    """The same env driven by the switcher (low-grass, then rocky from tick `lead_steps`:
    an oracle classifier told the terrain changed there)."""
    from hexpipe.control.action_mapping import HeadingHold
    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.runtime.policy_set import joint_mappings, nominal_rates
    from hexpipe.runtime.terrain import N_FEATURES, PolicySwitcher
    from hexpipe.stages.switching import OracleClassifier

    pols = {lab: OnnxPolicy(path) for lab, path in
            (("low-grass", lead), ("rocky", AGENT / "policy.onnx"))}
    pols = {lab: HeadingHold.wrap(p, p.spec.action_mapping) for lab, p in pols.items()}
    clf = OracleClassifier(list(pols), 50.0, N_FEATURES)
    sw = PolicySwitcher(pols, clf, lambda: 0.0, hysteresis=1, blend_ticks=10,
                        mappings=joint_mappings(pols), rates=nominal_rates(pols))
    sw.bind(env.unwrapped.cpg, env.unwrapped.pipeline)
    obs, _ = env.reset(seed=seed, options={"terrain_seed": 0})
    sw.reset()
    tick, done = 0, False
    while not done:
        clf.truth = "low-grass" if tick < lead_steps else "rocky"
        obs, _, term, trunc, _ = env.step(sw(obs))
        tick, done = tick + 1, term or trunc
    assert [s["tick"] for s in sw.switches] == [lead_steps]
    return env.unwrapped.data.qpos.copy()


@pytest.mark.parametrize("lead", [LEAD, TUNED_LEAD], ids=["policy", "tuned-cpg-51"])
def test_a_handover_start_is_the_switchers_handover_to_the_last_bit(lead):
    """The training env (handover prob 1, the heading hold in the loop) driven by the shipped
    rocky policy after the low-grass policy (or the tuned CPG at its own nominal rate) led: the
    same qpos as the switcher handing the same env from one to the other at that tick (action
    cross-fade, heading holds, CPG mappings, nominal rates)."""
    from dataclasses import replace

    from hexpipe.learn.config import HandoverConfig
    from hexpipe.learn.handover import HandoverStart
    from hexpipe.learn.trainer import make_env
    from hexpipe.runtime.policy import OnnxPolicy

    cfg = _train_cfg(lead)
    env = make_env(cfg)
    ho = env
    while not isinstance(ho, HandoverStart):
        ho = ho.env
    agent = OnnxPolicy(AGENT / "policy.onnx")
    obs, _ = env.reset(seed=5, options={"terrain_seed": 0})
    u = env.unwrapped
    assert ho.lead_steps == round(LEAD_S / u.dt)
    assert ho.lead_name == ("low-grass" if lead.is_dir() else "tuned_cpg")  # folder or file name
    assert u.data.time == pytest.approx(LEAD_S, abs=u.dt)
    assert u.cpg.active_mapping != u.cpg.mapping  # the lead's gait shape until the fade
    lead_file = lead / "policy.onnx" if lead.is_dir() else lead
    lead_rate = OnnxPolicy(lead_file).spec.nominal_rate_cpm
    assert u.cpg.nominal_rate_cpm == lead_rate  # and its nominal rate
    done, steps = False, 0
    while not done:
        obs, _, term, trunc, _ = env.step(agent(obs))
        done, steps = term or trunc, steps + 1
    assert u.cpg.active_mapping == u.cpg.mapping
    assert u.cpg.nominal_rate_cpm == agent.spec.nominal_rate_cpm
    got = u.data.qpos.copy()
    assert steps == round(1.6 / u.dt) - ho.lead_steps  # the agent's part of the episode
    plain = make_env(cfg, evaluation=True)  # the trainer's evaluation: no handover, same env
    assert not any(isinstance(w, HandoverStart) for w in _chain(plain))
    same_env = make_env(replace(cfg, handover=HandoverConfig()), heading_hold=False)
    np.testing.assert_array_equal(got, _switched_qpos(same_env, 5, ho.lead_steps, lead_file))


def _chain(env):
    while hasattr(env, "env"):
        yield env
        env = env.env


def test_off_by_default_and_the_run_pins_the_leading_policies():
    from hexpipe.hashing import sha256_file
    from hexpipe.learn.trainer import make_env, resolve_train_config

    assert not resolve_train_config({"terrain": "flat"}).handover.enabled
    cfg = _train_cfg(prob=0.5)
    assert cfg.handover.policies == (str(LEAD / "policy.onnx"),)
    assert cfg.handover.policies_sha256 == (sha256_file(LEAD / "policy.onnx"),)
    from hexpipe.learn.handover import HandoverStart

    assert any(isinstance(w, HandoverStart) for w in _chain(make_env(cfg)))


@pytest.mark.parametrize("handover, needle", [
    ({"policies": ["no/such/model"], "prob": 0.5}, "not an exported policy"),
    ({"policies": [str(LEAD)], "prob": 0.5, "min_s": 3.0, "max_s": 1.0}, "min_s <= max_s"),
    ({"prob": 0.5}, "needs handover.policies"),
    ({"policies": [str(LEAD)], "prob": 0.5, "policies_sha256": ["0" * 64]}, "changed since"),
])
def test_bad_handover_settings_are_one_line_errors(handover, needle):
    from hexpipe.errors import HexpipeError
    from hexpipe.learn.trainer import resolve_train_config

    with pytest.raises(HexpipeError, match=needle) as err:
        resolve_train_config({"terrain": "rocky"}, {"handover": handover})
    assert "\n" not in str(err.value)


def test_a_lead_of_another_loop_is_refused(tmp_path):
    """A leading policy that runs another CPG network or loop rate cannot hand over on one CPG."""
    from hexpipe.errors import HexpipeError
    from hexpipe.learn.trainer import make_env, resolve_train_config

    env = {**load_yaml(AGENT / "config.yaml")["env"], "control": {"policy_dt_s": 0.04}}
    cfg = resolve_train_config({"terrain": "rocky"}, {"env": env, "handover": {
        "policies": [str(LEAD)], "prob": 1.0}})
    with pytest.raises(HexpipeError, match="shares one CPG"):
        make_env(cfg)
