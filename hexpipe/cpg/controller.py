"""CPGController: what the env, the robot runtime and log replay call every policy step.

It owns one ``HopfCPG`` and one ``JointMapper``: ``step(dt_s, command)`` integrates
round(dt_s / cpg_dt_s) RK4 substeps at the commanded rate N and returns the 18 joint
references [rad] in JOINT_NAMES order with the commanded per-leg hip scale applied.
"""

from __future__ import annotations

import numpy as np

from hexpipe.cpg.command import CPGCommand
from hexpipe.cpg.gaits import TWO_PI, Gait
from hexpipe.cpg.mapping import JointMapper, JointMapping
from hexpipe.cpg.network import DEFAULT_CPG_DT_S, CPGParams, HopfCPG
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES

DEFAULT_PARAMS = CPGParams()
DEFAULT_MAPPING = JointMapping()
# How a run starts (the env's reset option `start`, `hexpipe run --start`, `hexpipe eval
# --start`): "walking", the CPG on its limit cycle; "standing", the CPG at rest and the robot
# standing still (paper Fig. 15's protocol). The Hopf oscillator's rest (radius 0) is an
# equilibrium it never leaves, so "at rest" is STANDING_RADIUS_FRAC R; it reaches 90 % of R in
# about ln(1 / 1e-3) / (sigma R^2) = 0.7 s at sigma 10.
START_MODES = ("walking", "standing")
STANDING_RADIUS_FRAC = 1e-3


