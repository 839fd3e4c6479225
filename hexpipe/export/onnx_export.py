"""Export an SB3 SAC / PPO policy to ONNX (opset 13, static [1, 46] -> [1, 2]) and prove parity.

`export_onnx(model_path, out_path)` writes `out_path` (the .onnx, metadata inside, see
metadata.py) and `<out_path>.json` (parity report + metadata) and returns the report. Parity is
onnxruntime (through the robot's own `OnnxPolicy`) against SB3's `model.predict(...,
deterministic=True)` in torch, on random observations and on rollout observations
(observation_sources.py says which source was used); it must hold to `tol` (PARITY_TOL, 5e-5) or nothing
is written. Opset 13 because TensorRT 8.2 on JetPack 4.6 supports no newer one; the legacy
TorchScript exporter (`dynamo=False`) because the dynamo exporter fails on the SB3 actor.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hexpipe import __version__, jsonio
from hexpipe.control.action_mapping import ACTION_SIZE
from hexpipe.control.observation import OBS_SIZE
from hexpipe.control.policy_spec import PolicySpec
from hexpipe.errors import HexpipeError
from hexpipe.export.metadata import build_metadata, encode_metadata
from hexpipe.export.observation_sources import (
    RolloutObs,
    random_observations,
    rollout_observations,
)
from hexpipe.export.sb3_model import (
    load_config,
    load_obs_normalization,
    load_sb3_model,
    resolve_model_files,
)
from hexpipe.hashing import sha256_file

OPSET = 13
# onnxruntime vs torch on the same float32 actor: two GEMM implementations round differently,
# and by CPU (torch picks AVX-512 kernels where it can). 1e-5 held on the machines of the first
# sessions; on an AMD EPYC with AVX-512 the shipped rocky actor reached 1.51e-5 on env-rollout
# observations (2026-12-19; random ones 6e-6). 5e-5 is still far below anything the robot can
# act on: 5e-5 of the action moves the gait rate by 0.0025 % and the stride by 0.002 %, and a
# servo step is 0.24 deg.
PARITY_TOL = 5e-5
Progress = Callable[[str], None]

__all__ = ["OPSET", "PARITY_TOL", "export_onnx", "export_onnx_with_data", "load_sb3_model"]


def export_onnx(model_path: str | Path, out_path: str | Path, check_parity: bool = True,
                rollout_obs: RolloutObs = None, **kwargs: Any) -> dict:
    """Export MODEL to `out_path` (.onnx) and `<out_path>.json`; return the report dict.

    kwargs: n_random (1000), n_rollout (1000), terrain (None), seed (0), tol (5e-5),
    progress (callable(str) for status lines).
    """
    report, _, _ = export_onnx_with_data(model_path, out_path, check_parity, rollout_obs,
                                         **kwargs)
    return report


def export_onnx_with_data(model_path: str | Path, out_path: str | Path, check_parity: bool = True,
                          rollout_obs: RolloutObs = None, *, n_random: int = 1000,
                          n_rollout: int = 1000, terrain: str | None = None, seed: int = 0,
                          tol: float = PARITY_TOL, progress: Progress | None = None,
                          ) -> tuple[dict, np.ndarray, np.ndarray]:
    """As `export_onnx`, also returning the parity inputs (N, 46) and reference outputs (N, 2)."""
    say = progress or (lambda _msg: None)
    out_path = Path(out_path)
    if out_path.suffix != ".onnx":
        raise HexpipeError(f"--out {out_path} must end in .onnx")
    if out_path.exists() and out_path.is_dir():
        raise HexpipeError(f"--out {out_path} is a directory; give a .onnx file path")
    files = resolve_model_files(model_path)
    say(f"loading {files.policy_zip}")
    config = load_config(files.config_yaml)
    sha = sha256_file(files.policy_zip)
    model = load_sb3_model(files.policy_zip)
    from hexpipe.export.actor_graph import (
        build_actor_module,
        describe_policy,
        sb3_reference_actions,
    )

    obs_norm = load_obs_normalization(files.vecnormalize_pkl)
    module = build_actor_module(model, obs_norm)  # checks Box(46) -> Box(2)
    policy_info = describe_policy(model)
    norm_info = None if obs_norm is None else {
        "source": str(files.vecnormalize_pkl.name), "clip_obs": obs_norm["clip_obs"],
        "epsilon": obs_norm["epsilon"], "folded_into_graph": True}
    meta, notes = build_metadata(config, sha, policy_info, norm_info)
    spec = PolicySpec.from_metadata(meta)
    terrain = terrain or _config_terrain(config)
    if files.config_yaml is None:
        notes.insert(0, "no config.yaml beside the model: all env sections from defaults")

    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp_onnx = out_path.with_name(f".{out_path.name}.{os.getpid()}.tmp")
    try:
        say("exporting ONNX (opset 13)")
        _torch_export(module, tmp_onnx)
        graph_info = _finish_onnx(tmp_onnx, encode_metadata(meta))
        parity: dict | None = None
        inputs = np.zeros((0, OBS_SIZE), np.float32)
        outputs = np.zeros((0, ACTION_SIZE), np.float32)
        if check_parity:
            say("checking parity: onnxruntime vs torch")
            parity, inputs, outputs = _parity(
                tmp_onnx, model, module, obs_norm, sb3_reference_actions, rollout_obs,
                n_random=n_random, n_rollout=n_rollout, terrain=terrain, seed=seed, tol=tol,
                model_dir=files.policy_zip.parent,
                rate_cpm=spec.nominal_rate_cpm, policy_dt_s=spec.control.policy_dt_s)
            if not parity["ok"]:
                raise HexpipeError(
                    f"parity failed: onnxruntime vs torch max abs diff "
                    f"{parity['max_abs_diff']:.3g} > {tol:g}; nothing was written")
        report = {
            "onnx": str(out_path), "source": str(files.policy_zip), "source_sha256": sha,
            "config_yaml": str(files.config_yaml) if files.config_yaml else None,
            "algorithm": policy_info["algorithm"], "policy": policy_info,
            "graph": graph_info, "parity": parity, "defaults_used": notes,
            "hexpipe_version": __version__, "metadata": meta,
        }
        os.replace(tmp_onnx, out_path)
    finally:
        if tmp_onnx.exists():
            tmp_onnx.unlink()
    return write_report(out_path, report), inputs, outputs


def write_report(onnx_path: Path, report: dict) -> dict:
    """`<onnx_path>.json` (the report people and `hexpipe deploy` read); the report with its
    path under `report_json`."""
    json_path = onnx_path.with_name(onnx_path.name + ".json")
    json_path.write_text(jsonio.dumps(report, indent=2, sort_keys=True, default=_jsonable) + "\n")
    report["report_json"] = str(json_path)
    return report


def _torch_export(module: Any, path: Path) -> None:
    """torch.onnx.export with the legacy exporter, static batch 1, opset 13."""
    import torch

    dummy = torch.zeros((1, OBS_SIZE), dtype=torch.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation notice
        torch.onnx.export(module, (dummy,), str(path), input_names=["obs"],
                          output_names=["action"], opset_version=OPSET, dynamo=False,
                          do_constant_folding=True, dynamic_axes=None)


def _finish_onnx(path: Path, props: dict[str, str]) -> dict:
    """Attach metadata, check the model, assert opset and static shapes; graph summary."""
    import onnx

    model = onnx.load(str(path))
    del model.metadata_props[:]
    for key, value in props.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    model.producer_name = "hexpipe"
    model.producer_version = __version__
    model.doc_string = ("hexpipe deterministic actor: obs [1, 46] float32 -> action [1, 2] "
                        "float32; metadata hexpipe.* (JSON strings) describe how to run it")
    onnx.checker.check_model(model)
    opsets = {o.domain or "ai.onnx": o.version for o in model.opset_import}
    if opsets.get("ai.onnx") != OPSET:
        raise HexpipeError(f"exported opset {opsets} is not {OPSET}")  # pragma: no cover
    shapes = {}
    for value in list(model.graph.input) + list(model.graph.output):
        dims = [d.dim_value if d.HasField("dim_value") else d.dim_param
                for d in value.type.tensor_type.shape.dim]
        if not all(isinstance(d, int) and d > 0 for d in dims):  # pragma: no cover
            raise HexpipeError(f"exported tensor {value.name} has a dynamic shape {dims}")
        shapes[value.name] = dims
    onnx.save(model, str(path))
    return {"opset": OPSET, "shapes": shapes, "ops": sorted({n.op_type for n in model.graph.node}),
            "n_nodes": len(model.graph.node), "bytes": path.stat().st_size}


def _parity(onnx_path: Path, model: Any, module: Any, obs_norm: dict | None,
            reference_fn: Callable, rollout_obs: RolloutObs, *, n_random: int, n_rollout: int,
            terrain: str | None, seed: int, tol: float, model_dir: Path, rate_cpm: float,
            policy_dt_s: float) -> tuple[dict, np.ndarray, np.ndarray]:
    """onnxruntime (OnnxPolicy, batch 1) vs SB3 predict (torch) on random + rollout inputs."""
    import torch

    from hexpipe.runtime.policy import OnnxPolicy

    policy = OnnxPolicy(onnx_path)
    rng = np.random.default_rng(seed)
    random_batch = random_observations(n_random, rng)
    rollout_batch, notes = rollout_observations(
        rollout_obs, n_rollout, policy, rng, model_dir=model_dir, terrain=terrain, seed=seed,
        rate_cpm=rate_cpm, policy_dt_s=policy_dt_s)
    sources = {}
    all_obs, all_ref = [], []
    for batch in (random_batch, rollout_batch):
        ort_out = np.stack([policy(x) for x in batch.obs])
        ref = reference_fn(model, batch.obs, obs_norm)
        with torch.no_grad():
            mod_out = module(torch.as_tensor(batch.obs)).numpy()
        diff = np.abs(ort_out.astype(np.float64) - ref)
        sources[batch.kind] = {
            "n": len(batch.obs), "detail": batch.detail,
            "max_abs_diff": float(diff.max()), "mean_abs_diff": float(diff.mean()),
            "graph_module_vs_sb3": float(np.abs(mod_out.astype(np.float64) - ref).max()),
            "action_range": [float(ref.min()), float(ref.max())],
        }
        all_obs.append(batch.obs)
        all_ref.append(ref)
    max_diff = max(s["max_abs_diff"] for s in sources.values())
    n_total = sum(s["n"] for s in sources.values())
    parity = {"reference": "SB3 model.predict(obs, deterministic=True) in torch",
              "candidate": "onnxruntime via hexpipe.runtime.policy.OnnxPolicy (batch 1)",
              "n": n_total, "max_abs_diff": max_diff, "tolerance": tol,
              "ok": bool(max_diff <= tol and n_total >= 1), "sources": sources,
              "rollout_source": rollout_batch.kind, "notes": notes}
    return parity, np.concatenate(all_obs), np.concatenate(all_ref).astype(np.float32)


def _config_terrain(config: dict) -> str | None:
    """The terrain the model was trained on (env rollouts use it), if the config names one."""
    for section in (config.get("resolved_env"), config.get("env"), config):
        if isinstance(section, dict) and isinstance(section.get("terrain"), str):
            return section["terrain"]
    return None


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)
