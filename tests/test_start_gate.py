"""The standing start's gate (action_mapping.start_gate_radius, control.action_mapping
.ActionFilter): open loop while the CPG grows, the policy's own action from the tick the hips
reach the gate, and nothing at all on a start from the limit cycle."""

from __future__ import annotations

import numpy as np
import pytest

from hexpipe.control.action_mapping import ActionFilter, ActionMapping


def test_gate_holds_the_open_loop_command_then_starts_the_filter_at_the_policy_action():
    gate = ActionFilter(0.1, start_gate_radius=0.9)
    a = np.array([-0.8, 0.3])
    for r in (1e-3, 0.2, 0.89):
        np.testing.assert_array_equal(gate(a, r), 0.0)
        assert gate.needs_radius
    np.testing.assert_array_equal(gate(np.array([-1.5, 0.3]), 0.9), [-1.0, 0.3])  # clipped
    b = np.array([0.2, -0.1])
    np.testing.assert_allclose(gate(b, 0.5), [-1.0 + 0.1 * 1.2, 0.3 - 0.1 * 0.4])  # filters now
    assert not gate.needs_radius  # open: callers need not compute the radius any more
    gate.reset()  # a new episode arms it again
    assert gate.needs_radius
    np.testing.assert_array_equal(gate(a, 1e-3), 0.0)
    assert not ActionFilter(0.1).needs_radius


def test_gate_never_closes_on_a_start_from_the_limit_cycle():
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (50, 2))
    radii = np.r_[1.0, np.full(49, 0.5)]  # later dips below the gate do not close it
    for alpha in (0.1, 1.0):
        gated, plain = ActionFilter(alpha, 0.9), ActionFilter(alpha)
        for a, r in zip(actions, radii):
            np.testing.assert_array_equal(gated(a, r), plain(a))


def test_gate_range_and_the_mapping_that_carries_it():
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="start_gate_radius"):
            ActionFilter(0.1, bad)
    mapping = ActionMapping(filter_alpha=0.1, start_gate_radius=0.9)
    assert mapping.make_filter().start_gate_radius == 0.9
    assert mapping.to_dict()["start_gate_radius"] == 0.9


def test_env_standing_start_runs_the_nominal_gait_until_the_hips_reach_the_gate():
    from hexpipe.sim.env import HexapodCPGEnv

    env = HexapodCPGEnv(terrain="flat", config={"action_mapping": {
        "filter_alpha": 0.1, "start_gate_radius": 0.9}})
    env.reset(seed=0, options={"start": "standing"})
    nominal = env.cfg.cpg.rate_cpm
    slow = np.array([-1.0, 0.0], dtype=np.float32)
    rates, radii = [], []
    for _ in range(60):
        radii.append(env.cpg.hip_radius_frac())
        env.step(slow)
        rates.append(env.cpg.state_dict()["rate_cpm"])
    radii, rates = np.array(radii), np.array(rates)
    held = radii < 0.9
    assert 10 < held.sum() < 50  # the gait grew from rest through the gate
    np.testing.assert_allclose(rates[held], nominal)
    np.testing.assert_allclose(rates[~held], nominal * 0.5)  # then the policy's own, unfiltered
    env.close()


def test_spec_carries_the_gate_and_a_switched_set_may_differ_in_it():
    from hexpipe.control.policy_spec import PolicySpec
    from hexpipe.runtime.terrain import spec_contract

    gated, _ = PolicySpec.from_env({"action_mapping": {"filter_alpha": 0.1,
                                                       "start_gate_radius": 0.9}})
    plain, _ = PolicySpec.from_env({"action_mapping": {"filter_alpha": 0.1}})
    assert gated.action_mapping.start_gate_radius == 0.9
    assert PolicySpec.from_dict(gated.to_dict()) == gated
    assert spec_contract(gated) == spec_contract(plain)
    other, _ = PolicySpec.from_env({"action_mapping": {"filter_alpha": 0.2}})
    assert spec_contract(other) != spec_contract(plain)


def test_set_start_gate_script_and_the_trainer_refuse_what_cannot_work(tmp_path):
    from script_module import load_script

    from hexpipe.config import dump_yaml, load_yaml
    from hexpipe.errors import HexpipeError
    from hexpipe.learn.trainer import resolve_train_config

    script = load_script("set_start_gate")
    model = tmp_path / "m"
    model.mkdir()
    dump_yaml({"resolved_env": {"action_mapping": {"filter_alpha": 0.1}}}, model / "config.yaml")
    script.set_gate(model, 0.9, "why")
    cfg = load_yaml(model / "config.yaml")
    assert cfg["resolved_env"]["action_mapping"] == {"filter_alpha": 0.1, "start_gate_radius": 0.9}
    assert cfg["shipping"] == {"start_gate_radius": 0.9, "start_gate_why": "why"}
    with pytest.raises(HexpipeError, match="out of range") as err:
        script.set_gate(model, 1.0, "why")
    assert "\n" not in str(err.value)
    with pytest.raises(HexpipeError, match="joints"):
        resolve_train_config({"controller": "joints"},
                             {"env": {"action_mapping": {"start_gate_radius": 0.9}}})


def test_setting_scripts_command_line(tmp_path):
    """scripts/set_*.py share hexpipe.shipping.setting_main: MODEL VALUE [--why]; what was
    recorded on stdout, a bad value or a folder that is no trained model one line, status 1."""
    import subprocess
    import sys
    from pathlib import Path

    from hexpipe.config import dump_yaml, load_yaml

    root = Path(__file__).resolve().parents[1]
    model = tmp_path / "m"
    model.mkdir()
    dump_yaml({"resolved_env": {"action_mapping": {"filter_alpha": 0.1}}}, model / "config.yaml")

    def script(name, *args):
        return subprocess.run([sys.executable, str(root / "scripts" / f"{name}.py"), *args],
                              capture_output=True, text=True, cwd=root)

    ok = script("set_start_gate", str(model), "0.8", "--why", "a test")
    assert ok.returncode == 0 and "'start_gate_why': 'a test'" in ok.stdout
    assert load_yaml(model / "config.yaml")["shipping"]["start_gate_radius"] == 0.8
    for name, value in (("set_start_gate", "1.5"), ("set_action_filter", "0"),
                        ("set_heading_gain", "-1")):
        bad = script(name, str(model), value)
        assert bad.returncode == 1 and bad.stderr.startswith("error: ")
        assert bad.stderr.strip().count("\n") == 0, bad.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    dump_yaml({"terrain": "rocky"}, empty / "config.yaml")
    bad = script("set_heading_gain", str(empty), "0.5")
    assert bad.returncode == 1 and "has no resolved_env" in bad.stderr
