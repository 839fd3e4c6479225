"""A course: segments of the generated terrains one after another along +X, in one scene.

Layout (world frame, the robot spawns at the origin facing +X)::

    x_back=-back_m        0      L        2L              (n-1)L          nL   nL+tail_m
      |  segment 0  (spawn pad) |  seg 1  |  ...  | segment n-1             |
                                ^ boundary 1      ^ boundary n-1

Segment k nominally spans [k L, (k+1) L) with L = `segment_m`; the first also covers the ground
behind the spawn point and the last runs `tail_m` past its nominal end, so `begin_m` / `end_m` in
terrain.yaml are the segment's real extent. The ground-truth label at x is the segment whose
[begin, end) holds x (a boundary belongs to the segment ahead of it).

Transitions: over `transition_m` centred on each boundary the two terrains' heights blend with a
smoothstep, and the vegetation drag ramps linearly from one segment's value to the next. Ground
contact (friction, softness) changes at the boundary itself: each segment is its own heightfield
geom `terrain_<k>` carrying its terrain's contact parameters, all sharing one height grid (edge
columns shared, so the surface is continuous).

Vegetation drag on a course cannot be MuJoCo's global `option viscosity` (it would act
everywhere); the scene carries the drag profile along x in `<custom>` numeric fields
(`hexpipe_drag_x_m`, `hexpipe_drag_pa_s`) and `hexpipe.sim.drag.DragField` applies it per body
inside `SimRobot` (so the env, the `sim` backend and closed-loop replay all feel it). The labels
and boundaries travel in the model too (`hexpipe_terrain`, `hexpipe_course_labels`,
`hexpipe_course_boundaries_m`): `course_from_model(model)` reads them back, no files needed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexpipe.config import bounded
from hexpipe.errors import HexpipeError
from hexpipe.terrain.config import (
    MAX_GRID_CELLS,
    TerrainParams,
    default_params,
)
from hexpipe.terrain.names import LOW_GRASS, ROCKY, TALL_GRASS, resolve_name
from hexpipe.terrain.scene_xml import scene_tail

COURSE = "course"
DEFAULT_SEQUENCE: tuple[str, ...] = (LOW_GRASS, ROCKY, TALL_GRASS)
MAX_SEGMENTS = 20
# Half the JetHexa's footprint along x (front to hind feet, standing: ~0.36 m), so a robot
# whose torso is this far from a transition band has every foot on one segment's own ground.
BODY_HALF_M = 0.2
RENDER_PNG = "render.png"  # the course's MuJoCo render (only where offscreen GL works)
# Names of the <custom> fields a course scene carries (read back by course_from_model).
CUSTOM_TERRAIN = "hexpipe_terrain"
CUSTOM_LABELS = "hexpipe_course_labels"
CUSTOM_BOUNDS = "hexpipe_course_boundaries_m"
CUSTOM_DRAG_X = "hexpipe_drag_x_m"
CUSTOM_DRAG = "hexpipe_drag_pa_s"
CUSTOM_TRANSITION = "hexpipe_course_transition_m"


@dataclass(frozen=True)
class CourseConfig:
    """Everything that defines one course (terrain.yaml `course`, the CLI's options)."""

    sequence: tuple[str, ...] = DEFAULT_SEQUENCE  # terrain of each segment, in walking order
    segment_m: float = bounded(3.0, ge=0.5, le=50.0)  # nominal length of each segment [m]
    transition_m: float = bounded(0.5, ge=0.0, le=5.0)  # blend width centred on each boundary [m]
    seed: int = bounded(0, ge=0, le=2**32 - 1)
    width_m: float = bounded(4.0, ge=1.5, le=20.0)  # across the course (Y) [m]
    back_m: float = bounded(1.5, ge=1.0, le=10.0)  # ground behind the spawn point (segment 0) [m]
    tail_m: float = bounded(1.0, ge=0.0, le=10.0)  # the last segment runs this far past nL [m]
    difficulty: float = bounded(1.0, ge=0.0, le=10.0)  # scales every segment's roughness + drag

    def validate(self) -> CourseConfig:
        from hexpipe.config import validate

        validate(self, "course")
        if not self.sequence:
            raise HexpipeError("--sequence is empty; give terrain names separated by commas, "
                               "e.g. --sequence low-grass,rocky,tall-grass")
        if len(self.sequence) > MAX_SEGMENTS:
            raise HexpipeError(f"--sequence has {len(self.sequence)} segments; at most "
                               f"{MAX_SEGMENTS}")
        for name in self.sequence:
            if name == COURSE:
                raise HexpipeError("a course cannot contain a course; use the terrain names "
                                   "flat, low-grass, rocky, tall-grass")
        if self.transition_m > self.segment_m:
            raise HexpipeError(f"transition_m = {self.transition_m:g} m is longer than a segment "
                               f"({self.segment_m:g} m); use a shorter transition")
        length = self.back_m + len(self.sequence) * self.segment_m + self.tail_m
        cell = min(default_params(n).cell_m for n in self.sequence)
        cells = (length / cell + 1) * (self.width_m / cell + 1)
        if cells > MAX_GRID_CELLS:
            raise HexpipeError(f"the course's heightfield would have {cells:.0f} cells (max "
                               f"{MAX_GRID_CELLS}); use fewer or shorter segments or a narrower "
                               "course")
        return self


def make_course_config(sequence: str | tuple[str, ...] | list[str] | None = None,
                       segment_m: float | None = None, seed: int = 0,
                       **kwargs: Any) -> CourseConfig:
    """CourseConfig from CLI-style input: `sequence` as 'low-grass,rocky,tall-grass' (aliases
    terrain1..3 allowed); bad names, lengths or ranges are one line (HexpipeError)."""
    from hexpipe.config import from_dict

    data: dict[str, Any] = {"seed": seed, **{k: v for k, v in kwargs.items() if v is not None}}
    if sequence is not None:
        items = sequence.split(",") if isinstance(sequence, str) else list(sequence)
        items = [str(s).strip() for s in items]
        if any(not s for s in items):
            raise HexpipeError(f"--sequence {','.join(items)!r} has an empty entry; give terrain "
                               "names separated by commas, e.g. low-grass,rocky,tall-grass")
        data["sequence"] = [resolve_name(s) if s.lower() != COURSE else COURSE for s in items]
    if segment_m is not None:
        data["segment_m"] = segment_m
    return from_dict(CourseConfig, data, "course").validate()


def is_course(terrain: str) -> bool:
    """True for 'course' and the course specs 'course:SEQ' / 'course:SEQ:SEGMENT_M'."""
    t = str(terrain).strip().lower()
    return t == COURSE or t.startswith(COURSE + ":")


def parse_course_spec(terrain: str, seed: int = 0, difficulty: float = 1.0) -> CourseConfig:
    """'course' (the default course), 'course:rocky,low-grass' or 'course:rocky,low-grass:2'
    (sequence, segment length in metres) -> CourseConfig with `seed`."""
    parts = str(terrain).strip().split(":")
    if parts[0].lower() != COURSE or len(parts) > 3:
        raise HexpipeError(f"cannot read course {terrain!r}; write course, course:SEQUENCE or "
                           "course:SEQUENCE:SEGMENT_M (e.g. course:low-grass,rocky:3)")
    sequence = parts[1] if len(parts) > 1 and parts[1] else None
    segment_m = None
    if len(parts) == 3:
        try:
            segment_m = float(parts[2])
        except ValueError:
            raise HexpipeError(f"course segment length {parts[2]!r} is not a number (metres); "
                               "e.g. course:low-grass,rocky:3") from None
    return make_course_config(sequence, segment_m, seed=seed, difficulty=difficulty)


# ---- the layout: where each segment is, and what it is -----------------------------------------
@dataclass(frozen=True)
class CourseLayout:
    """Segments along x: labels, real extents, boundaries, drag profile (numpy only)."""

    labels: tuple[str, ...]
    begin_m: tuple[float, ...]
    end_m: tuple[float, ...]
    drag_pa_s: tuple[float, ...] = ()  # per segment (effective: difficulty applied)
    transition_m: float = 0.0
    drag_x_m: tuple[float, ...] = field(default=())  # the drag profile's knots (np.interp)
    drag_knots_pa_s: tuple[float, ...] = field(default=())

    @property
    def boundaries_m(self) -> np.ndarray:
        """x where segment k (k >= 1) begins."""
        return np.asarray(self.begin_m[1:], dtype=np.float64)

    @property
    def n(self) -> int:
        return len(self.labels)

    def segment_at(self, x_m: float | np.ndarray) -> int | np.ndarray:
        """Index of the segment at x (behind the course: 0; past its end: the last)."""
        idx = np.searchsorted(self.boundaries_m, x_m, side="right")
        return int(idx) if np.ndim(idx) == 0 else idx

    def label_at(self, x_m: float) -> str:
        return self.labels[self.segment_at(float(x_m))]

    def clear_of_transitions(self, x_m, body_half_m: float = BODY_HALF_M) -> np.ndarray:
        """True where the whole robot (torso x +- `body_half_m`) stands on one segment's own
        ground: outside every blended transition band (`transition_m` / 2 each side of a
        boundary). What "fully inside one terrain" means on a course."""
        x = np.asarray(x_m, dtype=np.float64)
        if not len(self.boundaries_m):
            return np.ones(x.shape, dtype=bool)
        gap = np.abs(x[..., None] - self.boundaries_m).min(axis=-1)
        return gap >= self.transition_m / 2 + body_half_m

    def drag_at(self, x_m: float | np.ndarray) -> float | np.ndarray:
        """Vegetation drag [Pa*s] at x (linear ramps over the transitions)."""
        if not self.drag_x_m:
            return np.zeros(np.shape(x_m)) if np.ndim(x_m) else 0.0
        return np.interp(x_m, self.drag_x_m, self.drag_knots_pa_s)

    def to_dict(self) -> dict[str, Any]:
        return {"segments": [{"index": k, "label": self.labels[k], "begin_m": self.begin_m[k],
                              "end_m": self.end_m[k], "drag_pa_s": self.drag_pa_s[k]}
                             for k in range(self.n)],
                "boundaries_m": [float(b) for b in self.boundaries_m],
                "transition_m": self.transition_m}


def layout(cfg: CourseConfig) -> CourseLayout:
    """Where each segment of `cfg` lies, and its drag profile."""
    n, seg = len(cfg.sequence), cfg.segment_m
    begin = [-cfg.back_m] + [k * seg for k in range(1, n)]
    end = [(k + 1) * seg for k in range(n - 1)] + [n * seg + cfg.tail_m]
    drag = [default_params(name).drag_pa_s * cfg.difficulty for name in cfg.sequence]
    return _with_profile(tuple(cfg.sequence), tuple(float(b) for b in begin),
                         tuple(float(e) for e in end), tuple(float(d) for d in drag),
                         cfg.transition_m)


def _with_profile(labels, begin, end, drag, transition_m) -> CourseLayout:
    half = max(transition_m, 1e-6) / 2  # a zero-width transition is a (very steep) ramp
    xs, ys = [begin[0]], [drag[0]]
    for k in range(1, len(labels)):
        xs += [begin[k] - half, begin[k] + half]
        ys += [drag[k - 1], drag[k]]
    xs.append(end[-1])
    ys.append(drag[-1])
    return CourseLayout(labels=labels, begin_m=begin, end_m=end, drag_pa_s=drag,
                        transition_m=float(transition_m), drag_x_m=tuple(float(x) for x in xs),
                        drag_knots_pa_s=tuple(float(y) for y in ys))


def course_from_model(model) -> CourseLayout | None:
    """The course a compiled MuJoCo model carries (its <custom> fields), or None."""
    labels = _custom_text(model, CUSTOM_LABELS)
    if labels is None:
        return None
    names = tuple(labels.split(","))
    bounds = _custom_numeric(model, CUSTOM_BOUNDS)
    xs = _custom_numeric(model, CUSTOM_DRAG_X)
    ys = _custom_numeric(model, CUSTOM_DRAG)
    if bounds is None or len(bounds) != len(names) + 1:
        raise HexpipeError("the scene's course fields are damaged (labels and boundaries "
                           "disagree); rebuild it with `hexpipe build-terrain course`")
    begin, end = tuple(float(b) for b in bounds[:-1]), tuple(float(b) for b in bounds[1:])
    transition = _custom_numeric(model, CUSTOM_TRANSITION)
    drag = tuple(float(np.interp((b + e) / 2, xs, ys)) if xs is not None else 0.0
                 for b, e in zip(begin, end))
    return CourseLayout(labels=names, begin_m=begin, end_m=end, drag_pa_s=drag,
                        transition_m=float(transition[0]) if transition is not None else 0.0,
                        drag_x_m=tuple(float(x) for x in xs) if xs is not None else (),
                        drag_knots_pa_s=tuple(float(y) for y in ys) if ys is not None else ())


def terrain_name_of(model) -> str | None:
    """The terrain name a hexpipe scene was built as ('course' for a course), or None."""
    return _custom_text(model, CUSTOM_TERRAIN)


def drag_profile_of(model) -> tuple[np.ndarray, np.ndarray] | None:
    """(x knots [m], drag [Pa*s]) of the scene's per-body vegetation drag, or None."""
    xs = _custom_numeric(model, CUSTOM_DRAG_X)
    ys = _custom_numeric(model, CUSTOM_DRAG)
    if xs is None or ys is None:
        return None
    if len(xs) != len(ys) or len(xs) < 1 or np.any(np.diff(xs) < 0):
        raise HexpipeError("the scene's drag profile is damaged; rebuild it with "
                           "`hexpipe build-terrain course`")
    return xs, ys


def _custom_text(model, name: str) -> str | None:
    import mujoco

    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, name)
    if i < 0:
        return None
    adr, size = int(model.text_adr[i]), int(model.text_size[i])
    raw = bytes(model.text_data[adr:adr + size])
    return raw.split(b"\0", 1)[0].decode()


