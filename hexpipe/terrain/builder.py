"""Build one terrain directory: scene.xml, robot.xml, heightfield.png, stalks.stl, terrain.yaml,
preview.png (optional). Files are written to a temporary sibling directory and moved into place,
so a failed build leaves no partial output and an existing terrain is replaced in one step.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from hexpipe.errors import HexpipeError
from hexpipe.terrain.config import DEFAULT_SIZE_M, TerrainParams, default_params, units_table
from hexpipe.terrain.height import TERRAIN_YAML, HeightMap
from hexpipe.terrain.heightfield import (
    dequantize,
    generate_heights,
    make_grid,
    max_rise_m,
    quantize,
)
from hexpipe.terrain.scene_xml import TERRAIN_GEOM, scene_xml, stalks_stl

SCENE_XML = "scene.xml"
ROBOT_XML = "robot.xml"
HEIGHTFIELD_PNG = "heightfield.png"
STALKS_STL = "stalks.stl"
PREVIEW_PNG = "preview.png"
BUILD_FILES = {SCENE_XML, ROBOT_XML, HEIGHTFIELD_PNG, STALKS_STL, PREVIEW_PNG, TERRAIN_YAML}


def build(name: str, seed: int = 0, size_m: tuple[float, float] = DEFAULT_SIZE_M,
          difficulty: float = 1.0, out_dir: str | Path | None = None, *,
          params: TerrainParams | None = None, robot_xml: str | None = None,
          preview: bool = False, allow_render: bool = True) -> Path:
    """Generate terrain `name` (any alias) into `out_dir`; returns the path of scene.xml.

    `params` overrides the defaults entirely (its own name/seed/size/difficulty are used).
    `robot_xml` defaults to `hexpipe.robot.mjcf.robot_xml()`. Without `preview` no rendering is
    done (fast path for the env: well under 0.3 s). `allow_render=False` forces the matplotlib
    heightmap preview.
    """
    if out_dir is None:
        raise HexpipeError("no output directory given; pass out_dir (CLI: --out DIR)")
    p = params if params is not None else default_params(name, seed, size_m, difficulty)
    p.validate()
    if robot_xml is None:
        from hexpipe.robot.mjcf import robot_xml as make_robot_xml

        robot_xml = make_robot_xml()
    out_dir = Path(out_dir)
    with _staging_dir(out_dir) as tmp:
        _write_terrain(tmp, p, robot_xml, preview=preview, allow_render=allow_render)
    return out_dir / SCENE_XML


def _write_terrain(tmp: Path, p: TerrainParams, robot_xml: str, preview: bool,
                   allow_render: bool) -> None:
    files: dict[str, str] = {"scene": SCENE_XML, "robot": ROBOT_XML}
    derived: dict[str, Any] = {"heightfield": None}
    if p.uses_heightfield:
        grid = make_grid(p)
        heights = generate_heights(p)
        quant = quantize(heights)
        from PIL import Image

        # Flip: MuJoCo puts the image's first row at +Y (see heightfield.py).
        Image.fromarray(np.flipud(quant.levels)).save(tmp / HEIGHTFIELD_PNG, optimize=False)
        files["heightfield"] = HEIGHTFIELD_PNG
        seen = dequantize(quant.levels, quant.z_range_m, quant.z_offset_m)
        height_map = HeightMap(seen, x0_m=grid.x_back_m, y0_m=-p.width_m / 2, dx_m=grid.dx_m,
                               dy_m=grid.dy_m)
        x_center = p.length_m / 2 - p.origin_from_back_m
        derived["heightfield"] = {
            "file": HEIGHTFIELD_PNG, "nrow": grid.nrow, "ncol": grid.ncol,
            "dx_m": grid.dx_m, "dy_m": grid.dy_m, "x0_m": grid.x_back_m,
            "y0_m": -p.width_m / 2,
            "mujoco_size": [p.length_m / 2, p.width_m / 2, quant.z_range_m, p.base_depth_m],
            "geom_pos_m": [x_center, 0.0, quant.z_offset_m],
            "z_range_m": quant.z_range_m, "pad_level": quant.pad_level,
            "level_step_m": quant.z_range_m / 255.0,
        }
        derived["z_min_m"] = float(seen.min())
        derived["z_max_m"] = float(seen.max())
        derived["max_rise_15cm_m"] = max_rise_m(seen, grid, 0.15)
    else:
        grid = quant = None
        height_map = HeightMap(heights_m=None)
        derived.update(z_min_m=0.0, z_max_m=0.0, max_rise_15cm_m=0.0)
    stl = stalks_stl(p, height_map.height_at,
                     np.random.default_rng(np.random.SeedSequence([p.seed, 1])))
    if stl is not None:
        (tmp / STALKS_STL).write_bytes(stl)
        files["stalks"] = STALKS_STL
    derived["forward_extent_m"] = p.length_m - p.origin_from_back_m
    derived["spawn_pad"] = {"center_m": [0.0, 0.0, 0.0], "radius_m": p.pad_radius_m}
    derived["terrain_geom"] = TERRAIN_GEOM
    (tmp / ROBOT_XML).write_text(robot_xml)
    (tmp / SCENE_XML).write_text(scene_xml(p, grid, quant, files.get("heightfield"),
                                           files.get("stalks"), ROBOT_XML))
    method = "none"
    if preview:
        from hexpipe.terrain.preview import make_preview

        method = make_preview(tmp / SCENE_XML, tmp / PREVIEW_PNG, height_map, p, allow_render)
        files["preview"] = PREVIEW_PNG
    _write_yaml(tmp / TERRAIN_YAML, p, derived, files, method)


def _effective(p: TerrainParams) -> dict[str, Any]:
    """The difficulty-scaled values that the files actually use."""
    d = p.difficulty
    return {
        "layer_std_m": [layer.std_m * d for layer in p.layers],
        "stone_height_m": [p.stones.height_min_m * d, p.stones.height_max_m * d],
        "drag_pa_s": p.effective_drag_pa_s,
    }


def _write_yaml(path: Path, p: TerrainParams, derived: dict[str, Any], files: dict[str, str],
                preview_method: str) -> None:
    import yaml

    import hexpipe

    doc = {
        "terrain": p.name,
        "seed": p.seed,
        "generator": f"hexpipe {getattr(hexpipe, '__version__', '?')} (hexpipe.terrain)",
        "params": p.to_dict(),
        "effective": _effective(p),
        "derived": derived,
        "files": files,
        "preview": preview_method,
    }
    header = ("# hexpipe terrain: every parameter that made the files beside this one.\n"
              "# Rebuild: hexpipe build-terrain NAME --seed SEED (or TerrainParams.from_dict("
              "params)).\n")
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    units = yaml.safe_dump({"units": units_table()}, sort_keys=False, default_flow_style=False)
    path.write_text(header + body + units)


class _staging_dir:
    """Context manager: a temp dir beside `final`, moved onto `final` on success."""

    def __init__(self, final: Path) -> None:
        self.final = final
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        final = self.final
        if final.exists() and not final.is_dir():
            raise HexpipeError(f"output path {final} exists and is not a directory; "
                               "choose another --out")
        if final.is_dir() and any(final.iterdir()) and not (final / TERRAIN_YAML).is_file():
            raise HexpipeError(f"output directory {final} is not empty and holds no terrain; "
                               "choose a new or empty --out directory")
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
            os.chmod(self.tmp, 0o755)  # mkdtemp makes it 0700; the result is a normal folder
        except OSError as exc:
            where = f" ({exc.filename})" if exc.filename else ""
            raise HexpipeError(f"cannot write to {final}: {exc.strerror or exc}{where}; choose "
                               "a writable --out directory") from None
        return self.tmp

    def __exit__(self, exc_type, exc_value, tb) -> bool:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return False
        if self.final.is_dir():
            # Never delete what build-terrain did not write (a user's notes in the folder).
            ours = {p.name for p in self.tmp.iterdir()} | BUILD_FILES
            extra = sorted(p.name for p in self.final.iterdir() if p.name not in ours)
            if extra:
                shutil.rmtree(self.tmp, ignore_errors=True)
                raise HexpipeError(f"--out {self.final} holds files build-terrain did not "
                                   f"write ({', '.join(extra[:5])}); move them away or choose "
                                   "another --out")
        try:
            if self.final.exists():
                old = self.final.parent / f".{self.final.name}.old-{uuid.uuid4().hex[:8]}"
                self.final.rename(old)
                self.tmp.rename(self.final)
                shutil.rmtree(old, ignore_errors=True)
            else:
                self.tmp.rename(self.final)
        except OSError as exc:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise HexpipeError(f"cannot move the terrain into {self.final}: "
                               f"{exc.strerror or exc}") from None
        return False
