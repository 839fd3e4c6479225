"""Heightfield generation (numpy only): noise layers + stones, a flat spawn pad, 8-bit levels.

Array layout follows MuJoCo's `hfield_data`: row i is y = -W/2 + i*dy (row 0 at the right/-Y
edge), column j is x = x_back + j*dx. The PNG that MuJoCo reads is this array flipped upside
down (MuJoCo puts the image's first row at +Y), so the image looks like a map: +X right, +Y up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexpipe.terrain.config import NoiseLayer, Stones, TerrainParams

LEVELS = 255  # 8-bit PNG: MuJoCo reads it as level / 255 (normalized over the image's range)


@dataclass(frozen=True)
class Grid:
    """The heightfield grid in world coordinates."""

    nrow: int  # along Y
    ncol: int  # along X
    x_back_m: float  # x of column 0
    length_m: float
    width_m: float

    @property
    def dx_m(self) -> float:
        return self.length_m / (self.ncol - 1)

    @property
    def dy_m(self) -> float:
        return self.width_m / (self.nrow - 1)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """x of each column, y of each row [m]."""
        x = self.x_back_m + np.arange(self.ncol) * self.dx_m
        y = -self.width_m / 2 + np.arange(self.nrow) * self.dy_m
        return x, y


@dataclass(frozen=True)
class Quantized:
    """Heights as 8-bit levels plus the affine map back to metres: z = z_offset + level/255*z_range.

    `z_offset` puts the pad's level exactly at z = 0 with MuJoCo's float32 arithmetic.
    """

    levels: np.ndarray  # (nrow, ncol) uint8, MuJoCo row order
    z_range_m: float  # MuJoCo hfield size[2]
    z_offset_m: float  # geom pos z
    pad_level: int


def make_grid(p: TerrainParams) -> Grid:
    ncol = max(2, round(p.length_m / p.cell_m)) + 1
    nrow = max(2, round(p.width_m / p.cell_m)) + 1
    return Grid(nrow=nrow, ncol=ncol, x_back_m=-p.origin_from_back_m, length_m=p.length_m,
                width_m=p.width_m)


def gaussian_field(shape: tuple[int, int], spacing_m: tuple[float, float], corr_length_m: float,
                   rng: np.random.Generator) -> np.ndarray:
    """Unit-std Gaussian random field: white noise smoothed by a Gaussian kernel of std
    `corr_length_m`, done in Fourier space (periodic, O(N log N): fast for large kernels)."""
    noise = rng.standard_normal(shape)
    fy = np.fft.fftfreq(shape[0], d=spacing_m[0])
    fx = np.fft.rfftfreq(shape[1], d=spacing_m[1])
    f2 = fy[:, None] ** 2 + fx[None, :] ** 2
    kernel = np.exp(-2.0 * np.pi**2 * corr_length_m**2 * f2)
    field = np.fft.irfft2(np.fft.rfft2(noise) * kernel, s=shape)
    field -= field.mean()
    std = field.std()
    return field / std if std > 0 else field


def stones_field(grid: Grid, stones: Stones, height_scale: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Height of ellipsoidal stones (caps of ellipsoids), combined by maximum [m]."""
    out = np.zeros((grid.nrow, grid.ncol))
    count = round(stones.density_per_m2 * grid.length_m * grid.width_m)
    if count == 0 or height_scale == 0:
        return out
    x, y = grid.axes()
    cx = rng.uniform(x[0], x[-1], count)
    cy = rng.uniform(y[0], y[-1], count)
    a = rng.uniform(stones.radius_min_m, stones.radius_max_m, count)
    b = rng.uniform(stones.radius_min_m, stones.radius_max_m, count)
    theta = rng.uniform(0.0, np.pi, count)
    h = rng.uniform(stones.height_min_m, stones.height_max_m, count) * height_scale
    for k in range(count):
        r = max(a[k], b[k])
        j0, j1 = np.searchsorted(x, [cx[k] - r, cx[k] + r])
        i0, i1 = np.searchsorted(y, [cy[k] - r, cy[k] + r])
        if j1 <= j0 or i1 <= i0:
            continue
        dx = x[j0:j1][None, :] - cx[k]
        dy = y[i0:i1][:, None] - cy[k]
        c, s = np.cos(theta[k]), np.sin(theta[k])
        u, v = c * dx + s * dy, -s * dx + c * dy
        q = (u / a[k]) ** 2 + (v / b[k]) ** 2
        cap = h[k] * np.sqrt(np.clip(1.0 - q, 0.0, None))
        np.maximum(out[i0:i1, j0:j1], cap, out=out[i0:i1, j0:j1])
    return out