def _custom_numeric(model, name: str) -> np.ndarray | None:
    import mujoco

    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        return None
    adr, size = int(model.numeric_adr[i]), int(model.numeric_size[i])
    return np.asarray(model.numeric_data[adr:adr + size], dtype=np.float64).copy()


# ---- heights -----------------------------------------------------------------------------------
def segment_params(cfg: CourseConfig) -> list[TerrainParams]:
    """Each segment's terrain parameters (its own seed drawn from the course seed)."""
    out = []
    for k, name in enumerate(cfg.sequence):
        seed = int(np.random.SeedSequence([cfg.seed, 1000 + k]).generate_state(1)[0])
        out.append(default_params(name, seed=seed, difficulty=cfg.difficulty))
    return out


def course_grid(cfg: CourseConfig):
    from hexpipe.terrain.heightfield import Grid

    cell = min(p.cell_m for p in segment_params(cfg))
    lay = layout(cfg)
    length = lay.end_m[-1] - lay.begin_m[0]
    ncol = max(2, round(length / cell)) + 1
    nrow = max(2, round(cfg.width_m / cell)) + 1
    return Grid(nrow=nrow, ncol=ncol, x_back_m=lay.begin_m[0], length_m=length,
                width_m=cfg.width_m)


def segment_weights(x: np.ndarray, lay: CourseLayout) -> np.ndarray:
    """(n, len(x)) smoothstep partition of unity: weight of each segment's heights at x."""
    t = lay.transition_m

    def ramp(b: float) -> np.ndarray:  # 0 before b - t/2, 1 after b + t/2
        if t <= 0:
            return (x >= b).astype(float)
        s = np.clip((x - b) / t + 0.5, 0.0, 1.0)
        return s * s * (3.0 - 2.0 * s)

    up = [np.ones_like(x)] + [ramp(b) for b in lay.boundaries_m] + [np.zeros_like(x)]
    return np.stack([up[k] - up[k + 1] for k in range(lay.n)])


