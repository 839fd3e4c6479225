"""Terrain height at (x, y) from a built terrain directory (terrain.yaml + heightfield.png).

Interpolates exactly like MuJoCo's heightfield: every grid cell is split into two triangles by
the diagonal from its (x0, y0) corner to its (x1, y1) corner, and the levels are normalized in
float32 as MuJoCo does, so `height_at` matches a vertical `mj_ray` onto the terrain geom.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexpipe.errors import HexpipeError
from hexpipe.terrain.heightfield import dequantize

TERRAIN_YAML = "terrain.yaml"


@dataclass(frozen=True)
class HeightMap:
    """Heights on a regular grid (MuJoCo row order: row 0 at y = y0_m) in world metres."""

    heights_m: np.ndarray | None  # (nrow, ncol); None for an infinite flat plane at z = 0
    x0_m: float = 0.0
    y0_m: float = 0.0
    dx_m: float = 1.0
    dy_m: float = 1.0

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid; infinite for a plane."""
        if self.heights_m is None:
            return (-np.inf, np.inf, -np.inf, np.inf)
        nrow, ncol = self.heights_m.shape
        return (self.x0_m, self.x0_m + (ncol - 1) * self.dx_m,
                self.y0_m, self.y0_m + (nrow - 1) * self.dy_m)

    def height_at(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray | float:
        """Surface height [m] at world (x, y); NaN outside the heightfield."""
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        if self.heights_m is None:
            out = np.zeros(np.broadcast(x, y).shape)
            return float(out) if out.ndim == 0 else out
        h = self.heights_m
        nrow, ncol = h.shape
        u = (x - self.x0_m) / self.dx_m
        v = (y - self.y0_m) / self.dy_m
        inside = (u >= 0) & (u <= ncol - 1) & (v >= 0) & (v <= nrow - 1)
        j = np.clip(np.floor(u).astype(int), 0, ncol - 2)
        i = np.clip(np.floor(v).astype(int), 0, nrow - 2)
        fx = np.clip(u - j, 0.0, 1.0)
        fy = np.clip(v - i, 0.0, 1.0)
        h00, h10 = h[i, j], h[i, j + 1]
        h01, h11 = h[i + 1, j], h[i + 1, j + 1]
        lower = h00 + fx * (h10 - h00) + fy * (h11 - h10)  # triangle below the diagonal
        upper = h00 + fy * (h01 - h00) + fx * (h11 - h01)  # triangle above it
        out = np.where(fx >= fy, lower, upper)
        out = np.where(inside, out, np.nan)
        return float(out) if out.ndim == 0 else out


def load_height_map(terrain_dir: str | Path) -> HeightMap:
    """Read a built terrain directory's heights (as MuJoCo sees them)."""
    import yaml
    from PIL import Image

    terrain_dir = Path(terrain_dir)
    meta_path = terrain_dir / TERRAIN_YAML
    try:
        meta = yaml.safe_load(meta_path.read_text())
    except OSError as exc:
        raise HexpipeError(f"cannot read {meta_path}: {exc.strerror}; build the terrain first "
                           "with `hexpipe build-terrain`") from None
    hf = meta["derived"]["heightfield"]
    if hf is None:
        return HeightMap(heights_m=None)
    pieces = meta["derived"].get("pieces") or []
    if pieces and all(str(pc["file"]).endswith(".bin") for pc in pieces):
        return _course_pieces(terrain_dir, hf, pieces)  # a course: exact float pieces
    image = np.asarray(Image.open(terrain_dir / hf["file"]))
    levels = np.flipud(image)  # the PNG's first row is +Y; MuJoCo's row 0 is -Y
    heights = dequantize(levels, hf["z_range_m"], hf["geom_pos_m"][2])
    return HeightMap(heights_m=heights, x0_m=hf["x0_m"], y0_m=hf["y0_m"], dx_m=hf["dx_m"],
                     dy_m=hf["dy_m"])


@dataclass(frozen=True)
class PiecewiseHeightMap(HeightMap):
    """A course: one HeightMap per heightfield piece (each on its own segment's grid), found by
    x; `heights_m` is the whole course resampled on the finest grid (for plots)."""

    pieces: tuple = ()  # ((x_from_m, x_to_m, HeightMap), ...) along +x

    def height_at(self, x_m, y_m):
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        x, y = np.broadcast_arrays(x, y)
        out = np.full(x.shape, np.nan)
        for k, (lo, hi, hm) in enumerate(self.pieces):
            last = k == len(self.pieces) - 1
            sel = (x >= lo) & ((x <= hi) if last else (x < hi))
            if sel.any():
                out[sel] = hm.height_at(x[sel], y[sel])
        return float(out) if out.ndim == 0 else out


def piecewise_height_map(parts: list[tuple[float, float, np.ndarray]], y0_m: float,
                         width_m: float, fine: tuple[float, float, int]) -> PiecewiseHeightMap:
    """`parts`: (x_from_m, x_to_m, heights (nrow, ncol) as MuJoCo sees them) per piece;
    `fine`: (x0_m, dx_m, ncol) of the grid `heights_m` is resampled on."""
    pieces = []
    for lo, hi, h in parts:
        nrow, ncol = h.shape
        pieces.append((float(lo), float(hi), HeightMap(h, x0_m=lo, y0_m=y0_m,
                                                       dx_m=(hi - lo) / (ncol - 1),
                                                       dy_m=width_m / (nrow - 1))))
    x0, dx, ncol = fine
    nrow = int(round(width_m / dx)) + 1
    xs = x0 + np.arange(ncol) * dx
    ys = y0_m + np.arange(nrow) * (width_m / (nrow - 1))
    out = PiecewiseHeightMap(None, x0_m=x0, y0_m=y0_m, dx_m=dx, dy_m=width_m / (nrow - 1),
                             pieces=tuple(pieces))
    xx, yy = np.meshgrid(xs, ys)
    return PiecewiseHeightMap(np.asarray(out.height_at(xx, yy)), x0_m=x0, y0_m=y0_m, dx_m=dx,
                              dy_m=width_m / (nrow - 1), pieces=tuple(pieces))


def _course_pieces(terrain_dir: Path, hf: dict, pieces: list[dict]) -> HeightMap:
    """A course's heights as MuJoCo sees them, from its float32 piece files (each on its own
    segment's grid; neighbours share their edge column's x)."""
    from hexpipe.terrain.course import hfield_bin_scale, read_hfield_bin

    parts = []
    for pc in pieces:
        part = read_hfield_bin(terrain_dir / pc["file"])
        pos_z, size_z, unit = hfield_bin_scale(part)
        parts.append((pc["x_from_m"], pc["x_to_m"], pos_z + unit.astype(np.float64) * size_z))
    width = hf["dy_m"] * (hf["nrow"] - 1)
    return piecewise_height_map(parts, hf["y0_m"], width, (hf["x0_m"], hf["dx_m"], hf["ncol"]))


def terrain_height(terrain_dir: str | Path, x_m, y_m):
    """Convenience: `load_height_map(terrain_dir).height_at(x_m, y_m)`."""
    return load_height_map(terrain_dir).height_at(x_m, y_m)
