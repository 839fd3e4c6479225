"""Videos of the walk: MuJoCo offscreen renders with a follow camera, encoded by imageio.

- `hexpipe eval --video walk.mp4`: `EpisodeVideo` renders the evaluated episodes as they run
  (it only reads the sim's state, so the episode and its metrics are the same without it).
- `hexpipe compare --video out.mp4`: `render_pair` draws two trajectories side by side (or
  the second as a translucent ghost over the first), kinematically (joint angles, attitude
  and base position set, `mj_kinematics`, rendered).
- Formats by extension: `.mp4` (H.264 through imageio-ffmpeg's bundled ffmpeg) and `.gif`
  (Pillow through imageio). The file is written under a temporary name beside the target and
  renamed when complete, so a failure leaves no half video.
- GL: MuJoCo's offscreen renderer needs a headless GL backend, chosen by `MUJOCO_GL` when mujoco
  is first imported: `egl` (libEGL: Mesa's software rasterizer or a GPU driver) or `osmesa`
  (libOSMesa). `check_gl` renders one tiny frame and turns a failure into one line that says
  what to set. The CLI sets `MUJOCO_GL=egl` when it is unset (the default, glfw, needs a
  display).

Follow camera: a free camera whose look-at point follows the torso through a first-order
low-pass (time constant `tau_s`), so the picture does not shake with every step of the gait;
azimuth, elevation and distance stay fixed (a three-quarter view from the front right).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from hexpipe.errors import HexpipeError

FORMATS = {".mp4": "mp4", ".gif": "gif"}
GIF_MAX_FRAMES = 750  # a GIF is assembled in memory (~0.23 MB a 320x240 frame): 30 s at 25 fps
DEFAULT_FPS = 25.0
DEFAULT_SIZE = (320, 240)  # (width, height) [px] of one panel
LAYOUTS = ("side", "ghost")  # compare --video: two panels, or the right side over the left
GHOST_RGBA = (0.3, 0.55, 1.0, 0.4)
GL_HINT = ("set MUJOCO_GL=egl (needs libEGL: Mesa or a GPU driver) or MUJOCO_GL=osmesa "
           "(needs libOSMesa: apt-get install libosmesa6)")


def check_path(path: str | Path, option: str = "--video") -> Path:
    """The video path, if its extension is known and its folder writable (else one line)."""
    from hexpipe.atomic import check_writable_parent

    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise HexpipeError(f"{option} {path}: unknown video format '{path.suffix}'; use "
                           f"{' or '.join(FORMATS)}")
    if path.is_dir():
        raise HexpipeError(f"{option} {path} is a directory; give a file name ending in "
                           f"{' or '.join(FORMATS)}")
    check_writable_parent(path, option)
    return path


def prefer_headless_gl() -> None:
    """MUJOCO_GL=egl unless the environment names a backend (call before importing mujoco)."""
    os.environ.setdefault("MUJOCO_GL", "egl")


_GL_OK = False


def check_gl() -> None:
    """Render one tiny frame; a GL backend that does not work becomes one line naming the fix
    (checked once per process)."""
    global _GL_OK
    if _GL_OK:
        return
    import warnings

    try:
        warnings.filterwarnings("ignore", module="glfw")  # GLFWError warnings: no display
        import mujoco

        model = mujoco.MjModel.from_xml_string(
            "<mujoco><worldbody><light pos='0 0 1'/><geom type='sphere' size='0.1'/>"
            "</worldbody></mujoco>")
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, height=8, width=8) as renderer:
            renderer.update_scene(data)
            pixels = renderer.render()
    except Exception as exc:  # noqa: BLE001 - any GL failure reads the same to the user
        detail = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise HexpipeError(f"cannot render video: no working OpenGL backend (MUJOCO_GL="
                           f"{os.environ.get('MUJOCO_GL', 'unset')}: {detail}); "
                           f"{GL_HINT}") from None
    if not pixels.any():
        raise HexpipeError(f"cannot render video: the GL backend (MUJOCO_GL="
                           f"{os.environ.get('MUJOCO_GL', 'unset')}) renders black frames; "
                           f"{GL_HINT}")
    _GL_OK = True


def check_frames(path: Path, frames: int) -> None:
    """Refuse (one line) a GIF of more frames than GIF_MAX_FRAMES before rendering it."""
    if FORMATS.get(Path(path).suffix.lower()) == "gif" and frames > GIF_MAX_FRAMES:
        raise HexpipeError(f"{path}: a GIF of {frames} frames is too long (at most "
                           f"{GIF_MAX_FRAMES}, 30 s at 25 fps); render fewer seconds or use .mp4")


class VideoWriter:
    """Frames (H, W, 3) uint8 -> `path` (.mp4 or .gif), renamed into place on `close()`."""

    def __init__(self, path: str | Path, fps: float = DEFAULT_FPS) -> None:
        self.path = check_path(path)
        self.fps = float(fps)
        self.kind = FORMATS[self.path.suffix.lower()]
        self.frames = 0
        self.size: tuple[int, int] | None = None  # (width, height)
        self._tmp = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix}")
        self._gif: list[np.ndarray] = []
        self._mp4 = None

    def append(self, frame: np.ndarray) -> None:
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if self.size is None:
            self.size = (frame.shape[1], frame.shape[0])
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.kind == "mp4":
                import imageio.v2 as imageio

                # H.264 in yuv420p (plays everywhere) needs even sizes: imageio resizes odd ones up a pixel
                self._mp4 = imageio.get_writer(
                    self._tmp, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
                    pixelformat="yuv420p", quality=6, macro_block_size=2,
                    ffmpeg_log_level="error")
        if self.kind == "mp4":
            self._mp4.append_data(frame)
        else:
            check_frames(self.path, self.frames + 1)
            self._gif.append(frame)
        self.frames += 1

    def close(self) -> None:
        """Finish the file and move it into place (nothing is written without frames)."""
        if self.frames == 0:
            return
        if self.kind == "mp4":
            self._mp4.close()
        else:
            import imageio.v3 as iio

            iio.imwrite(self._tmp, np.stack(self._gif), extension=".gif", plugin="pillow",
                        duration=round(1000.0 / self.fps), loop=0)
            self._gif = []
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        if self._mp4 is not None:
            try:
                self._mp4.close()
            except Exception:  # noqa: BLE001 - already failing; the partial file goes anyway
                pass
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class FollowCamera:
    """A free camera whose look-at point follows a position through a first-order low-pass."""

    def __init__(self, distance_m: float = 1.1, azimuth_deg: float = 125.0,
                 elevation_deg: float = -22.0, tau_s: float = 0.6) -> None:
        import mujoco

        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = distance_m
        self.camera.azimuth = azimuth_deg  # 0: looking along +x; 125: from the front right
        self.camera.elevation = elevation_deg
        self.tau_s = tau_s
        self._lookat: np.ndarray | None = None

    def reset(self, pos: np.ndarray) -> None:
        self._lookat = np.array(pos, dtype=float)

    def update(self, pos: np.ndarray, dt_s: float):
        """Move the look-at point toward `pos` over `dt_s`; returns the MjvCamera."""
        if self._lookat is None:
            self.reset(pos)
        else:
            alpha = 1.0 - np.exp(-dt_s / self.tau_s) if self.tau_s > 0 else 1.0
            self._lookat += alpha * (np.asarray(pos, dtype=float) - self._lookat)
        self.camera.lookat[:] = self._lookat
        return self.camera


class SceneRenderer:
    """mujoco.Renderer for one model: visual geoms and grass stalks, no collision geoms."""

    def __init__(self, model, size: tuple[int, int] = DEFAULT_SIZE) -> None:
        import mujoco

        from hexpipe.terrain.scene_xml import STALKS_GROUP

        self.model = model
        self.option = mujoco.MjvOption()
        self.option.geomgroup[3] = 0  # robot collision geoms
        self.option.geomgroup[STALKS_GROUP] = 1
        self._renderer = mujoco.Renderer(model, height=size[1], width=size[0])

    def render(self, data, camera, ghost=None) -> np.ndarray:
        """`data` from `camera`; `ghost` (a second MjData of the same model): its moving
        bodies drawn over it, translucent blue."""
        import mujoco

        self._renderer.update_scene(data, camera=camera, scene_option=self.option)
        if ghost is not None:
            scene = self._renderer.scene
            first = scene.ngeom
            mujoco.mjv_addGeoms(self.model, ghost, self.option, mujoco.MjvPerturb(),
                                mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
            for k in range(first, scene.ngeom):
                geom = scene.geoms[k]
                geom.rgba[:] = GHOST_RGBA
                # 3 % larger: where the two robots coincide the ghost's surface lies in front
                # (equal surfaces z-fight into a patchwork that reads as an offset)
                geom.size[:] = np.asarray(geom.size) * 1.03
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()


def caption(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """`lines` written in the frame's top-left corner (white on a dark band)."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    height = 12 * len(lines) + 4
    draw.rectangle((0, 0, image.width, height), fill=(20, 20, 20))
    for k, line in enumerate(lines):
        draw.text((4, 2 + 12 * k), line, fill=(255, 255, 255))
    return np.asarray(image)