def course_heights(cfg: CourseConfig) -> tuple[np.ndarray, Any, CourseLayout]:
    """Heights [m] on the course grid (MuJoCo row order), flat spawn pad at the origin."""
    from hexpipe.terrain.heightfield import apply_pad

    grid = course_grid(cfg)
    lay = layout(cfg)
    x, _ = grid.axes()
    weights = segment_weights(x, lay)
    heights = np.zeros((grid.nrow, grid.ncol))
    for k, p in enumerate(segment_params(cfg)):
        cols = np.nonzero(weights[k] > 0)[0]
        j0, j1 = int(cols[0]), int(cols[-1])
        if j1 - j0 < 2:
            j0, j1 = max(0, j0 - 1), min(grid.ncol - 1, j1 + 1)
        heights[:, j0:j1 + 1] += weights[k][None, j0:j1 + 1] * _segment_surface(p, grid, j0, j1)
    first = segment_params(cfg)[0]
    return apply_pad(heights, grid, first.pad_radius_m, first.pad_blend_m), grid, lay


def _segment_surface(p: TerrainParams, grid, j0: int, j1: int) -> np.ndarray:
    """Segment `p`'s raw heights on columns j0..j1 of the common course grid, as the surface
    its own terrain's grid makes: drawn on `p.cell_m` (e.g. 5 cm for the grasses; the course grid
    is the finest segment's, 2.5 cm) and sampled with MuJoCo's triangle interpolation, so the
    ground under the feet is the same surface as on the single terrain. (Drawn on the fine grid
    instead, a grass segment felt rougher: open-loop accelerometer std on tall grass 0.94 vs
    0.79 m/s^2 on the same course built on 5 cm.) When the cells do not nest (an integer ratio),
    the segment is drawn on the common grid."""
    from hexpipe.terrain.height import HeightMap
    from hexpipe.terrain.heightfield import Grid, raw_heights

    x, y = grid.axes()
    ratio = p.cell_m / grid.dx_m
    r = int(round(ratio))
    nrow_c = (grid.nrow - 1) / r + 1 if r else 0
    if r <= 1 or abs(ratio - r) > 1e-9 or abs(nrow_c - round(nrow_c)) > 1e-9:
        sub = Grid(nrow=grid.nrow, ncol=j1 - j0 + 1, x_back_m=float(x[j0]),
                   length_m=(j1 - j0) * grid.dx_m, width_m=grid.width_m)
        return raw_heights(p, sub)
    c0 = (j0 // r) * r  # coarse columns sit on every r-th fine column (the diagonals nest)
    c1 = -(-j1 // r) * r
    cell = r * grid.dx_m
    coarse = Grid(nrow=int(round(nrow_c)), ncol=(c1 - c0) // r + 1,
                  x_back_m=float(grid.x_back_m + c0 * grid.dx_m), length_m=(c1 - c0) * grid.dx_m,
                  width_m=grid.width_m)
    hm = HeightMap(raw_heights(p, coarse), x0_m=coarse.x_back_m, y0_m=-grid.width_m / 2,
                   dx_m=cell, dy_m=cell)
    xx, yy = np.meshgrid(x[j0:j1 + 1], y)
    return np.asarray(hm.height_at(xx, yy)).reshape(yy.shape)


# ---- files -------------------------------------------------------------------------------------
def build_course(cfg: CourseConfig, out_dir: str | Path, *, robot_xml: str | None = None,
                 preview: bool = False) -> Path:
    """Build the course into `out_dir` (staged, replaced in one step); returns scene.xml."""
    from hexpipe.terrain.builder import _staging_dir

    cfg.validate()
    if robot_xml is None:
        from hexpipe.robot.mjcf import robot_xml as make_robot_xml

        robot_xml = make_robot_xml()
    out_dir = Path(out_dir)
    with _staging_dir(out_dir) as tmp:
        _write_course(tmp, cfg, robot_xml, preview)
    return out_dir / "scene.xml"


def _slice_columns(grid, lay: CourseLayout) -> list[tuple[int, int]]:
    cuts = [0] + [int(round((b - grid.x_back_m) / grid.dx_m)) for b in lay.boundaries_m] \
        + [grid.ncol - 1]
    return [(cuts[k], cuts[k + 1]) for k in range(lay.n)]


def _write_course(tmp: Path, cfg: CourseConfig, robot_xml: str, preview: bool) -> None:
    from PIL import Image

    from hexpipe.terrain.builder import (
        HEIGHTFIELD_PNG,
        PREVIEW_PNG,
        ROBOT_XML,
        SCENE_XML,
        STALKS_STL,
    )
    from hexpipe.terrain.height import TERRAIN_YAML, piecewise_height_map
    from hexpipe.terrain.heightfield import LEVELS, max_rise_m, quantize
    from hexpipe.terrain.scene_xml import TERRAIN_GEOM, stalks_stl

    heights, grid, lay = course_heights(cfg)
    params = segment_params(cfg)
    quant = quantize(heights)
    levels = quant.levels
    Image.fromarray(np.flipud(levels)).save(tmp / HEIGHTFIELD_PNG, optimize=False)
    files: dict[str, Any] = {"scene": SCENE_XML, "robot": ROBOT_XML,
                             "heightfield": HEIGHTFIELD_PNG, "segments": []}
    parts = []
    pieces = []
    for k, (j0, j1) in enumerate(_slice_columns(grid, lay)):
        # Each piece in MuJoCo's float32 binary format, not 8-bit levels of the whole course
        # (one 8-bit range spanning the rocks stepped a grass segment in ~1 mm levels), and on
        # its own terrain's grid: MuJoCo's contacts on a 2.5 cm heightfield differ from a 5 cm
        # one even for the same surface (open-loop accelerometer std on tall grass: 0.91 on
        # 2.5 cm, 0.79 on 5 cm, the single terrain 0.84 m/s^2), so a grass segment on the rocks'
        # grid was not the grass the classifier and the policies know.
        r = _piece_step(params[k], grid, j0, j1)
        part = heights[::r, j0:j1 + 1:r].astype(np.float32)
        name = f"heightfield_{k}.bin"
        write_hfield_bin(tmp / name, part)
        files["segments"].append(name)
        pos_z, size_z, unit = hfield_bin_scale(part)
        parts.append((float(grid.x_back_m + j0 * grid.dx_m), float(grid.x_back_m + j1 * grid.dx_m),
                      pos_z + unit.astype(np.float64) * size_z))  # as MuJoCo sees it
        pieces.append({"geom": f"{TERRAIN_GEOM}_{k}", "file": name, "ncol": part.shape[1],
                       "nrow": part.shape[0], "cell_m": float(r * grid.dx_m),
                       "x_from_m": float(grid.x_back_m + j0 * grid.dx_m),
                       "x_to_m": float(grid.x_back_m + j1 * grid.dx_m),
                       "size": [(j1 - j0) * grid.dx_m / 2, cfg.width_m / 2, size_z,
                                params[k].base_depth_m],
                       "pos_z_m": pos_z})
    height_map = piecewise_height_map(parts, -cfg.width_m / 2, cfg.width_m,
                                      (grid.x_back_m, grid.dx_m, grid.ncol))
    seen = height_map.heights_m
    stl = _course_stalks(cfg, lay, params, height_map, stalks_stl)
    if stl is not None:
        (tmp / STALKS_STL).write_bytes(stl)
        files["stalks"] = STALKS_STL
    (tmp / ROBOT_XML).write_text(robot_xml)
    (tmp / SCENE_XML).write_text(course_scene_xml(cfg, lay, params, pieces,
                                                  files.get("stalks"), ROBOT_XML))
    method = "none"
    if preview:
        from hexpipe.terrain.course_preview import course_preview_png

        course_preview_png(height_map, lay, cfg, tmp / PREVIEW_PNG)
        files["preview"] = PREVIEW_PNG
        method = "course-map"
        from hexpipe.terrain.preview import try_render

        # A MuJoCo render of the whole course from behind-left, where offscreen GL works.
        view = (lay.end_m[-1] * 0.4, max(3.0, 0.75 * lay.end_m[-1]), -35.0, -28.0)
        if try_render(tmp / SCENE_XML, tmp / RENDER_PNG, camera_view=view):
            files["render"] = RENDER_PNG
    derived = {
        "heightfield": {
            "file": HEIGHTFIELD_PNG, "nrow": grid.nrow, "ncol": grid.ncol, "dx_m": grid.dx_m,
            "dy_m": grid.dy_m, "x0_m": grid.x_back_m, "y0_m": -cfg.width_m / 2,
            "geom_pos_m": [grid.x_back_m + grid.length_m / 2, 0.0, quant.z_offset_m],
            "z_range_m": quant.z_range_m, "pad_level": quant.pad_level,
            "level_step_m": quant.z_range_m / LEVELS,
            "note": "the whole course (for viewing and height lookups); MuJoCo loads one "
                    "heightfield_<k>.bin per segment (pieces: float32 heights, exact)",
        },
        "pieces": pieces,
        "z_min_m": float(seen.min()), "z_max_m": float(seen.max()),
        "max_rise_15cm_m": max_rise_m(seen, grid, 0.15),
        "forward_extent_m": lay.end_m[-1],
        "spawn_pad": {"center_m": [0.0, 0.0, 0.0], "radius_m": params[0].pad_radius_m},
        "terrain_geom": [p["geom"] for p in pieces],
        "drag_profile": {"x_m": list(lay.drag_x_m), "drag_pa_s": list(lay.drag_knots_pa_s)},
    }
    _write_course_yaml(tmp / TERRAIN_YAML, cfg, lay, params, derived, files, method)


def _piece_step(p: TerrainParams, grid, j0: int, j1: int) -> int:
    """Every how many columns/rows of the common grid segment `p`'s piece takes its points:
    its own terrain's cell (the common grid is the finest segment's), 1 where they do not nest."""
    r = int(round(p.cell_m / grid.dx_m))
    if (r <= 1 or abs(p.cell_m / grid.dx_m - r) > 1e-9 or j0 % r or j1 % r
            or (grid.nrow - 1) % r):
        return 1
    return r


def write_hfield_bin(path: Path, heights: np.ndarray) -> None:
    """MuJoCo's custom heightfield file: int32 nrow, int32 ncol, float32 data (row 0 at -Y)."""
    heights = np.ascontiguousarray(heights, dtype=np.float32)
    with open(path, "wb") as f:
        np.array(heights.shape, dtype=np.int32).tofile(f)
        heights.tofile(f)


def read_hfield_bin(path: Path) -> np.ndarray:
    raw = Path(path).read_bytes()
    nrow, ncol = (int(v) for v in np.frombuffer(raw[:8], dtype=np.int32))
    return np.frombuffer(raw[8:], dtype=np.float32).reshape(nrow, ncol)


def hfield_bin_scale(part: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(geom z, size z, unit heights) MuJoCo makes of float32 heights: it normalises the data
    to (h - min) / (max - min) in float32; the geom sits at min and spans max - min."""
    lo, hi = float(part.min()), float(part.max())
    if hi > lo:
        return lo, hi - lo, (part - np.float32(lo)) / np.float32(hi - lo)
    return lo, 0.001, np.zeros(part.shape, np.float32)


def _course_stalks(cfg, lay, params, height_map, stalks_stl) -> bytes | None:
    """One binary STL with every segment's visual stalks, each inside its own segment."""
    records, count = [], 0
    for k, p in enumerate(params):
        if p.stalks.density_per_m2 <= 0:
            continue
        piece = dataclasses.replace(p, size_m=(lay.end_m[k] - lay.begin_m[k], cfg.width_m),
                                    origin_from_back_m=-lay.begin_m[k])
        stl = stalks_stl(piece, height_map.height_at,
                         np.random.default_rng(np.random.SeedSequence([p.seed, 1])))
        if stl is None:
            continue
        n = int(np.frombuffer(stl[80:84], dtype="<u4")[0])
        records.append(stl[84:])
        count += n
    if not records:
        return None
    header = b"hexpipe visual stalks (course)".ljust(80, b" ")
    return header + np.uint32(count).astype("<u4").tobytes() + b"".join(records)


def course_scene_xml(cfg: CourseConfig, lay: CourseLayout, params: list[TerrainParams],
                     pieces: list[dict], stalks_file: str | None,
                     robot_file: str = "robot.xml") -> str:
    """The course's scene document (deterministic)."""
    from hexpipe.terrain.scene_xml import _LOOK, _g, add_stalks

    assets = [('    <texture type="skybox" builtin="gradient" rgb1="0.4 0.55 0.75" '
               'rgb2="0.05 0.05 0.1" width="256" height="256"/>')]
    world = [('    <light name="sun" pos="0 0 4" dir="0.3 0.2 -1" directional="true"'
              ' diffuse="0.7 0.7 0.7" castshadow="false"/>')]
    for k, (p, piece) in enumerate(zip(params, pieces)):
        rgb1, rgb2 = _LOOK[p.name]
        gr = p.ground
        length = piece["x_to_m"] - piece["x_from_m"]
        assets += [
            (f'    <texture type="2d" name="ground_{k}" builtin="checker" rgb1="{rgb1}" '
             f'rgb2="{rgb2}" width="256" height="256"/>'),
            (f'    <material name="ground_{k}" texture="ground_{k}" texrepeat="{length:g} '
             f'{cfg.width_m:g}" texuniform="false" reflectance="0.05"/>'),
            (f'    <hfield name="{piece["geom"]}" file="{piece["file"]}" '
             f'size="{" ".join(_g(v) for v in piece["size"])}"/>'),
        ]
        contact = (f'priority="2" friction="{_g(gr.friction)} {_g(gr.torsional_friction)} '
                   f'{_g(gr.rolling_friction)}" solref="{_g(gr.solref_timeconst_s)} '
                   f'{_g(gr.solref_dampratio)}" solimp="{" ".join(_g(v) for v in gr.solimp)}"')
        x_center = (piece["x_from_m"] + piece["x_to_m"]) / 2
        world.append(f'    <geom name="{piece["geom"]}" type="hfield" hfield="{piece["geom"]}" '
                     f'pos="{_g(x_center)} 0 {_g(piece["pos_z_m"])}" material="ground_{k}" '
                     f'contype="1" conaffinity="1" {contact}/>')
    if stalks_file is not None:
        add_stalks(assets, world, stalks_file)
    bounds = list(lay.begin_m) + [lay.end_m[-1]]
    custom = [
        "  <custom>",
        f'    <text name="{CUSTOM_TERRAIN}" data="{COURSE}"/>',
        f'    <text name="{CUSTOM_LABELS}" data="{",".join(lay.labels)}"/>',
        f'    <numeric name="{CUSTOM_BOUNDS}" data="{" ".join(_g(b) for b in bounds)}"/>',
        f'    <numeric name="{CUSTOM_TRANSITION}" data="{_g(lay.transition_m)}"/>',
        f'    <numeric name="{CUSTOM_DRAG_X}" data="{" ".join(_g(v) for v in lay.drag_x_m)}"/>',
        (f'    <numeric name="{CUSTOM_DRAG}" '
         f'data="{" ".join(_g(v) for v in lay.drag_knots_pa_s)}"/>'),
        "  </custom>",
    ]
    seq = ",".join(cfg.sequence)
    mid = (lay.begin_m[0] + lay.end_m[-1]) / 2
    return "\n".join([
        f'<mujoco model="jethexa course {seq} seed {cfg.seed}">',
        ("  <!-- Generated by hexpipe.terrain.course; terrain.yaml beside this file holds every"
         " parameter. -->"),
        f'  <include file="{robot_file}"/>',
        ("  <!-- vegetation drag: per body from its x (custom hexpipe_drag_*), applied by "
         "hexpipe.sim.robot.SimRobot; no global viscosity -->"),
        *custom,
        f'  <statistic center="{mid:g} 0 0.1" extent="{max(2.0, lay.end_m[-1] / 2):g}"/>',
        *scene_tail(assets, world),
    ])


def _write_course_yaml(path: Path, cfg: CourseConfig, lay: CourseLayout,
                       params: list[TerrainParams], derived: dict, files: dict,
                       method: str) -> None:
    import yaml

    import hexpipe
    from hexpipe.config import to_dict
    from hexpipe.terrain.config import units_table

    segments = []
    for k, p in enumerate(params):
        seg = lay.to_dict()["segments"][k]
        piece = dataclasses.replace(p, size_m=(lay.end_m[k] - lay.begin_m[k], cfg.width_m))
        seg.update(seed=p.seed, geom=derived["pieces"][k]["geom"],
                   heightfield=derived["pieces"][k]["file"], params=piece.to_dict())
        segments.append(seg)
    doc = {
        "terrain": COURSE,
        "seed": cfg.seed,
        "generator": f"hexpipe {getattr(hexpipe, '__version__', '?')} (hexpipe.terrain.course)",
        "course": to_dict(cfg),
        "segments": segments,
        "boundaries_m": [float(b) for b in lay.boundaries_m],
        "transition_m": cfg.transition_m,
        "derived": derived,
        "files": files,
        "preview": method,
    }
    seq = ",".join(cfg.sequence)
    header = ("# hexpipe course: every parameter that made the files beside this one.\n"
              f"# Rebuild: hexpipe build-terrain course --sequence {seq} --segment-m "
              f"{cfg.segment_m:g} --seed {cfg.seed}\n"
              "# Segment k spans [begin_m, end_m) along x (world metres, spawn at x = 0); the "
              "ground-truth label switches at each boundary.\n")
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    units = yaml.safe_dump({"units": {"segments[].params." + k: v
                                      for k, v in units_table().items()}},
                           sort_keys=False, default_flow_style=False)
    path.write_text(header + body + units)
