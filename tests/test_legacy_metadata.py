"""`PolicySpec.from_legacy_metadata`: ONNX policies exported before the policy contract (keys
hexpipe.control, hexpipe.cpg, hexpipe.action_mapping, hexpipe.config, ... as the first
shipped models carried them) load through the one conversion."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hexpipe.control.policy_spec import SPEC_KEY, PolicySpec, from_legacy_metadata
from hexpipe.errors import HexpipeError

# What `hexpipe export` wrote before hexpipe.policy_spec existed (the layout of
# models/rocky/policy.onnx at commit b6389b6), with values changed from the defaults so the
# test sees that each one is read.
OLD_SENSORS = {"accel_noise_mps2": 0.1, "gyro_noise_radps": 0.02, "joint_noise_rad": 0.002,
               "joint_quantization_rad": 0.0041887902047863905, "lin_vel_noise_mps": 0.02,
               "lin_vel_source": "estimated", "quat_noise_rad": 0.005}
OLD_CONTROL = {"cpg_dt_s": 0.005, "policy_dt_s": 0.04, "sim_dt_s": 0.002}
OLD_CPG = {"gait": "tripod", "rate_cpm": 72.0, "params": {},
           "mapping": {"hip_amp_rad": 0.3, "home_rad": [0.0, 0.1, -1.584], "knee_lift_rad": 0.4}}
OLD_MAPPING = {"a0": "gait rate N = N0 * (1 + rate_span * a0)",
               "a1": "hip stride scale left 1 - turn_span * a1, right 1 + turn_span * a1",
               "rate_span": 0.3, "turn_span": 0.2, "type": "rate_and_turn"}


def legacy_metadata(env_key: str = "resolved_env", sensors: dict | None = OLD_SENSORS) -> dict:
    from hexpipe.control.observation import layout_table

    env = {"control": OLD_CONTROL, "cpg": OLD_CPG,
           "action_mapping": {"rate_span": 0.3, "turn_span": 0.2}}
    if sensors is not None:
        env["sensors"] = sensors
    return {
        "hexpipe.version": "0.1.0",
        "hexpipe.source_sha256": "0" * 64,
        "hexpipe.observation_layout": layout_table(),
        "hexpipe.obs_size": 46,
        "hexpipe.action_size": 2,
        "hexpipe.action_mapping": OLD_MAPPING,
        "hexpipe.cpg": OLD_CPG,
        "hexpipe.control": OLD_CONTROL,
        "hexpipe.config": {"algo": "sac", "controller": "cpg", "terrain": "rocky",
                           env_key: env},
        "hexpipe.policy": {"algorithm": "SAC", "actor_hidden": [256, 256],
                           "activation": ["ReLU"], "action_low": [-1.0, -1.0],
                           "action_high": [1.0, 1.0], "net_arch": [256, 256], "use_sde": False},
        "hexpipe.normalization": None,
        "hexpipe.defaults_used": [],
    }


def write_legacy_onnx(path: Path, meta: dict) -> Path:
    """A real ONNX actor (46 -> 2, tanh) carrying `meta` the way the old export wrote it
    (each value a JSON string)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(1)
    w = numpy_helper.from_array((0.05 * rng.standard_normal((46, 2))).astype(np.float32), "W")
    b = numpy_helper.from_array(np.array([0.1, -0.1], dtype=np.float32), "B")
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["obs", "W", "B"], ["pre"]),
         helper.make_node("Tanh", ["pre"], ["action"])], "legacy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 46])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 2])], [w, b])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, json.dumps(value, sort_keys=True)
    onnx.save(model, str(path))
    return path


def test_legacy_onnx_converts_to_the_policy_contract(tmp_path):
    from hexpipe.runtime.policy import OnnxPolicy

    policy = OnnxPolicy(write_legacy_onnx(tmp_path / "old.onnx", legacy_metadata()))
    assert SPEC_KEY not in policy.metadata
    spec = policy.spec
    assert (spec.obs_size, spec.action_size, spec.controller) == (46, 2, "cpg")
    c = spec.control
    assert (c.sim_dt_s, c.cpg_dt_s, c.policy_dt_s) == (0.002, 0.005, 0.04)
    assert policy.control["policy_dt_s"] == 0.04
    assert (spec.action_mapping.rate_span, spec.action_mapping.turn_span) == (0.3, 0.2)
    assert spec.nominal_rate_cpm == 72.0
    cpg = spec.make_cpg()
    assert cpg.mapping.hip_amp_rad == pytest.approx(0.3)
    assert cpg.mapping.knee_lift_rad == pytest.approx(0.4)
    # the old sensors section: trained on every joint every step, the wider training noise
    assert spec.sensors.bus == "ideal" and spec.sensors.preset == "train"
    assert spec.lin_vel_source == "estimated"
    assert spec.observation_layout == legacy_metadata()["hexpipe.observation_layout"]
    # the conversion is what from_metadata does with old files, and the result round-trips
    assert PolicySpec.from_metadata(policy.metadata) == spec
    assert PolicySpec.from_metadata(spec.to_metadata()) == spec
    action = policy(np.zeros(46, dtype=np.float32))
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)


def test_older_legacy_layouts_fill_what_they_lack():
    # no sensors section at all (the earliest exports): the ideal bus, the default velocity
    spec = from_legacy_metadata(legacy_metadata(sensors=None))
    assert spec.sensors.bus == "ideal"
    assert spec.lin_vel_source == PolicySpec().lin_vel_source
    # a hand-made config: its `env` section instead of `resolved_env`
    spec = from_legacy_metadata(legacy_metadata(env_key="env"))
    assert spec.lin_vel_source == "estimated" and spec.control.policy_dt_s == 0.04
    # the legacy keys alone rule the periods and CPG, even when hexpipe.config is empty
    meta = {**legacy_metadata(), "hexpipe.config": {}}
    spec = from_legacy_metadata(meta)
    assert spec.control.policy_dt_s == 0.04 and spec.nominal_rate_cpm == 72.0


@pytest.mark.parametrize("case", ["no_control", "no_cpg", "actions", "bad_period"])
def test_broken_legacy_metadata_is_one_line(case, tmp_path):
    from hexpipe.runtime.policy import OnnxPolicy

    meta = legacy_metadata()
    if case == "no_control":
        del meta["hexpipe.control"]
    elif case == "no_cpg":
        meta["hexpipe.cpg"] = None
    elif case == "actions":
        meta["hexpipe.action_size"] = 3
    else:  # a policy period that is no whole number of physics steps
        meta["hexpipe.control"] = {**OLD_CONTROL, "policy_dt_s": 0.0213}
    path = write_legacy_onnx(tmp_path / "bad.onnx", meta)
    with pytest.raises(HexpipeError) as err:
        OnnxPolicy(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg
    if case in ("no_control", "no_cpg"):
        assert "re-export" in msg
    if case == "actions":
        assert "3 actions" in msg


def test_run_drives_the_sim_with_a_legacy_policy(tmp_path):
    path = write_legacy_onnx(tmp_path / "old.onnx", legacy_metadata())
    r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "run", "--backend", "sim",
                        "--policy", str(path), "--duration", "1", "--fast"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "end: duration" in r.stdout