class EpisodeVideo:
    """Renders sim episodes while they run: call `begin(env)` after reset and `step(env)` after
    each env step; a frame is taken whenever the sim clock passes the next frame time.
    Reads `env.unwrapped`'s model and data only."""

    def __init__(self, writer: VideoWriter, size: tuple[int, int] = DEFAULT_SIZE,
                 title: str = "", on_frame: Callable[[], None] | None = None) -> None:
        self.writer = writer
        self.title = title
        self.size = size
        self.on_frame = on_frame
        self._renderer: SceneRenderer | None = None
        self._camera = FollowCamera()
        self._next_t = 0.0
        self._last_t = 0.0
        self._label = ""

    def begin(self, env, label: str = "") -> None:
        u = env.unwrapped
        if self._renderer is None or self._renderer.model is not u.model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = SceneRenderer(u.model, self.size)
        self._label = f"{self.title}  {label}".strip()
        self._camera.reset(u.data.xpos[u._torso])
        self._next_t = self._last_t = float(u.data.time)
        self._grab(u)

    def step(self, env) -> None:
        u = env.unwrapped
        if float(u.data.time) + 1e-9 >= self._next_t:
            self._grab(u)

    def _grab(self, u) -> None:
        t = float(u.data.time)
        camera = self._camera.update(u.data.xpos[u._torso], t - self._last_t)
        self._last_t = t
        frame = self._renderer.render(u.data, camera)
        x = float(u.data.xpos[u._torso][0])
        self.writer.append(caption(frame, [f"{self._label}  t {t:5.2f} s  x {x:+.2f} m"]))
        self._next_t += 1.0 / self.writer.fps
        if self.on_frame is not None:
            self.on_frame()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _pose_arrays(traj, fallback_pos: np.ndarray | None, stand_pos: np.ndarray) -> np.ndarray:
    """(N, 3) base positions: the trajectory's own, else `fallback_pos`, else held at
    `stand_pos`; non-finite samples hold the previous finite one."""
    n = len(traj.t_s)
    if traj.pos_world_m is not None and np.isfinite(traj.pos_world_m).any():
        pos = np.array(traj.pos_world_m, dtype=float)
    elif fallback_pos is not None:
        pos = np.array(fallback_pos[:n], dtype=float)
    else:
        pos = np.tile(stand_pos, (n, 1))
    return pos


