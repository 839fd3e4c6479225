"""Switched policies with different CPG joint mappings (a per-terrain gait shape, e.g. a longer
hip stroke on rocks): the one CPG runs the active policy's mapping, cross-faded over the
handover; a set that differs in the oscillator network itself is still refused."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_terrain_switching import LABELS, MODELS, tiny_classifier

from hexpipe.cpg.controller import CPGController
from hexpipe.cpg.gaits import get_gait
from hexpipe.cpg.mapping import JointMapper, JointMapping, blend_mappings
from hexpipe.errors import HexpipeError
from hexpipe.runtime.policy_set import joint_mappings, nominal_rates
from hexpipe.runtime.terrain import (
    N_FEATURES,
    PolicySwitcher,
    TerrainClassifier,
    load_policy_set,
)

LONG = JointMapping(hip_amp_rad=0.30)


def _targets_with(cpg: CPGController, mapping: JointMapping) -> np.ndarray:
    u, v = cpg.network.uv()
    return JointMapper(mapping, cpg.params.amplitude_R)(u, v, cpg._hip_scale)


def test_set_mapping_changes_the_gait_shape_and_reset_restores_it():
    cpg = CPGController(get_gait("tripod"))
    cpg.reset()
    for _ in range(7):
        cpg.step(0.02)
    cpg.set_mapping(LONG)
    got = cpg.step(0.02)
    assert np.array_equal(got, _targets_with(cpg, LONG))
    assert not np.allclose(got, _targets_with(cpg, JointMapping()))
    assert cpg.to_config()["mapping"]["hip_amp_rad"] == 0.25  # the configured one
    cpg.reset()
    assert cpg.active_mapping == JointMapping()
    assert np.array_equal(cpg.joint_targets(), _targets_with(cpg, JointMapping()))


def test_blend_mappings_is_linear_in_every_field():
    a, b = JointMapping(), JointMapping(hip_amp_rad=0.35, knee_lift_rad=0.55,
                                        home_rad=(0.1, 0.2, 0.3))
    assert blend_mappings(a, b, 0.0) == a and blend_mappings(a, b, 1.0) is b
    mid = blend_mappings(a, b, 0.5)
    assert mid.hip_amp_rad == pytest.approx(0.30) and mid.knee_lift_rad == pytest.approx(0.50)
    assert mid.home_rad == pytest.approx(tuple((x + y) / 2 for x, y in zip(a.home_rad,
                                                                          b.home_rad)))


class _Pipeline:
    accel = np.zeros(3)


def test_switcher_runs_the_active_policys_mapping_and_cross_fades_it(tmp_path):
    w = np.zeros((N_FEATURES, 3), np.float32)
    w[46, 0] = 50.0  # phase_sin > 0 -> low-grass
    w[47, 1] = 50.0  # phase_cos > 0 -> rocky
    clf = TerrainClassifier(tiny_classifier(tmp_path / "c.onnx", window=4, weights=w))
    pols = {lab: (lambda o: np.zeros(2)) for lab in LABELS}
    maps = {"low-grass": JointMapping(), "rocky": LONG, "tall-grass": JointMapping()}
    cpg = CPGController(get_gait("tripod"))
    cpg.reset()
    sw = PolicySwitcher(pols, clf, lambda: 0.0, hysteresis=3, blend_ticks=3, mappings=maps)
    sw.bind(cpg, _Pipeline())
    phase = {"v": np.pi / 2}
    sw.phase = lambda: phase["v"]
    obs = np.zeros(46, np.float32)
    obs[0] = 1.0
    for _ in range(6):
        sw(obs)
        cpg.step(0.02)
    assert sw.active == "low-grass" and cpg.active_mapping == JointMapping()
    phase["v"] = 0.0  # the rows now say rocky
    hips = []
    for _ in range(40):
        sw(obs)
        if sw.switches:
            break
    for _ in range(4):
        hips.append(cpg.active_mapping.hip_amp_rad)
        got = cpg.step(0.02)
        sw(obs)
    assert hips == pytest.approx([0.2625, 0.275, 0.2875, 0.30])  # weights 1/4 .. 4/4
    assert cpg.active_mapping == LONG
    assert np.array_equal(got, _targets_with(cpg, LONG))
    sw.reset()  # a new episode starts on the initial policy's gait
    assert cpg.active_mapping == JointMapping()
    with pytest.raises(HexpipeError, match="no CPG joint mapping for terrain tall-grass"):
        PolicySwitcher(pols, clf, lambda: 0.0, mappings={"low-grass": LONG, "rocky": LONG})


def _with_spec(src: Path, dst: Path, edit) -> Path:
    import onnx

    from hexpipe.control.policy_spec import SPEC_KEY

    model = onnx.load(str(src))
    for prop in model.metadata_props:
        if prop.key == SPEC_KEY:
            spec = json.loads(prop.value)
            edit(spec)
            prop.value = json.dumps(spec)
    dst.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(dst))
    return dst


def test_policy_set_may_differ_in_mapping_but_not_in_the_network(tmp_path):
    d = tmp_path / "pols"
    for lab in LABELS:  # one policy three times: one mapping, the CPG's is never touched
        (d / lab).mkdir(parents=True)
        shutil.copy(MODELS / "low-grass" / "policy.onnx", d / lab / "policy.onnx")
    assert joint_mappings(load_policy_set(d, LABELS)) == {}

    def longer(spec):
        spec["cpg"]["mapping"] = {**spec["cpg"].get("mapping", {}), "hip_amp_rad": 0.30}

    # (from the low-grass file: the shipped rocky policy has its own mapping, knee lift 0.55)
    _with_spec(MODELS / "low-grass" / "policy.onnx", d / "rocky" / "policy.onnx", longer)
    pols = load_policy_set(d, LABELS)
    maps = joint_mappings(pols)
    assert maps["rocky"] == replace(maps["low-grass"], hip_amp_rad=0.30)

    # another nominal rate is the policy's own too (PolicySwitcher(rates=...))
    def faster(spec):
        spec["cpg"]["rate_cpm"] = 72.0

    _with_spec(MODELS / "low-grass" / "policy.onnx", d / "rocky" / "policy.onnx", faster)
    rates = nominal_rates(load_policy_set(d, LABELS))
    base = load_policy_set(d, ["low-grass"])["low-grass"].spec.nominal_rate_cpm  # its own (60 shipped)
    assert rates == {"low-grass": base, "rocky": 72.0, "tall-grass": base}
    assert nominal_rates({lab: p for lab, p in load_policy_set(d, LABELS).items()
                          if lab != "rocky"}) == {}

    # but the oscillator network is one for all
    def stiffer(spec):
        spec["cpg"]["params"] = {**spec["cpg"].get("params", {}), "sigma": 20.0}

    _with_spec(MODELS / "low-grass" / "policy.onnx", d / "rocky" / "policy.onnx", stiffer)
    with pytest.raises(HexpipeError, match="must share one CPG") as err:
        load_policy_set(d, LABELS)
    assert "\n" not in str(err.value)


def test_switcher_runs_the_active_policys_nominal_rate_and_cross_fades_it(tmp_path):
    """A policy trained at another N0 (e.g. the tuned CPG, models/<terrain>/tuned_cpg.onnx)
    keeps meaning what its a0 meant in training: the CPG's N0 is the active policy's."""
    from hexpipe.control.action_mapping import ActionMapping

    w = np.zeros((N_FEATURES, 3), np.float32)
    w[46, 0] = 50.0  # phase_sin > 0 -> low-grass
    w[47, 1] = 50.0  # phase_cos > 0 -> rocky
    clf = TerrainClassifier(tiny_classifier(tmp_path / "c.onnx", window=4, weights=w))
    pols = {lab: (lambda o: np.array([0.5, 0.0])) for lab in LABELS}
    rates = {"low-grass": 51.0, "rocky": 60.0, "tall-grass": 60.0}
    cpg = CPGController(get_gait("tripod"))
    cpg.reset()
    assert cpg.nominal_rate_cpm == 60.0
    sw = PolicySwitcher(pols, clf, lambda: 0.0, hysteresis=3, blend_ticks=3, rates=rates)
    sw.bind(cpg, _Pipeline())
    assert cpg.nominal_rate_cpm == 51.0  # the initial policy's
    phase = {"v": np.pi / 2}
    sw.phase = lambda: phase["v"]
    obs = np.zeros(46, np.float32)
    obs[0] = 1.0
    mapping = ActionMapping()
    commanded = []
    for _ in range(6):
        commanded.append(mapping.apply(sw(obs), cpg.nominal_rate_cpm).rate_cpm)
        cpg.step(0.02)
    assert commanded[-1] == pytest.approx(51.0 * (1 + mapping.rate_span * 0.5))
    phase["v"] = 0.0  # the rows now say rocky
    for _ in range(40):
        sw(obs)
        if sw.switches:
            break
    seen = [cpg.nominal_rate_cpm]
    for _ in range(3):
        sw(obs)
        seen.append(cpg.nominal_rate_cpm)
    assert seen == pytest.approx([53.25, 55.5, 57.75, 60.0])  # weights 1/4 .. 4/4
    sw.reset()  # a new episode starts on the initial policy's rate
    assert cpg.nominal_rate_cpm == 51.0
    cpg.reset()  # and the CPG alone on its gait's
    assert cpg.nominal_rate_cpm == 60.0
    with pytest.raises(HexpipeError, match="no nominal rate for terrain tall-grass"):
        PolicySwitcher(pols, clf, lambda: 0.0, rates={"low-grass": 51.0, "rocky": 60.0})


def test_classifier_rollouts_drive_each_policy_at_its_own_rate(tmp_path):
    """`train-classifier` drives a policy trained at another N0 at that N0, as the switcher
    runs it (before 2026-12-24 every driver ran at the first policy's rate: a low-grass policy
    on a 52-cycle gait made the rocky policy walk at 52 in the rollouts and at 60 on the
    course); such a set's cache key names the rates, and not the folder the files are in."""
    from hexpipe.classify.dataset import env_config, rollout
    from hexpipe.classify.train import (
        ClassifierConfig,
        _drivers,
        driver_rates,
        drivers_key,
        load_or_collect,
    )
    from hexpipe.sim.env import HexapodCPGEnv

    d = tmp_path / "pols"
    (d / "low-grass").mkdir(parents=True)
    shutil.copy(MODELS / "low-grass" / "policy.onnx", d / "low-grass" / "policy.onnx")

    def faster(spec):
        spec["cpg"]["rate_cpm"] = 72.0

    _with_spec(MODELS / "low-grass" / "policy.onnx", d / "rocky" / "policy.onnx", faster)
    cfg = ClassifierConfig(terrains=("low-grass", "rocky"), policies_dir=str(d), episodes=3,
                           nominal_episodes=0, heldout_episodes=1, episode_s=2.0)
    drivers, base = _drivers(cfg, say=lambda _: None)
    own = load_policy_set(d, ["low-grass"])["low-grass"].spec.nominal_rate_cpm
    assert driver_rates(drivers) == {"policy:low-grass": own, "policy:rocky": 72.0}
    assert drivers_key(cfg)["driver_rates_cpm"] == {"low-grass": own, "rocky": 72.0}
    same = ClassifierConfig(terrains=("low-grass",), policies_dir=str(d))
    assert "driver_rates_cpm" not in drivers_key(same)  # one rate: the key of old caches

    cfg = replace(cfg, course_episodes=0, course_train_episodes=0)
    cache = tmp_path / "rollouts.npz"
    got = load_or_collect(cfg, cache, progress=False, say=lambda _: None)
    ep = next(e for e in got["train"] if e.terrain == "low-grass" and e.driver == "policy:rocky")
    # the same files in another folder reuse the cache (their hashes are the key, not the path)
    shutil.copytree(d, tmp_path / "copy")
    said: list = []
    again = load_or_collect(replace(cfg, policies_dir=str(tmp_path / "copy")), cache,
                            progress=False, say=said.append)
    assert said == [f"using the rollouts in {cache}"]
    np.testing.assert_array_equal(again["train"][0].features, got["train"][0].features)
    env = HexapodCPGEnv(config=env_config("low-grass", cfg.episode_s, cfg.sensors, True, base))
    try:
        runs = {}
        for rate in (72.0, None):
            tg: list = []
            rollout(env, drivers["policy:rocky"], ep.seed, 0, targets=tg, nominal_rate_cpm=rate)
            runs[rate] = np.asarray(tg, np.float32)
            if rate is not None:
                assert env.unwrapped.cpg.nominal_rate_cpm == 72.0
    finally:
        env.close()
    np.testing.assert_array_equal(ep.extra["targets"], runs[72.0])
    assert np.abs(runs[72.0] - runs[None]).max() > 0.01  # the rate shows in the references
