"""Terrain parameters with units: dataclasses <-> the `params` section of terrain.yaml.

Every number that shapes a terrain lives here; `default_params(name)` gives the four terrains'
defaults. Amplitudes are given at difficulty 1; `difficulty` multiplies every roughness amplitude
(noise layers, stone heights) and the vegetation drag, so a curriculum can go from 0 (flat, no
drag) upwards. Units are in the field names and, for the YAML reader, in `unit` metadata.

Frame: +X forward, +Y left, +Z up. The robot spawns at the world origin, which lies
`origin_from_back_m` ahead of the terrain's back edge and on its centre line; the spawn pad
around it is flat with its surface at z = 0 exactly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from hexpipe.errors import HexpipeError
from hexpipe.terrain.names import FLAT, LOW_GRASS, ROCKY, TALL_GRASS, resolve_name

# Keep heightfields small enough that stepping and generation stay fast.
MAX_GRID_CELLS = 1_000_000
MIN_PAD_RADIUS_M = 0.35
MAX_DIFFICULTY = 10.0  # the CLI's --difficulty range (hexpipe.options)
# Default terrain size [m] (length along +X, width): a 60 s walk at 0.13 m/s (7.8 m) stays on it.
DEFAULT_SIZE_M: tuple[float, float] = (10.0, 5.0)


def _f(default: Any, unit: str, doc: str) -> Any:
    """A dataclass field with its unit and a one-line meaning (used for terrain.yaml `units`)."""
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda: default, metadata={"unit": unit, "doc": doc})
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class NoiseLayer:
    """A Gaussian random field: bumps of about `corr_length_m` with height std `std_m`."""

    std_m: float = _f(0.01, "m", "height standard deviation at difficulty 1")
    corr_length_m: float = _f(0.5, "m", "std of the Gaussian smoothing kernel (bump size)")


@dataclass(frozen=True)
class Stones:
    """Ellipsoidal stones lying on the ground (combined by maximum, so piles do not stack)."""

    density_per_m2: float = _f(0.0, "1/m^2", "stones per square metre of terrain")
    radius_min_m: float = _f(0.04, "m", "smallest stone semi-axis")
    radius_max_m: float = _f(0.12, "m", "largest stone semi-axis")
    height_min_m: float = _f(0.02, "m", "lowest stone height at difficulty 1")
    height_max_m: float = _f(0.06, "m", "highest stone height at difficulty 1")


@dataclass(frozen=True)
class Ground:
    """Contact of the terrain surface. The terrain geom has priority 2, so these values (not the
    robot's foot defaults) define the contact: the terrain is what we randomize and vary."""

    friction: float = _f(1.0, "-", "sliding friction coefficient")
    torsional_friction: float = _f(0.02, "m", "torsional friction (MuJoCo friction[1])")
    rolling_friction: float = _f(0.001, "m", "rolling friction (MuJoCo friction[2])")
    solref_timeconst_s: float = _f(0.01, "s", "contact time constant; larger = softer ground")
    solref_dampratio: float = _f(1.0, "-", "contact damping ratio")
    solimp: tuple[float, float, float] = _f((0.95, 0.99, 0.001), "-, -, m",
                                             "MuJoCo solimp (dmin, dmax, width)")


@dataclass(frozen=True)
class Stalks:
    """Visual-only vegetation: tapered blades in geom group 3 (hidden by default in the viewer,
    never colliding). They cost nothing to simulate: all blades are one mesh geom."""

    density_per_m2: float = _f(0.0, "1/m^2", "stalks per square metre (0 = none)")
    height_min_m: float = _f(0.30, "m", "shortest stalk")
    height_max_m: float = _f(0.45, "m", "tallest stalk")
    blade_width_m: float = _f(0.02, "m", "blade width at the base")


@dataclass(frozen=True)
class TerrainParams:
    """Everything that defines one generated terrain (plus the seed)."""

    name: str = _f(FLAT, "-", "terrain name (flat, low-grass, rocky, tall-grass)")
    seed: int = _f(0, "-", "random seed; same seed -> byte-identical files")
    size_m: tuple[float, float] = _f(DEFAULT_SIZE_M, "m", "length along +X, width along Y")
    origin_from_back_m: float = _f(1.5, "m", "spawn point (world origin) ahead of the back edge")
    difficulty: float = _f(1.0, "-", "scales roughness amplitudes and drag (curriculum)")
    cell_m: float = _f(0.04, "m", "heightfield grid spacing (requested; exact one in derived)")
    pad_radius_m: float = _f(0.45, "m", "radius of the flat spawn pad at z = 0")
    pad_blend_m: float = _f(0.3, "m", "width of the smooth blend from pad to terrain")
    base_depth_m: float = _f(0.1, "m", "heightfield thickness below its lowest point")
    layers: tuple[NoiseLayer, ...] = _f((), "-", "noise layers summed into the ground shape")
    stones: Stones = field(default_factory=Stones, metadata={"unit": "-"})
    ground: Ground = field(default_factory=Ground, metadata={"unit": "-"})
    drag_pa_s: float = _f(0.0, "Pa*s",
                          "vegetation drag: viscosity of the medium (MuJoCo option viscosity); "
                          "force on a body ~ 3*pi*drag*d*v, d its equivalent size")
    stalks: Stalks = field(default_factory=Stalks, metadata={"unit": "-"})

    @property
    def length_m(self) -> float:
        return float(self.size_m[0])

    @property
    def width_m(self) -> float:
        return float(self.size_m[1])

    @property
    def uses_heightfield(self) -> bool:
        return self.name != FLAT

    @property
    def effective_drag_pa_s(self) -> float:
        return self.drag_pa_s * self.difficulty

    def validate(self) -> None:
        """Raise HexpipeError with a sentence on the first bad value."""
        _check_finite(self, "terrain")
        from hexpipe.config import check_bounds

        check_bounds(self.difficulty, {"ge": 0, "le": MAX_DIFFICULTY}, "difficulty")
        check_bounds(self.seed, {"ge": 0, "le": 2**32 - 1}, "seed")
        if self.length_m <= 0 or self.width_m <= 0:
            raise HexpipeError(f"terrain size must be positive, got {self.length_m:g}x"
                               f"{self.width_m:g} m; pass e.g. --size 8x4")
        if not 0 < self.origin_from_back_m < self.length_m:
            raise HexpipeError(f"origin_from_back_m={self.origin_from_back_m:g} must lie inside "
                               f"the terrain length {self.length_m:g} m")
        if self.difficulty < 0:
            raise HexpipeError(f"difficulty must be >= 0, got {self.difficulty:g}")
        if self.seed < 0:
            raise HexpipeError(f"seed must be >= 0, got {self.seed}")
        if self.cell_m <= 0:
            raise HexpipeError(f"cell_m must be positive, got {self.cell_m:g}")
        cells = (self.length_m / self.cell_m + 1) * (self.width_m / self.cell_m + 1)
        if self.uses_heightfield and cells > MAX_GRID_CELLS:
            raise HexpipeError(f"heightfield of {cells:.0f} cells is too large (max "
                               f"{MAX_GRID_CELLS}); use a smaller size or a larger cell_m")
        if self.pad_radius_m < MIN_PAD_RADIUS_M or self.pad_blend_m < 0:
            raise HexpipeError(f"spawn pad radius must be >= {MIN_PAD_RADIUS_M} m and blend >= 0")
        half_w = self.width_m / 2
        if min(half_w, self.origin_from_back_m, self.length_m - self.origin_from_back_m) \
                < self.pad_radius_m:
            raise HexpipeError(f"terrain {self.length_m:g}x{self.width_m:g} m is too small for "
                               f"the {self.pad_radius_m:g} m spawn pad; make it larger")
        if self.drag_pa_s < 0:
            raise HexpipeError(f"drag_pa_s must be >= 0, got {self.drag_pa_s:g}")
        if self.ground.friction <= 0 or self.ground.solref_timeconst_s <= 0:
            raise HexpipeError("ground friction and solref_timeconst_s must be positive")
        s = self.stones
        if s.density_per_m2 < 0 or not 0 < s.radius_min_m <= s.radius_max_m \
                or not 0 <= s.height_min_m <= s.height_max_m:
            raise HexpipeError("stones need density >= 0, 0 < radius_min <= radius_max and "
                               "0 <= height_min <= height_max")
        for layer in self.layers:
            if layer.std_m < 0 or layer.corr_length_m <= 0:
                raise HexpipeError("noise layers need std_m >= 0 and corr_length_m > 0")

    # ---- YAML round trip -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists, not tuples) for yaml.safe_dump."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TerrainParams:
        """Inverse of `to_dict`; unknown keys are an error (a typo must not pass silently)."""
        d = dict(data)
        _check_keys(cls, d)
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name not in d:
                continue
            v = d[f.name]
            try:
                kwargs[f.name] = _field_from_yaml(cls, f.name, v)
            except HexpipeError:
                raise
            except (TypeError, ValueError, KeyError, IndexError, AttributeError):
                raise HexpipeError(f"terrain parameter {f.name} = {v!r} is not valid; see the "
                                   "units table in terrain.yaml for its form") from None
        return cls(**kwargs)


def _field_from_yaml(cls: type, name: str, v: Any) -> Any:
    if name == "layers":
        if not isinstance(v, (list, tuple)):
            raise TypeError(name)
        return tuple(_sub_from_dict(NoiseLayer, x) for x in v)
    if name in ("stones", "ground", "stalks"):
        return _sub_from_dict(type(getattr(cls(), name)), v)
    if name == "size_m":
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise TypeError(name)
        return (_number(v[0], name), _number(v[1], name))
    if name == "name":
        if not isinstance(v, str):
            raise TypeError(name)
        return resolve_name(v)
    if name == "seed":
        if isinstance(v, bool) or not isinstance(v, int):
            raise TypeError(name)
        return int(v)
    return _number(v, name)


def _check_finite(obj: Any, where: str) -> None:
    """NaN / inf anywhere in the parameters (nested, tuples too) is one line naming it."""
    import math

    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            _check_finite(getattr(obj, f.name), f"{where}.{f.name}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_finite(v, f"{where}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise HexpipeError(f"{where} = {obj!r} is not a finite number; give a finite value")


def units_table() -> dict[str, str]:
    """Dotted parameter name -> unit, for the `units` section of terrain.yaml."""
    out: dict[str, str] = {}

    def walk(cls: type, prefix: str) -> None:
        for f in dataclasses.fields(cls):
            key = prefix + f.name
            if f.name == "layers":
                walk(NoiseLayer, key + "[].")
            elif f.name in ("stones", "ground", "stalks"):
                walk(type(getattr(TerrainParams(), f.name)), key + ".")
            else:
                out[key] = f.metadata.get("unit", "-")

    walk(TerrainParams, "")
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _check_keys(cls: type, data: dict[str, Any]) -> None:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise HexpipeError(f"unknown {cls.__name__} parameter(s) {', '.join(unknown)}; "
                           f"valid: {', '.join(sorted(names))}")


def _sub_from_dict(cls: type, data: dict[str, Any]) -> Any:
    if not isinstance(data, dict):
        raise TypeError(cls.__name__)
    _check_keys(cls, data)
    kwargs = {}
    for k, v in data.items():
        kwargs[k] = (tuple(_number(x, k) for x in v) if isinstance(v, (list, tuple))
                     else _number(v, k))
    return cls(**kwargs)


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise HexpipeError(f"terrain parameter {key} = {value!r} is not a number; give one")
    return float(value)


# ---- the four terrains ------------------------------------------------------------------------
# Drag calibration (JetHexa MJCF of hexpipe.robot, MuJoCo inertia-box model, measured): the whole
# robot translating at 0.1 m/s feels 0.84 N per Pa*s of drag; a knee swinging at 3 rad/s feels
# an extra 0.018 N*m per Pa*s. Resistance is linear in speed and vanishes at rest.
# Ground clearance of the JetHexa in its home pose is about 0.10 m (torso bottom at 0.103 m):
# rocky's stones (<= 0.06 m) plus gravel stay below it at difficulty 1.

def default_params(name: str, seed: int = 0, size_m: tuple[float, float] = DEFAULT_SIZE_M,
                   difficulty: float = 1.0) -> TerrainParams:
    """The default parameters of terrain `name` (any alias accepted)."""
    name = resolve_name(name)
    common = {"name": name, "seed": int(seed), "size_m": (float(size_m[0]), float(size_m[1])),
              "difficulty": float(difficulty)}
    if name == FLAT:
        return TerrainParams(**common)
    if name == LOW_GRASS:
        # Terrain 1: gentle undulation, soft turf (sinks ~5 mm), light vegetation drag.
        return TerrainParams(
            **common, cell_m=0.05,
            layers=(NoiseLayer(std_m=0.015, corr_length_m=0.6),
                    NoiseLayer(std_m=0.004, corr_length_m=0.12)),
            ground=Ground(friction=0.9, solref_timeconst_s=0.03, solref_dampratio=1.0,
                          solimp=(0.9, 0.97, 0.01)),
            drag_pa_s=0.3,  # ~0.25 N on the robot at 0.1 m/s (1% of its weight)
            stalks=Stalks(density_per_m2=30.0, height_min_m=0.05, height_max_m=0.12,
                          blade_width_m=0.012))
    if name == ROCKY:
        # Terrain 2: large ups and downs, mid-size bumps, stones and gravel on hard ground.
        return TerrainParams(
            **common, cell_m=0.025,
            layers=(NoiseLayer(std_m=0.04, corr_length_m=0.7),
                    NoiseLayer(std_m=0.008, corr_length_m=0.12),
                    NoiseLayer(std_m=0.002, corr_length_m=0.02)),
            stones=Stones(density_per_m2=3.0, radius_min_m=0.04, radius_max_m=0.12,
                          height_min_m=0.02, height_max_m=0.06),
            ground=Ground(friction=0.8, solref_timeconst_s=0.01, solref_dampratio=1.0,
                          solimp=(0.95, 0.99, 0.001)))
    if name == TALL_GRASS:
        # Terrain 3: vegetation taller than the robot (0.24 m) -> viscous drag on every body,
        # over mildly uneven, soft ground.
        return TerrainParams(
            **common, cell_m=0.05,
            layers=(NoiseLayer(std_m=0.01, corr_length_m=0.6),
                    NoiseLayer(std_m=0.003, corr_length_m=0.12)),
            ground=Ground(friction=0.8, solref_timeconst_s=0.03, solref_dampratio=1.0,
                          solimp=(0.9, 0.97, 0.01)),
            drag_pa_s=3.0,  # ~2.5 N on the robot at 0.1 m/s (10% of its weight)
            stalks=Stalks(density_per_m2=40.0, height_min_m=0.30, height_max_m=0.50,
                          blade_width_m=0.02))
    raise AssertionError(name)  # pragma: no cover - resolve_name guarantees one of the above
