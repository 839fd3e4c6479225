"""The ONNX metadata schema: everything the robot needs to run an exported policy.

Each `metadata_props` entry has a key below and a JSON-encoded string value (decode with
`json.loads`; `hexpipe.runtime.policy.OnnxPolicy.metadata` does it for every `hexpipe.*` key).

| key                         | value (JSON)                                                  |
|-----------------------------|---------------------------------------------------------------|
| hexpipe.version             | hexpipe version string that exported the model                |
| hexpipe.source_sha256       | sha256 of the source policy.zip                               |
| hexpipe.observation_layout  | hexpipe.control.observation.layout_table()                    |
| hexpipe.obs_size            | 46                                                            |
| hexpipe.action_size         | 2                                                             |
| hexpipe.action_mapping      | config env.action_mapping (default ActionMapping().to_dict()) |
| hexpipe.cpg                 | config env.cpg (CPGController.to_config(): gait, params, ...) |
| hexpipe.control             | config env.control: {sim_dt_s, cpg_dt_s, policy_dt_s}         |
| hexpipe.config              | the full config.yaml as JSON ({} if there was none)           |
| hexpipe.policy              | algorithm, actor hidden sizes, activation, action bounds      |
| hexpipe.normalization       | null, or the folded VecNormalize statistics' summary           |
| hexpipe.defaults_used       | which of the above came from defaults, not config.yaml        |

Keys beyond the first nine are additions; readers must ignore keys they do not know.
"""

from __future__ import annotations

from typing import Any

from hexpipe import __version__, jsonio
from hexpipe.control.action_mapping import ACTION_SIZE, ActionMapping
from hexpipe.control.observation import OBS_SIZE, layout_table

PREFIX = "hexpipe."
DEFAULT_CONTROL = {"sim_dt_s": 0.002, "cpg_dt_s": 0.005, "policy_dt_s": 0.02}  # [s]
DEFAULT_RATE_CPM = 60.0  # gait rate used only when no CPG config says otherwise
DEFAULT_GAIT = "tripod"  # hexpipe.sim.env_config.CPGConfig.gait


def default_cpg_config() -> dict | None:
    """CPGController(tripod).to_config() (the env's default gait) when hexpipe.cpg imports."""
    try:
        from hexpipe.cpg import CPGController, get_gait
    except ImportError:
        return None
    try:
        return CPGController(get_gait(DEFAULT_GAIT)).to_config()
    except Exception:  # noqa: BLE001 - a CPG that cannot build with defaults gives none
        return None


def env_section_sources(config: dict) -> list[tuple[str, dict]]:
    """Where env settings may live, most complete first.

    `hexpipe train` writes its TrainConfig flat with `env:` holding only the overrides and
    `resolved_env:` the whole resolved env config; hand-made models have `env:` alone.
    """
    sources = []
    for name in ("resolved_env", "env"):
        section = config.get(name)
        if isinstance(section, dict):
            sources.append((name, section))
    return sources


def _first(config: dict, key: str) -> tuple[object, str | None]:
    for name, section in env_section_sources(config):
        if section.get(key):
            return section[key], name
    return None, None


def resolve_env_sections(config: dict) -> tuple[dict, list[str]]:
    """action_mapping, cpg and control from the config, defaults filled in; plus notes."""
    notes: list[str] = []
    mapping, _ = _first(config, "action_mapping")
    if not mapping:
        mapping = ActionMapping().to_dict()
        notes.append("env.action_mapping missing: default ActionMapping().to_dict()")
    elif isinstance(mapping, dict) and "type" not in mapping:
        # the env config's short form {rate_span, turn_span}: spell out what it means
        mapping = {**ActionMapping(**{k: float(v) for k, v in mapping.items()
                                      if k in ("rate_span", "turn_span")}).to_dict(), **mapping}
    cpg, _ = _first(config, "cpg")
    if not cpg:
        cpg = default_cpg_config()
        notes.append("env.cpg missing: " + (f"default CPGController({DEFAULT_GAIT}).to_config()"
                                            if cpg else
                                            "hexpipe.cpg unavailable, cpg metadata is null"))
    control_cfg, _ = _first(config, "control")
    control_cfg = dict(control_cfg or {})
    control = {}
    for key, value in DEFAULT_CONTROL.items():
        if key in control_cfg:
            control[key] = float(control_cfg[key])
        else:
            control[key] = value
            notes.append(f"env.control.{key} missing: default {value}")
    for key, value in control_cfg.items():  # keep extra control keys the config carries
        control.setdefault(key, value)
    return {"action_mapping": mapping, "cpg": cpg, "control": control}, notes


def nominal_rate_cpm(cpg: dict | None) -> float:
    """The gait rate N [cycles/min] a CPG config names, searched under common keys."""
    if not cpg:
        return DEFAULT_RATE_CPM
    for section in (cpg, cpg.get("params") or {}, cpg.get("gait") or {}):
        if not isinstance(section, dict):
            continue
        for key in ("rate_cpm", "N", "gait_rate_cpm", "rate"):
            value = section.get(key)
            if isinstance(value, (int, float)) and value > 0:
                return float(value)
    return DEFAULT_RATE_CPM


def build_metadata(config: dict, source_sha256: str, policy_info: dict,
                   normalization: dict | None) -> tuple[dict[str, Any], list[str]]:
    """The decoded metadata dict (keys with the `hexpipe.` prefix) and the defaults notes."""
    sections, notes = resolve_env_sections(config)
    meta = {
        "hexpipe.version": __version__,
        "hexpipe.source_sha256": source_sha256,
        "hexpipe.observation_layout": layout_table(),
        "hexpipe.obs_size": OBS_SIZE,
        "hexpipe.action_size": ACTION_SIZE,
        "hexpipe.action_mapping": sections["action_mapping"],
        "hexpipe.cpg": sections["cpg"],
        "hexpipe.control": sections["control"],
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