class CPGController:
    """Gait generator for one robot: oscillators + joint mapping, stepped per policy step."""

    def __init__(self, gait: Gait, params: CPGParams = DEFAULT_PARAMS,
                 mapping: JointMapping = DEFAULT_MAPPING,
                 cpg_dt_s: float = DEFAULT_CPG_DT_S) -> None:
        self.params = params
        self.mapping = mapping  # the configured gait shape (to_config, every reset)
        self.active_mapping = mapping  # the one in force: `set_mapping` (policy switching)
        self.cpg_dt_s = float(cpg_dt_s)
        self.network = HopfCPG(gait, params, self.cpg_dt_s)
        self._mapper = JointMapper(mapping, params.amplitude_R)
        self._substeps_for: dict[float, int] = {}
        self._rate_cpm = gait.rate_cpm
        self._hip_scale = np.ones(6)
        # N0, the rate a policy's a0 scales (ActionMapping.apply): the gait's own; a switched set
        # of policies trained at different rates sets the active one's (`set_nominal_rate`)
        self.nominal_rate_cpm = float(gait.rate_cpm)

    @classmethod
    def from_config(cls, config: dict) -> CPGController:
        """Inverse of ``to_config()`` (what travels in an exported policy's metadata)."""
        try:
            return cls(Gait.from_dict(config["gait"]), CPGParams(**(config.get("params") or {})),
                       JointMapping.from_dict(config.get("mapping") or {}),
                       float(config["cpg_dt_s"]))
        except (KeyError, TypeError) as exc:
            raise HexpipeError(f"CPG config does not match this hexpipe's CPG ({exc}); "
                               "re-export it with this version") from None

    @property
    def gait(self) -> Gait:
        """The target gait."""
        return self.network.gait

    def reset(self, rng: np.random.Generator | None = None,
              random_state: bool = False) -> np.ndarray:
        """Restart and return the first joint references (18,) [rad].

        Default: on the gait's limit cycle with the target phase pattern, so an episode wastes
        no time converging; with ``rng`` the cycle starts at a uniformly random phase.
        ``random_state=True`` draws every oscillator's state from ``rng`` instead (it then
        converges onto the gait within a few periods).
        """
        self._rate_cpm = self.network.gait.rate_cpm
        self._hip_scale = np.ones(6)
        self.nominal_rate_cpm = float(self.network.gait.rate_cpm)
        if self.active_mapping is not self.mapping:
            self.set_mapping(self.mapping)
        if random_state:
            if rng is None:
                raise HexpipeError("a random CPG start needs an rng; pass "
                                   "numpy.random.default_rng(seed)")
            self.network.reset(rng=rng)
        else:
            self.network.reset()
            if rng is not None:
                self.network.reset_on_cycle(float(rng.uniform(0.0, TWO_PI)))
        return self.joint_targets()

    def _substeps(self, dt_s: float) -> int:
        n = self._substeps_for.get(dt_s)
        if n is None:
            n = round(dt_s / self.cpg_dt_s)
            if n < 1 or abs(n * self.cpg_dt_s - dt_s) > 1e-6 * dt_s:
                raise HexpipeError(f"control period {dt_s} s is not a whole multiple of the "
                                   f"CPG step {self.cpg_dt_s} s; choose policy_dt = k * cpg_dt")
            self._substeps_for[dt_s] = n
        return n

    def start_at_rest(self) -> np.ndarray:
        """After `reset`: shrink every oscillator to STANDING_RADIUS_FRAC of its radius (phases
        kept), so the gait grows from standstill; returns the joint references (~ the CPG's
        centre pose)."""
        self.network.scale_radius(STANDING_RADIUS_FRAC)
        return self.joint_targets()

    def hip_radius_frac(self) -> float:
        """The smallest hip oscillator radius over R (the action filter's start gate)."""
        return self.network.hip_radius_frac()

    def step(self, dt_s: float, command: CPGCommand | None = None) -> np.ndarray:
        """Advance dt_s at ``command``'s rate and return the joint references (18,) [rad].

        ``command=None`` keeps the gait's nominal rate and unit hip scale (open-loop CPG).
        """
        n = self._substeps(dt_s)
        if command is None:
            self._rate_cpm = self.network.rate_cpm
            self._hip_scale = None
            self.network.step(n)
        else:
            self._rate_cpm = command.rate_cpm
            self._hip_scale = command.hip_scale
            self.network.step(n, command.rate_cpm)
        return self.joint_targets()

    def joint_targets(self) -> np.ndarray:
        """Joint references (18,) [rad] of the current state with the last hip scale."""
        u, v = self.network.uv()
        return self._mapper(u, v, self._hip_scale)

    def set_mapping(self, mapping: JointMapping) -> None:
        """Run on with another gait shape (hip stroke, knee lift, standing pose) from the next
        joint references on; the oscillators are untouched. A switched set of per-terrain
        policies (`runtime.terrain.PolicySwitcher`) sets the active policy's own mapping, so
        each policy sees the CPG it trained with. `reset` returns to the configured one."""
        if mapping != self.active_mapping:
            self._mapper = JointMapper(mapping, self.params.amplitude_R)
        self.active_mapping = mapping

    def set_nominal_rate(self, rate_cpm: float) -> None:
        """The rate the next commands scale (N0 in N = N0 (1 + rate_span a0)): a switched set
        (`runtime.terrain.PolicySwitcher`) sets the active policy's own, so each policy's a0
        means what it meant in training. The oscillators are untouched; `reset` returns to the
        gait's rate."""
        self.nominal_rate_cpm = float(rate_cpm)

    def set_target_gait(self, gait: Gait, immediate: bool = False) -> None:
        """Start a smooth transition to ``gait`` (eqs. 6-7), or switch at once."""
        self.network.set_target_gait(gait, immediate)

    def state_dict(self) -> dict:
        """Everything a recorder needs to reproduce the CPG's output at this instant."""
        u, v = self.network.uv()
        return {"t_s": self.network.t_s, "u": u, "v": v, "duty": self.network.duty,
                "rate_cpm": float(self._rate_cpm),
                "hip_scale": (np.ones(6) if self._hip_scale is None
                              else np.asarray(self._hip_scale, dtype=float).copy()),
                "phase_diffs_rad": self.network.phase_diffs_rad}

    def to_config(self) -> dict:
        """All parameters, for artifact metadata (plain JSON/YAML types)."""
        return {"gait": self.network.gait.to_dict(), "params": self.params.to_dict(),
                "mapping": self.mapping.to_dict(), "cpg_dt_s": self.cpg_dt_s,
                "joint_order": list(JOINT_NAMES),
                "integrator": "rk4, gait-phase frame, diffusive coupling (hexpipe.cpg.network)"}