def pad_weight(grid: Grid, pad_radius_m: float, pad_blend_m: float) -> np.ndarray:
    """0 inside the spawn pad, smoothstep up to 1 over the blend ring, 1 beyond."""
    x, y = grid.axes()
    r = np.hypot(x[None, :], y[:, None])
    if pad_blend_m <= 0:
        return (r > pad_radius_m).astype(float)
    t = np.clip((r - pad_radius_m) / pad_blend_m, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def generate_heights(p: TerrainParams) -> np.ndarray:
    """Terrain heights [m] on `make_grid(p)`, MuJoCo row order; exactly 0 on the spawn pad.

    Each component draws from its own child of SeedSequence(seed), so adding a stone does not
    reshuffle the noise layers.
    """
    grid = make_grid(p)
    return apply_pad(raw_heights(p, grid), grid, p.pad_radius_m, p.pad_blend_m)


def raw_heights(p: TerrainParams, grid: Grid) -> np.ndarray:
    """Noise layers + stones of `p` on `grid` [m], before the spawn pad flattens the origin."""
    children = np.random.SeedSequence(p.seed).spawn(len(p.layers) + 1)
    heights = np.zeros((grid.nrow, grid.ncol))
    spacing = (grid.dy_m, grid.dx_m)
    for layer, seq in zip(p.layers, children[:-1]):
        heights += _layer(grid, spacing, layer, p.difficulty, np.random.default_rng(seq))
    heights += stones_field(grid, p.stones, p.difficulty, np.random.default_rng(children[-1]))
    return heights


def apply_pad(heights: np.ndarray, grid: Grid, pad_radius_m: float,
              pad_blend_m: float) -> np.ndarray:
    """Flatten the spawn pad around the origin to z = 0 exactly (smooth blend around it)."""
    # Grow the pad by one cell diagonal so every cell that reaches inside pad_radius_m has all
    # four corners at exactly 0 (the surface between grid points is interpolated).
    diagonal = float(np.hypot(grid.dx_m, grid.dy_m))
    weight = pad_weight(grid, pad_radius_m + diagonal, pad_blend_m)
    return np.where(weight > 0.0, heights * weight, 0.0)


def _layer(grid: Grid, spacing: tuple[float, float], layer: NoiseLayer, difficulty: float,
           rng: np.random.Generator) -> np.ndarray:
    amplitude = layer.std_m * difficulty
    field = gaussian_field((grid.nrow, grid.ncol), spacing, layer.corr_length_m, rng)
    return amplitude * field


def quantize(heights_m: np.ndarray) -> Quantized:
    """8-bit levels spanning [min, max] of the heights (pad z = 0 included).

    MuJoCo normalizes the image to (level - min) / (max - min) in float32; with levels spanning
    0..255 that is float32(level) / 255, so the geom offset is chosen as -float32(pad)/255 * range
    and the pad surface comes out at z = 0 exactly.
    """
    z_min = min(float(heights_m.min()), 0.0)
    z_max = max(float(heights_m.max()), 0.0)
    z_range = z_max - z_min
    if z_range < 1e-6:  # flat (difficulty 0): MuJoCo reads a uniform image as all zeros
        return Quantized(levels=np.zeros(heights_m.shape, np.uint8), z_range_m=0.001,
                         z_offset_m=0.0, pad_level=0)
    levels = np.rint((heights_m - z_min) / z_range * LEVELS).astype(np.uint8)
    pad_level = int(np.rint(-z_min / z_range * LEVELS))
    unit = np.float32(pad_level) / np.float32(LEVELS)
    return Quantized(levels=levels, z_range_m=z_range, z_offset_m=-float(unit) * z_range,
                     pad_level=pad_level)


def dequantize(levels: np.ndarray, z_range_m: float, z_offset_m: float) -> np.ndarray:
    """Heights [m] exactly as MuJoCo sees them (float32 normalization of the image)."""
    lo, hi = int(levels.min()), int(levels.max())
    if hi == lo:
        unit = np.zeros(levels.shape, np.float32)
    else:
        unit = (levels.astype(np.float32) - np.float32(lo)) / np.float32(hi - lo)
    return z_offset_m + unit.astype(np.float64) * z_range_m


def max_rise_m(heights_m: np.ndarray, grid: Grid, window_m: float = 0.15) -> float:
    """Largest height above the lowest point within `window_m` (a step a foot must clear)."""
    from scipy.ndimage import minimum_filter

    size = (max(1, round(window_m / grid.dy_m)) | 1,
            max(1, round(window_m / grid.dx_m)) | 1)
    return float((heights_m - minimum_filter(heights_m, size=size, mode="nearest")).max())
