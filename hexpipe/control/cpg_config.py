"""Build a CPGController from config: the env's `cpg` section, or exported-policy metadata.

Both the env (training) and the robot runtime (from the policy contract's `cpg`) call
`controller_from_config`, so the gait the policy trained with is exactly the gait the robot
runs (numpy only). It accepts both forms:
- the env's section: `gait` a preset name, `rate_cpm`, `params`, `mapping` overrides;
- `CPGController.to_config()`: `gait` a full dict, `params`, `mapping`, `cpg_dt_s`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hexpipe.config import bounded
from hexpipe.cpg.controller import CPGController
from hexpipe.cpg.gaits import get_gait
from hexpipe.cpg.mapping import JointMapping
from hexpipe.cpg.network import CPGParams
from hexpipe.errors import HexpipeError


@dataclass(frozen=True)
class CPGConfig:
    gait: str = "tripod"
    rate_cpm: float = bounded(60.0, gt=0, le=600)  # nominal gait rate N [cycles/min] -> 1 s period
    params: dict = field(default_factory=dict)  # CPGParams overrides (sigma, lambda, ...)
    mapping: dict = field(default_factory=dict)  # JointMapping overrides (defaults there)


def controller_from_config(config: dict, cpg_dt_s: float | None = None) -> CPGController:
    """A CPGController from either config form; `cpg_dt_s` fills in where the config has none."""
    if isinstance(config.get("gait"), dict):
        return CPGController.from_config({"cpg_dt_s": cpg_dt_s, **config})
    dt_s = config.get("cpg_dt_s", cpg_dt_s)
    if dt_s is None:
        raise HexpipeError("the CPG config gives no cpg_dt_s; pass the control period")
    try:
        return CPGController(get_gait(config.get("gait", "tripod"), config.get("rate_cpm")),
                             CPGParams(**(config.get("params") or {})),
                             JointMapping.from_dict(config.get("mapping") or {}), float(dt_s))
    except TypeError as exc:
        raise HexpipeError(f"CPG config does not match this hexpipe's CPG ({exc}); "
                           "re-export the policy with this version") from None
