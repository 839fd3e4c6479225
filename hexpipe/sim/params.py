"""The physical parameter set: one typed, validated value the sim robot is built with.

`hexpipe randomize` writes these, the env draws one per episode (`sample_params`), and
`hexpipe run --backend sim --params FILE` / `hexpipe compare --params FILE` load one as "the
real robot". Every field has its range; a file with a typo, a wrong type or an out-of-range
value is refused with one line (`load_params`). Numpy only (no mujoco).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from hexpipe.config import bounded, from_dict, to_dict
from hexpipe.errors import HexpipeError

Floats18 = tuple[(float,) * 18]  # one value per joint, JOINT_NAMES order


@dataclass(frozen=True)
class PhysicalParams:
    """One robot + world. Defaults are the nominal model (nothing changed)."""

    friction: float | None = bounded(None, gt=0, le=10)  # ground/foot sliding friction (None: model's)
    torso_mass_scale: float = bounded(1.0, gt=0, le=10)  # torso mass and inertia x
    torso_com_offset_m: tuple[float, float] = bounded((0.0, 0.0), ge=-0.1, le=0.1)  # CoM x, y
    link_mass_scale: Floats18 = bounded((1.0,) * 18, gt=0, le=10)  # per leg link mass x
    damping_scale: float = bounded(1.0, ge=0, le=100)  # joint damping x
    frictionloss_scale: float = bounded(1.0, ge=0, le=100)  # joint dry friction x
    kp_scale: Floats18 = bounded((1.0,) * 18, gt=0, le=10)  # servo kp x, per joint
    # Per joint kind (hip, knee, ankle), on top of the scalars above (hexpipe calibrate fits these)
    kind_damping_scale: tuple[float, float, float] = bounded((1.0, 1.0, 1.0), ge=0, le=100)
    kind_armature_scale: tuple[float, float, float] = bounded((1.0, 1.0, 1.0), ge=0, le=100)
    kind_frictionloss_scale: tuple[float, float, float] = bounded((1.0, 1.0, 1.0), ge=0, le=100)
    torque_scale: float = bounded(1.0, gt=0, le=10)  # servo force range x
    obs_latency_steps: int = bounded(0, ge=0, le=10)  # sensor frames delayed [policy periods]
    action_latency_steps: int = bounded(0, ge=0, le=10)  # commands delayed [policy periods]
    sensor_noise_scale: float = bounded(1.0, ge=0, le=10)  # every noise std x
    gyro_bias_radps: tuple[float, float, float] = bounded((0.0, 0.0, 0.0), ge=-1, le=1)
    push_interval_s: float | None = bounded(None, gt=0, le=3600)  # None: no pushes
    push_force_n: float = bounded(0.0, ge=0, le=200)  # |F| ~ U(0, push_force_n)
    push_duration_s: float = bounded(0.0, ge=0, le=10)
    terrain_seed: int | None = bounded(None, ge=0)  # None: the env's / run's terrain seed

    def to_dict(self) -> dict:
        d = to_dict(self)
        return d

    @classmethod
    def from_dict(cls, data: dict | None, where: str = "parameter set") -> PhysicalParams:
        return from_dict(cls, data, where)


def as_params(value: PhysicalParams | dict | None, where: str = "parameter set") -> PhysicalParams:
    """A PhysicalParams from itself, a dict (validated) or None (nominal)."""
    if value is None:
        return PhysicalParams()
    if isinstance(value, PhysicalParams):
        return value
    return PhysicalParams.from_dict(value, where)


def load_params(path: str | Path) -> PhysicalParams:
    """A physical parameter set from YAML or JSON (a bare mapping, or a `hexpipe randomize`
    set file `{name, seed, index, params}`), validated."""
    p = Path(path)
    if not p.is_file():
        raise HexpipeError(f"parameter file '{p}' does not exist; write one with "
                           "`hexpipe randomize` or pass an existing --params FILE")
    text = p.read_text()
    try:
        if p.suffix == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except Exception as exc:  # noqa: BLE001 - any parse error is the user's file
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise HexpipeError(f"cannot parse parameter file '{p}': {first}; fix the file") from None
    if isinstance(data, dict) and isinstance(data.get("params"), dict):
        data = data["params"]
    if not isinstance(data, dict):
        raise HexpipeError(f"parameter file '{p}' must hold a mapping of parameter: value")
    return PhysicalParams.from_dict(data, f"parameter file '{p}'")
