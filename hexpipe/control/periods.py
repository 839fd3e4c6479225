"""Control periods: the one typed source of `sim_dt_s`, `cpg_dt_s` and `policy_dt_s`.

The env's config holds one (`env.control`), the exported policy carries it in its contract
(`hexpipe.control.policy_spec.PolicySpec.control`), and the runtime reads it from there.
"""

from __future__ import annotations

from dataclasses import dataclass

from hexpipe.config import bounded
from hexpipe.cpg.network import DEFAULT_CPG_DT_S


@dataclass(frozen=True)
class ControlConfig:
    """Control periods [s]. They travel into the exported policy's metadata; never literals."""

    sim_dt_s: float = bounded(0.002, gt=0, le=0.05)  # MuJoCo timestep
    cpg_dt_s: float = bounded(DEFAULT_CPG_DT_S, gt=0, le=0.1)  # CPG integration step (RK4)
    policy_dt_s: float = bounded(0.02, gt=0, le=1.0)  # policy / servo command period (50 Hz)

    def __post_init__(self) -> None:
        from hexpipe.errors import HexpipeError

        n = round(self.policy_dt_s / self.sim_dt_s)
        if n < 1 or abs(n * self.sim_dt_s - self.policy_dt_s) > 1e-9:
            raise HexpipeError(f"control.policy_dt_s = {self.policy_dt_s} must be a whole "
                               f"multiple of control.sim_dt_s = {self.sim_dt_s}")


DEFAULT_POLICY_DT_S = ControlConfig.__dataclass_fields__["policy_dt_s"].default