def _hold_finite(values: np.ndarray, default: np.ndarray) -> np.ndarray:
    out = np.array(values, dtype=float)
    last = np.asarray(default, dtype=float)
    for i in range(len(out)):
        if np.isfinite(out[i]).all():
            last = out[i]
        else:
            out[i] = last
    return out


def base_sources(trajs: Sequence) -> list[str]:
    """How `render_pair` places each trajectory's base (for the CLI and the docs)."""
    has = [t.pos_world_m is not None and np.isfinite(t.pos_world_m).any() for t in trajs]
    out = []
    for k, own in enumerate(has):
        if own:
            out.append("its own position")
        elif has[1 - k]:
            out.append("the other side's position (the log has none)")
        else:
            out.append("held at the start (neither side has a position)")
    return out


def render_pair(model, trajs: Sequence, labels: Sequence[str], path: str | Path,
                fps: float = DEFAULT_FPS, size: tuple[int, int] = DEFAULT_SIZE,
                progress: Callable[[int, int], None] | None = None,
                max_s: float | None = None, layout: str = "side") -> dict:
    """Two trajectories side by side (layout "side", left: trajs[0]), each with its own
    follow camera, or trajs[1] as a translucent ghost over trajs[0] ("ghost", the camera
    following trajs[0]); rendered kinematically from joint angles, attitude and base position
    (`base_sources`); the first `max_s` seconds (None: all).
    Returns {"frames", "fps", "size", "base", "layout"}."""
    if layout not in LAYOUTS:
        raise HexpipeError(f"video layout {layout!r} is not allowed; use one of "
                           f"{', '.join(LAYOUTS)}")
    import mujoco

    from hexpipe.analysis.replay import _ModelIndex

    ix = _ModelIndex(model)
    data = [mujoco.MjData(model) for _ in trajs]
    if ix.key >= 0:
        for d in data:
            mujoco.mj_resetDataKeyframe(model, d, ix.key)
    stand = np.array(data[0].qpos[0:3])
    n = min(len(t.t_s) for t in trajs)
    positions = []
    for k, traj in enumerate(trajs):
        other = trajs[1 - k]
        fallback = (other.pos_world_m if other.pos_world_m is not None
                    and np.isfinite(other.pos_world_m).any() else None)
        positions.append(_hold_finite(_pose_arrays(traj, fallback, stand)[:n], stand))
    quats = [_hold_finite(t.quat_wxyz[:n], np.array([1.0, 0, 0, 0])) for t in trajs]
    joints = [_hold_finite(t.joint_pos_rad[:n], d.qpos[ix.qadr]) if t.joint_pos_rad is not None
              else np.tile(d.qpos[ix.qadr], (n, 1)) for t, d in zip(trajs, data)]
    t_s = np.asarray(trajs[0].t_s[:n], dtype=float) - float(trajs[0].t_s[0])
    end_s = t_s[-1] if max_s is None else min(t_s[-1], max_s)
    frame_t = np.arange(0.0, end_s + 1e-9, 1.0 / fps)
    picks = np.clip(np.searchsorted(t_s, frame_t - 1e-9), 0, n - 1)
    check_frames(Path(path), len(picks))
    renderer = SceneRenderer(model, size)
    cameras = [FollowCamera() for _ in trajs]
    try:
        with VideoWriter(path, fps) as writer:
            for f, i in enumerate(picks):
                for k, d in enumerate(data):
                    d.qpos[0:3] = positions[k][i]
                    q = quats[k][i]
                    d.qpos[3:7] = q / max(np.linalg.norm(q), 1e-9)
                    d.qpos[ix.qadr] = joints[k][i]
                    mujoco.mj_kinematics(model, d)
                    mujoco.mj_camlight(model, d)
                cams = [c.update(positions[k][i], 1.0 / fps if f else 0.0)
                        for k, c in enumerate(cameras)]
                if layout == "ghost":
                    frame = caption(renderer.render(data[0], cams[0], ghost=data[1]),
                                    [f"{labels[0]} (solid), {labels[1]} (blue ghost)  "
                                     f"t {t_s[i]:5.2f} s"])
                else:
                    frame = np.hstack([caption(renderer.render(d, cams[k]),
                                               [f"{labels[k]}  t {t_s[i]:5.2f} s"])
                                       for k, d in enumerate(data)])
                writer.append(frame)
                if progress is not None:
                    progress(f + 1, len(picks))
            info = {"frames": writer.frames, "fps": fps}
        info["size"] = writer.size
    finally:
        renderer.close()
    info["base"] = base_sources(trajs)
    info["layout"] = layout
    return info
