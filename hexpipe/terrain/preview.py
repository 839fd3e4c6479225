"""preview.png: a MuJoCo render of the scene (robot at its home keyframe), or, where no offscreen
GL is available, a matplotlib shaded heightmap.

The render runs in a child Python with MUJOCO_GL=egl (unless the caller's environment already
names a backend): MuJoCo picks its GL backend when it is imported, and a missing backend fails at
import time, so trying it in this process could break the caller.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from hexpipe.terrain.config import TerrainParams
from hexpipe.terrain.height import HeightMap

RENDER = "mujoco-render"
HEIGHTMAP = "shaded-heightmap"
PREVIEW_SIZE_PX = (960, 600)  # width, height
RENDER_TIMEOUT_S = 60.0


def render_png(scene_xml: str, out_png: str, width: int = PREVIEW_SIZE_PX[0],
               height: int = PREVIEW_SIZE_PX[1], camera_view: tuple | None = None) -> None:
    """Render the scene from behind-left of the spawn point, stalks visible (runs in the child).
    `camera_view`: (lookat_x, distance, azimuth, elevation) instead of the default view."""
    import mujoco
    from PIL import Image

    from hexpipe.terrain.scene_xml import STALKS_GROUP

    model = mujoco.MjModel.from_xml_path(scene_xml)
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (0.9, 0.0, 0.0)
    camera.distance = 2.6
    camera.azimuth = -25.0  # looking forward (+X), from behind and to the left
    camera.elevation = -24.0
    if camera_view is not None:
        camera.lookat[0], camera.distance, camera.azimuth, camera.elevation = camera_view
    option = mujoco.MjvOption()
    option.geomgroup[3] = 0  # robot collision geoms
    option.geomgroup[STALKS_GROUP] = 1
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=camera, scene_option=option)
        pixels = renderer.render()
    Image.fromarray(pixels).save(out_png, optimize=False)


def try_render(scene_path: Path, out_png: Path, camera_view: tuple | None = None) -> bool:
    """Render in a child process; False (and no file) if offscreen GL is unavailable."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    view = None if camera_view is None else tuple(float(v) for v in camera_view)
    code = ("from hexpipe.terrain.preview import render_png; "
            f"render_png({str(scene_path)!r}, {str(out_png)!r}, camera_view={view!r})")
    try:
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              timeout=RENDER_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    ok = done.returncode == 0 and out_png.is_file()
    if not ok and out_png.exists():
        out_png.unlink()
    return ok


def heightmap_png(height_map: HeightMap, p: TerrainParams, out_png: Path) -> None:
    """Top view: hill-shaded heights with a colour bar, the spawn pad and the origin marked."""
    # Figure + Agg canvas directly: no pyplot, no global backend state.
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LightSource, Normalize
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    x_back = -p.origin_from_back_m
    extent = (x_back, x_back + p.length_m, -p.width_m / 2, p.width_m / 2)
    heights = np.zeros((2, 2)) if height_map.heights_m is None else height_map.heights_m
    fig = Figure(figsize=(9.6, 6.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    cmap = colormaps["gist_earth"]
    low = float(heights.min())
    norm = Normalize(low, low + max(float(np.ptp(heights)), 1e-3))
    cell = min(height_map.dx_m, height_map.dy_m)
    shaded = LightSource(azdeg=315, altdeg=40).shade(heights, cmap=cmap, norm=norm,
                                                      blend_mode="soft", vert_exag=1.0,
                                                      dx=cell, dy=cell)
    ax.imshow(shaded, origin="lower", extent=extent, interpolation="nearest")
    ax.add_patch(Circle((0, 0), p.pad_radius_m, fill=False, color="w", lw=1, ls="--"))
    ax.plot([0], [0], marker="^", color="r", ms=8)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="height [m]", shrink=0.8)
    ax.set_xlabel("x [m] (forward)")
    ax.set_ylabel("y [m] (left)")
    ax.set_title(f"{p.name} (seed {p.seed}, difficulty {p.difficulty:g}): shaded heightmap")
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(out_png, metadata={"Software": None})


def make_preview(scene_path: Path, out_png: Path, height_map: HeightMap, p: TerrainParams,
                 allow_render: bool = True) -> str:
    """Write preview.png; returns which kind it is (RENDER or HEIGHTMAP)."""
    if allow_render and try_render(scene_path, out_png):
        return RENDER
    heightmap_png(height_map, p, out_png)
    return HEIGHTMAP
