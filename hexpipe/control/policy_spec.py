"""The policy contract: everything a runtime must do exactly as training did (numpy only).

`PolicySpec` holds the observation layout, the action mapping, the CPG, the control periods,
the sensor preset and bus the policy trained with, the estimator settings and the source of
the observed body velocity. `hexpipe export` writes it into the ONNX metadata under
`hexpipe.policy_spec` (one JSON value); `hexpipe run`, `hexpipe compare --closed-loop` and the
deploy bundle read it back with `PolicySpec.from_metadata`. It is the one place the runtime
gets control periods and action spans from.

Policies exported before the contract existed carry `hexpipe.control`, `hexpipe.cpg`,
`hexpipe.action_mapping` and `hexpipe.config`; `from_legacy_metadata` is the one conversion
from those (their sensors section through `upgrade_sensor_dict`: bus "ideal", as they trained).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from hexpipe.config import from_dict, to_dict
from hexpipe.control.action_mapping import ACTION_SIZE, ActionMapping
from hexpipe.control.cpg_config import CPGConfig, controller_from_config
from hexpipe.control.estimator import EstimatorConfig
from hexpipe.control.observation import OBS_SIZE, layout_table
from hexpipe.control.periods import ControlConfig
from hexpipe.control.sensor_model import SensorConfig, upgrade_sensor_dict
from hexpipe.errors import HexpipeError

SPEC_KEY = "hexpipe.policy_spec"
SPEC_VERSION = 1
ACTION_MAPPING_TYPE = "rate_and_turn"


@dataclass(frozen=True)
class PolicySpec:
    """What the exported policy expects of whoever runs it."""

    version: int = SPEC_VERSION
    controller: Literal["cpg", "joints"] = "cpg"
    obs_size: int = OBS_SIZE
    action_size: int = ACTION_SIZE
    observation_layout: list = field(default_factory=layout_table)  # index, field, unit
    action_mapping: ActionMapping = field(default_factory=ActionMapping)
    cpg: dict = field(default_factory=lambda: to_dict(CPGConfig()))  # env form or to_config()
    control: ControlConfig = field(default_factory=ControlConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)  # preset, bus, lin_vel_source
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)

    @property
    def lin_vel_source(self) -> str:
        return self.sensors.lin_vel_source

    def make_cpg(self):
        """The CPGController the policy trained with, at its cpg_dt_s."""
        return controller_from_config(self.cpg, self.control.cpg_dt_s)

    @property
    def nominal_rate_cpm(self) -> float:
        return float(self.make_cpg().gait.rate_cpm)

    def to_dict(self) -> dict:
        return to_dict(self)

    def to_metadata(self) -> dict[str, Any]:
        return {SPEC_KEY: self.to_dict()}

    @classmethod
    def from_dict(cls, data: dict, where: str = SPEC_KEY) -> PolicySpec:
        spec = from_dict(cls, data, where)
        if spec.version > SPEC_VERSION:
            raise HexpipeError(f"{where}.version = {spec.version} is newer than this hexpipe "
                               f"({SPEC_VERSION}); update hexpipe on this machine")
        return spec

    @classmethod
    def from_env(cls, env: dict, controller: str = "cpg") -> tuple[PolicySpec, list[str]]:
        """The spec of an env config section (a resolved `EnvConfig` as a dict, or the
        overrides of a hand-made config); notes say which parts came from defaults."""
        defaults = {"control": ControlConfig(), "cpg": CPGConfig(),
                    "action_mapping": ActionMapping()}
        notes = [f"env.{key} missing: default {to_dict(value)}"
                 for key, value in defaults.items() if not env.get(key)]
        mapping = dict(env.get("action_mapping") or {})
        kind = mapping.pop("type", ACTION_MAPPING_TYPE)
        if kind != ACTION_MAPPING_TYPE:
            raise HexpipeError(f"action mapping {kind!r} is not known to this hexpipe; use "
                               f"{ACTION_MAPPING_TYPE!r}")
        mapping = {k: v for k, v in mapping.items() if k in ("rate_span", "turn_span", "filter_alpha",
                                                           "heading_gain", "start_gate_radius")}
        data = {"controller": controller,
                "action_mapping": mapping,
                "cpg": env.get("cpg") or to_dict(CPGConfig()),
                "control": env.get("control") or {},
                "sensors": upgrade_sensor_dict(env.get("sensors")),
                "estimator": env.get("estimator") or {}}
        if controller == "joints":
            data["action_size"] = 18
        spec = cls.from_dict(data, "env config")
        spec.make_cpg()  # a CPG section this hexpipe cannot build is refused here, not on the robot
        return spec, notes

    @classmethod
    def from_metadata(cls, meta: dict, where: str = "policy") -> PolicySpec:
        """The spec a decoded ONNX metadata dict carries (new or legacy layout)."""
        if isinstance(meta.get(SPEC_KEY), dict):
            return cls.from_dict(meta[SPEC_KEY], f"{where} {SPEC_KEY}")
        return from_legacy_metadata(meta, where)


def from_legacy_metadata(meta: dict, where: str = "policy") -> PolicySpec:
    """The one conversion of pre-contract metadata (hexpipe.control/cpg/action_mapping)."""
    control, cpg = meta.get("hexpipe.control"), meta.get("hexpipe.cpg")
    if not isinstance(control, dict) or "policy_dt_s" not in control or not isinstance(cpg, dict):
        raise HexpipeError(f"{where} has neither {SPEC_KEY} nor hexpipe.cpg / hexpipe.control "
                           "metadata; re-export it with `hexpipe export`")
    config = meta.get("hexpipe.config") or {}
    env = config.get("resolved_env") or config.get("env") or {}
    sensors = env.get("sensors") if isinstance(env, dict) else None
    sensors = upgrade_sensor_dict(sensors) if sensors else {"bus": "ideal"}
    try:
        spec, _ = PolicySpec.from_env({
            "control": {k: control[k] for k in ("sim_dt_s", "cpg_dt_s", "policy_dt_s")
                        if k in control},
            "cpg": cpg, "action_mapping": meta.get("hexpipe.action_mapping") or {},
            "sensors": sensors}, controller="cpg")
    except HexpipeError as exc:  # name the file: the env config here is its old metadata
        raise HexpipeError(f"{where} (pre-contract metadata): {exc}") from None
    if "hexpipe.action_size" in meta and int(meta["hexpipe.action_size"]) != spec.action_size:
        raise HexpipeError(f"{where} has {meta['hexpipe.action_size']} actions; this runtime "
                           f"drives the CPG with {spec.action_size}")
    return spec
