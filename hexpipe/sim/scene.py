"""Load a terrain scene for the env, and rebuild it with a new terrain seed between episodes.

A terrain name is built with `hexpipe.terrain.build` into a private temporary directory (removed
with the Scene); a path to a scene.xml is loaded as it is (and never regenerated). `flat` without
the terrain package available falls back to the robot's own flat scene.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import mujoco

from hexpipe.errors import HexpipeError


class Scene:
    def __init__(self, terrain: str, seed: int = 0, difficulty: float = 1.0) -> None:
        self.terrain = terrain
        self.difficulty = difficulty
        self.seed = seed
        self._tmp: Path | None = None
        self.path: Path | None = None  # the scene file, when the user gave one (kept on disk)
        self.model = self._load(seed)

    @property
    def regenerable(self) -> bool:
        return not str(self.terrain).endswith(".xml")

    def _load(self, seed: int) -> mujoco.MjModel:
        terrain = str(self.terrain)
        if terrain.endswith(".xml"):
            path = Path(terrain)
            if not path.is_file():
                raise HexpipeError(f"scene file '{path}' does not exist; build it with "
                                   "`hexpipe build-terrain` or pass a terrain name")
            self.path = path
            return load_xml(path)
        from hexpipe.terrain.course import is_course

        if is_course(terrain):  # 'course' or 'course:SEQUENCE[:SEGMENT_M]' (terrain.course)
            return self._load_course(terrain, seed)
        from hexpipe.terrain.names import resolve_name

        name = resolve_name(terrain)
        try:
            from hexpipe.terrain import build
        except ImportError:
            if name != "flat":
                raise
            from hexpipe.robot.mjcf import load_model

            return load_model()
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix=f"hexpipe-{name}-"))
        out = self._tmp / f"seed{seed}"
        scene = build(name, seed=seed, difficulty=self.difficulty, out_dir=out, preview=False)
        model = mujoco.MjModel.from_xml_path(str(scene))
        shutil.rmtree(out, ignore_errors=True)  # the compiled model holds everything
        return model

    def _load_course(self, terrain: str, seed: int) -> mujoco.MjModel:
        from hexpipe.terrain.course import build_course, parse_course_spec

        cfg = parse_course_spec(terrain, seed=seed, difficulty=self.difficulty)
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="hexpipe-course-"))
        out = self._tmp / f"seed{seed}"
        scene = build_course(cfg, out, preview=False)
        model = load_xml(scene)
        shutil.rmtree(out, ignore_errors=True)
        return model

    def regenerate(self, seed: int) -> bool:
        """Rebuild the terrain with `seed`. Returns True when the model changed."""
        if not self.regenerable or seed == self.seed:
            return False
        self.model = self._load(seed)
        self.seed = seed
        return True

    def close(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __del__(self) -> None:  # pragma: no cover - best effort cleanup
        try:
            self.close()
        except Exception:
            pass


def load_scene(terrain: str, seed: int = 0, difficulty: float = 1.0) -> Scene:
    return Scene(terrain, seed=seed, difficulty=difficulty)


def load_xml(path: str | Path) -> mujoco.MjModel:
    """MjModel from a scene file; a truncated / damaged scene or asset is one line (exit 2)."""
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        detail = " ".join(str(exc).split())[:300]
        raise HexpipeError(f"cannot load scene '{path}' ({detail}); rebuild it with "
                           "`hexpipe build-terrain`") from None
