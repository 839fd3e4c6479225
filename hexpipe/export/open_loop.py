"""Export the open-loop CPG behind a config's heading hold as a policy file: the baseline
"tuned CPG + hold, nothing learned" (scripts/ship_tuned_cpg.sh; docs/method.md "The baseline
\"tuned CPG + hold\"") in the form the robot runs, deploys and records.

The graph is obs [1, 46] -> MatMul with a zero [46, 2] weight -> action [1, 2]: the action is
0 for every finite observation, and NaN / inf in the observation still reach the action, so the
loop's nan_action trip fires as it does for a learned policy. The metadata is a learned
policy's (metadata.py), built from the config's env: the CPG at its rate, the action mapping
with its heading hold and filter (which `hexpipe run` applies around the graph, as for any
policy), the sensors and estimator. `hexpipe.source_sha256` is the config file's sha256.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hexpipe import __version__
from hexpipe.control.action_mapping import ACTION_SIZE
from hexpipe.control.observation import OBS_SIZE
from hexpipe.control.policy_spec import PolicySpec
from hexpipe.errors import HexpipeError
from hexpipe.export.metadata import build_metadata, encode_metadata
from hexpipe.export.observation_sources import random_observations
from hexpipe.export.sb3_model import load_config
from hexpipe.hashing import sha256_file

ALGORITHM = "open-loop CPG (action 0, nothing learned)"


def _zero_graph(path: Path, opset: int) -> None:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    weight = numpy_helper.from_array(np.zeros((OBS_SIZE, ACTION_SIZE), np.float32),
                                     "zero_weight")
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "zero_weight"], ["action"])], "open_loop_cpg",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, OBS_SIZE])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, ACTION_SIZE])],
        [weight])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 7  # what the torch exporter writes for opset 13 (the shipped policy.onnx)
    onnx.save(model, str(path))


def export_open_loop(config_path: str | Path, out_path: str | Path, *, n_random: int = 1000,
                     seed: int = 0) -> tuple[dict, np.ndarray, np.ndarray]:
    """Write `out_path` (.onnx) and `<out_path>.json`; (report, parity inputs, outputs)."""
    from hexpipe.export.onnx_export import OPSET, _finish_onnx, write_report
    from hexpipe.runtime.policy import OnnxPolicy

    config_path, out_path = Path(config_path), Path(out_path)
    if out_path.suffix != ".onnx":
        raise HexpipeError(f"--out {out_path} must end in .onnx")
    if not config_path.is_file():
        raise HexpipeError(f"--config {config_path} does not exist; give a model's "
                           "tuned_cpg.yaml or config.yaml")
    config = load_config(config_path)
    meta, notes = build_metadata(config, sha256_file(config_path),
                                 {"algorithm": ALGORITHM, "actor_hidden": [],
                                  "action_low": [-1.0] * ACTION_SIZE,
                                  "action_high": [1.0] * ACTION_SIZE}, None)
    spec = PolicySpec.from_metadata(meta)
    if spec.controller != "cpg":
        raise HexpipeError(f"{config_path} is a {spec.controller} controller; the open loop "
                           "needs the CPG")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.name}.{os.getpid()}.tmp")
    try:
        _zero_graph(tmp, OPSET)
        graph_info = _finish_onnx(tmp, encode_metadata(meta))
        batch = random_observations(n_random, np.random.default_rng(seed))
        policy = OnnxPolicy(tmp, io_binding=False)  # the robot's own loader and checks
        outputs = np.stack([policy(o) for o in batch.obs]).astype(np.float32)
        worst = float(np.max(np.abs(outputs))) if len(outputs) else 0.0
        if worst != 0.0:  # pragma: no cover - a zero weight gives exact zeros
            raise HexpipeError(f"the open-loop graph gave |action| {worst:g}; nothing written")
        parity = {"ok": True, "n": len(outputs), "max_abs_diff": worst, "tolerance": 0.0,
                  "reference": "action 0", "sources": {"random": {
                      "n": len(outputs), "max_abs_diff": worst, "mean_abs_diff": 0.0,
                      "action_range": [float(outputs.min()), float(outputs.max())],
                      "detail": batch.detail}},
                  "rollout_source": "none (the action does not depend on the state)",
                  "notes": []}
        report = {"onnx": str(out_path), "source": str(config_path),
                  "source_sha256": meta["hexpipe.source_sha256"], "config_yaml": str(config_path),
                  "algorithm": ALGORITHM, "policy": meta["hexpipe.policy"],
                  "graph": graph_info, "parity": parity, "defaults_used": notes,
                  "hexpipe_version": __version__, "metadata": meta}
        os.replace(tmp, out_path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return write_report(out_path, report), batch.obs, outputs
