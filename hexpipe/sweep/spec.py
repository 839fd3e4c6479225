"""The sweep file (`hexpipe sweep --config sweep.yaml`): typed, validated before anything runs.

    base: {algo: sac, controller: cpg, steps: 40000}      # any `hexpipe train` config key
    grid: {terrain: [low-grass, rocky], seed: [0, 1, 2]}  # cartesian product
    search:                                               # optional, sampled by Optuna
      sac.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
      env.reward.lambda_theta: {uniform: [1.0, 5.0]}
    num_samples: 1          # Optuna samples (each one runs every grid point)
    metric: eval/mean_reward
    mode: max
    scheduler: none         # or asha (stops weak trials at eval points)
    resources_per_trial: {cpu: 1}

Swept keys are dotted paths into the train config (`sac.learning_rate`, `env.reward.lambda_theta`).
Every value a trial can get is checked against the train config here, so a typo is a one-line
error before Ray starts and before anything is written.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from hexpipe.config import bounded, from_dict, merge
from hexpipe.errors import HexpipeError

# What every trial reports to Tune at each periodic evaluation (see hexpipe.sweep.trial), and the
# evaluations.csv column each metric comes from.
METRICS = {
    "eval/mean_reward": "eval_reward",
    "eval/forward_speed": "eval_forward_speed",
    "eval/speed_error": "eval_speed_error",
    "eval/falls": "eval_falls",
    "eval/success": "success",
    "env_steps": "env_steps",
    "wall_s": "wall_s",
}


@dataclass(frozen=True)
class Resources:
    cpu: float = bounded(1.0, gt=0, le=1024)
    gpu: float = bounded(0.0, ge=0, le=64)


@dataclass(frozen=True)
class Distribution:
    """Exactly one of these, e.g. `{loguniform: [1e-4, 1e-3]}` or `{choice: [64, 128]}`."""

    loguniform: tuple[float, float] | None = None
    uniform: tuple[float, float] | None = None
    randint: tuple[int, int] | None = None  # low inclusive, high exclusive (Tune's convention)
    choice: list | None = None

    def __post_init__(self) -> None:
        given = [k for k in ("loguniform", "uniform", "randint", "choice")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise HexpipeError("give exactly one of loguniform, uniform, randint, choice; got "
                               f"{given or 'none'}")
        kind = given[0]
        value = getattr(self, kind)
        if kind == "choice":
            if not value:
                raise HexpipeError("choice needs at least one value")
            return
        low, high = value
        if not low < high:
            raise HexpipeError(f"{kind} needs low < high, got [{low}, {high}]")
        if kind == "loguniform" and low <= 0:
            raise HexpipeError(f"loguniform needs low > 0, got {low}")

    @property
    def kind(self) -> str:
        return next(k for k in ("loguniform", "uniform", "randint", "choice")
                    if getattr(self, k) is not None)

    def probe_values(self) -> list:
        """Values that stand for the whole range when checking them against the train config."""
        value = getattr(self, self.kind)
        if self.kind == "choice":
            return list(value)
        if self.kind == "randint":
            return [value[0], value[1] - 1]
        return [value[0], value[1]]

    def to_tune(self):
        from ray import tune

        value = getattr(self, self.kind)
        if self.kind == "choice":
            return tune.choice(list(value))
        return getattr(tune, self.kind)(value[0], value[1])


@dataclass(frozen=True)
class SweepConfig:
    base: dict = field(default_factory=dict)
    grid: dict | None = None  # key -> list of values
    search: dict | None = None  # key -> Distribution (load_sweep builds them from mappings)
    num_samples: int = bounded(1, ge=1, le=100_000)
    metric: str = "eval/mean_reward"
    mode: Literal["max", "min"] = "max"
    scheduler: Literal["none", "asha"] = "none"
    resources_per_trial: Resources = field(default_factory=Resources)
    max_concurrent: int | None = bounded(None, ge=1, le=100_000)  # default: what the CPUs allow
    search_seed: int = 0  # Optuna's sampler seed

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise HexpipeError(f"metric {self.metric!r} is not reported by any trial; trials "
                               f"report: {', '.join(METRICS)}")
        if self.grid is not None:
            if not self.grid:
                raise HexpipeError("grid is empty; give at least one key with a list of values "
                                   "(or leave grid out)")
            for key, values in self.grid.items():
                if not isinstance(values, list):
                    raise HexpipeError(f"grid.{key} = {values!r} is not a list; write "
                                       f"{key}: [{values!r}] for one value")
                if not values:
                    raise HexpipeError(f"grid.{key} is an empty list; give at least one value")
        if self.search is not None and not self.search:
            raise HexpipeError("search is empty; give at least one key (or leave search out)")
        if not self.grid and not self.search:
            raise HexpipeError("nothing to sweep: give a grid, a search space, or both")
        overlap = sorted(set(self.grid or {}) & set(self.search or {}))
        if overlap:
            raise HexpipeError(f"{overlap} appear in both grid and search; put each key in one")
        if self.num_samples > 1 and not self.search:
            raise HexpipeError("num_samples > 1 needs a search space (the grid alone gives the "
                               "same trials again); add seeds to the grid instead")

    # ---- trials ----------------------------------------------------------------------------
    @property
    def swept_keys(self) -> list[str]:
        return [*(self.grid or {}), *(self.search or {})]

    def grid_points(self) -> list[dict]:
        grid = self.grid or {}
        return [dict(zip(grid, values)) for values in itertools.product(*grid.values())]

    @property
    def n_trials(self) -> int:
        return len(self.grid_points()) * (self.num_samples if self.search else 1)


def dotted_to_nested(flat: dict) -> dict:
    """{'sac.learning_rate': 1e-4, 'seed': 0} -> {'sac': {'learning_rate': 1e-4}, 'seed': 0}."""
    out: dict = {}
    for key, value in flat.items():
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise HexpipeError(f"swept key {key!r} goes below a non-mapping value")
        node[leaf] = value
    return out


def trial_train_config(spec: SweepConfig, params: dict):
    """The resolved TrainConfig of one trial: base + its swept values."""
    from hexpipe.learn.trainer import resolve_train_config

    return resolve_train_config({}, merge(spec.base, dotted_to_nested(params)))


def _check(spec: SweepConfig, params: dict, where: str) -> None:
    try:
        cfg = trial_train_config(spec, params)
    except HexpipeError as exc:
        raise HexpipeError(f"{where}: {exc}") from None
    if cfg.steps < cfg.eval_every:
        raise HexpipeError(f"{where}: steps ({cfg.steps}) < eval_every ({cfg.eval_every}), so no "
                           f"trial would ever report {spec.metric}; lower eval_every in base")


def load_sweep(data: dict, where: str = "sweep file") -> SweepConfig:
    """Validate a sweep file's data: its own keys, then every swept value against `hexpipe train`."""
    spec = from_dict(SweepConfig, data, where)
    if spec.search:
        spec = replace(spec, search={
            str(key): dist if isinstance(dist, Distribution)
            else from_dict(Distribution, dist, f"{where}.search.{key}")
            for key, dist in spec.search.items()})
    _check(spec, {}, f"{where} base")
    first = spec.grid_points()[0]
    for key, values in (spec.grid or {}).items():
        for value in values:
            _check(spec, {**first, key: value}, f"{where} grid.{key} = {value!r}")
    for key, dist in (spec.search or {}).items():
        for value in dist.probe_values():
            _check(spec, {**first, key: value}, f"{where} search.{key} = {value!r}")
    return spec


def describe(params: dict[str, Any], keys: list[str]) -> str:
    """A short label of a setting: 'terrain=rocky sac.learning_rate=0.0003'."""
    parts = []
    for key in keys:
        value = params.get(key)
        parts.append(f"{key}={value:.4g}" if isinstance(value, float) else f"{key}={value}")
    return " ".join(parts) or "base"
