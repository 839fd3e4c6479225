"""The ONNX metadata schema: everything the robot needs to run an exported policy.

Each `metadata_props` entry has a key below and a JSON-encoded string value (decode with
`json.loads`; `hexpipe.runtime.policy.OnnxPolicy.metadata` does it for every `hexpipe.*` key).

| key                    | value (JSON)                                                    |
|------------------------|-----------------------------------------------------------------|
| hexpipe.version        | hexpipe version string that exported the model                  |
| hexpipe.source_sha256  | sha256 of the source policy.zip                                 |
| hexpipe.policy_spec    | the policy contract (`hexpipe.control.policy_spec.PolicySpec`): |
|                        | observation layout, action mapping, CPG, control periods,       |
|                        | sensor preset and bus, estimator, lin_vel_source                |
| hexpipe.config         | the full config.yaml as JSON ({} if there was none)             |
| hexpipe.policy         | algorithm, actor hidden sizes, activation, action bounds        |
| hexpipe.normalization  | null, or the folded VecNormalize statistics' summary            |
| hexpipe.defaults_used  | which parts of the spec came from defaults, not config.yaml     |

The spec is built from the config's resolved env (`resolved_env`, what `hexpipe train`
writes) or, for a hand-made config, its `env` section. Readers must ignore keys they do not
know. Models exported before the spec (keys hexpipe.control, hexpipe.cpg, ...) are read by
`hexpipe.control.policy_spec.from_legacy_metadata`.
"""

from __future__ import annotations

from typing import Any

from hexpipe import __version__, jsonio
from hexpipe.control.policy_spec import PolicySpec


def env_section(config: dict) -> dict:
    """The env config a training config holds: `resolved_env` (train), else `env`."""
    for name in ("resolved_env", "env"):
        section = config.get(name)
        if isinstance(section, dict):
            return section
    return {}


def policy_spec_from_config(config: dict) -> tuple[PolicySpec, list[str]]:
    controller = config.get("controller", "cpg")
    return PolicySpec.from_env(env_section(config),
                               controller=controller if controller in ("cpg", "joints")
                               else "cpg")


def build_metadata(config: dict, source_sha256: str, policy_info: dict,
                   normalization: dict | None) -> tuple[dict[str, Any], list[str]]:
    """The decoded metadata dict (keys with the `hexpipe.` prefix) and the defaults notes."""
    spec, notes = policy_spec_from_config(config)
    meta = {
        "hexpipe.version": __version__,
        "hexpipe.source_sha256": source_sha256,
        **spec.to_metadata(),
        "hexpipe.config": config,
        "hexpipe.policy": policy_info,
        "hexpipe.normalization": normalization,
        "hexpipe.defaults_used": notes,
    }
    return meta, notes


def encode_metadata(meta: dict[str, Any]) -> dict[str, str]:
    """Each value as a JSON string (ONNX metadata_props values are strings)."""
    return {key: jsonio.dumps(value, sort_keys=True, default=_json_default)
            for key, value in meta.items()}


def _json_default(value: Any) -> Any:
    """numpy scalars/arrays and paths in a YAML config still serialize."""
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)
