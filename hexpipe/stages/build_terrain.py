"""Stage `build-terrain`: generate one terrain directory (scene.xml + robot.xml + heightfield +
terrain.yaml + preview.png) under data/terrains/NAME/ or a given directory."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from hexpipe.errors import HexpipeError

DEFAULT_ROOT = Path("data/terrains")
_SIZE = re.compile(r"^\s*([-+0-9.eE]+)\s*[xX*]\s*([-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class BuildResult:
    scene: Path
    out_dir: Path
    preview: str  # "mujoco-render", "shaded-heightmap" or "none"
    files: tuple[str, ...]
    seconds: float


def parse_size(text: str) -> tuple[float, float]:
    """'8x4' -> (8.0, 4.0) metres (length along +X, width along Y); both must be positive."""
    match = _SIZE.match(text or "")
    try:
        if match is None:
            raise ValueError
        length, width = float(match.group(1)), float(match.group(2))
    except ValueError:
        raise HexpipeError(f"cannot read size {text!r}; write LENGTHxWIDTH in metres, "
                           "e.g. --size 8x4") from None
    if not (length > 0 and width > 0):
        raise HexpipeError(f"terrain size must be positive, got {text!r}; e.g. --size 8x4")
    return length, width


def run(name: str, seed: int = 0, size: str = "10x5", difficulty: float = 1.0,
        out: Path | None = None, preview: bool = True) -> BuildResult:
    """Build terrain `name` (or alias terrain1..3); `out` defaults to data/terrains/<name>/."""
    import time

    import yaml

    from hexpipe.terrain import build, resolve_name

    canonical = resolve_name(name)
    size_m = parse_size(size)
    out_dir = Path(out) if out is not None else DEFAULT_ROOT / canonical
    start = time.perf_counter()
    scene = build(canonical, seed=seed, size_m=size_m, difficulty=difficulty, out_dir=out_dir,
                  preview=preview)
    seconds = time.perf_counter() - start
    meta = yaml.safe_load((out_dir / "terrain.yaml").read_text())
    files = tuple(sorted(p.name for p in out_dir.iterdir()))
    return BuildResult(scene=scene, out_dir=out_dir, preview=meta["preview"], files=files,
                       seconds=seconds)


# ---- course (issue 14) ----------------------------------------------------------------------
@dataclass(frozen=True)
class CourseResult:
    scene: Path
    out_dir: Path
    preview: str
    files: tuple[str, ...]
    seconds: float
    segments: list


def is_course_name(name: str) -> bool:
    from hexpipe.terrain.course import COURSE

    return str(name).strip().lower() == COURSE


def run_course(sequence: str | None = None, segment_m: float | None = None,
               transition_m: float | None = None, seed: int = 0, difficulty: float = 1.0,
               out: Path | None = None, preview: bool = True) -> CourseResult:
    """Build a course (hexpipe.terrain.course); `out` defaults to data/terrains/course/."""
    import time

    import yaml

    from hexpipe.terrain.course import COURSE, build_course, make_course_config

    cfg = make_course_config(sequence, segment_m, seed=seed, difficulty=difficulty,
                             transition_m=transition_m)
    out_dir = Path(out) if out is not None else DEFAULT_ROOT / COURSE
    start = time.perf_counter()
    scene = build_course(cfg, out_dir, preview=preview)
    seconds = time.perf_counter() - start
    meta = yaml.safe_load((out_dir / "terrain.yaml").read_text())
    files = tuple(sorted(p.name for p in out_dir.iterdir()))
    return CourseResult(scene=scene, out_dir=out_dir, preview=meta["preview"], files=files,
                        seconds=seconds, segments=meta["segments"])
