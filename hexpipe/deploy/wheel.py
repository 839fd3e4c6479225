"""The hexpipe wheel that travels in a bundle, built once per source hash, and its requirements.

The wheel is built from a clean copy of the source (pyproject, README, the `hexpipe` package:
no caches, no build leftovers), so the project tree is not written to and the same source gives
the same cached wheel. `SOURCE_DATE_EPOCH` pins the zip timestamps.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import hexpipe
from hexpipe.errors import HexpipeError

_TOP_LEVEL_FILES = ("pyproject.toml", "README.md", "LICENSE", "setup.cfg", "setup.py",
                    "MANIFEST.in")
_SKIP_DIRS = {"__pycache__", ".pytest_cache", ".ruff_cache"}
SOURCE_DATE_EPOCH = "315532800"  # 1980-01-01, the earliest time a zip can hold


def project_root() -> Path:
    """The source tree hexpipe was imported from (the folder holding pyproject.toml)."""
    root = Path(hexpipe.__file__).resolve().parent.parent
    pyproject = root / "pyproject.toml"
    if not pyproject.is_file() or 'name = "hexpipe"' not in pyproject.read_text():
        raise HexpipeError("hexpipe is not running from its source tree, so no wheel can be "
                           "built here; pass --wheel FILE with a built hexpipe wheel")
    return root


def source_files(root: Path) -> list[Path]:
    """The files a wheel is built from, relative to `root`, sorted."""
    files = [Path(name) for name in _TOP_LEVEL_FILES if (root / name).is_file()]
    for dirpath, dirnames, filenames in os.walk(root / "hexpipe"):
        dirnames[:] = sorted(d for d in dirnames if d not in _SKIP_DIRS and not d.startswith("."))
        for name in sorted(filenames):
            if name.endswith((".pyc", ".pyo")) or name.startswith("."):
                continue
            files.append((Path(dirpath) / name).relative_to(root))
    return sorted(files)


def source_hash(root: Path) -> str:
    """sha256 over the source files' paths and bytes."""
    digest = hashlib.sha256()
    for rel in source_files(root):
        digest.update(rel.as_posix().encode() + b"\0")
        digest.update(hashlib.sha256((root / rel).read_bytes()).digest())
    return digest.hexdigest()


def build_wheel(cache_dir: Path, root: Path | None = None) -> Path:
    """The hexpipe wheel for the current source, from `cache_dir` or freshly built into it."""
    root = root or project_root()
    key = source_hash(root)[:20]
    final = Path(cache_dir) / key
    wheels = sorted(final.glob("hexpipe-*.whl")) if final.is_dir() else []
    if wheels:
        return wheels[0]
    Path(cache_dir).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir, prefix=".build-") as tmp:
        src = Path(tmp) / "src"
        for rel in source_files(root):
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / rel, src / rel)
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
               "--disable-pip-version-check", "-q", "-w", str(out), str(src)]
        env = {**os.environ, "SOURCE_DATE_EPOCH": SOURCE_DATE_EPOCH}
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env)
        built = sorted(out.glob("hexpipe-*.whl"))
        if proc.returncode != 0 or not built:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            raise HexpipeError("building the hexpipe wheel failed (" + " | ".join(tail) +
                               "); fix the package build or pass --wheel FILE")
        staged = Path(tmp) / key
        staged.mkdir()
        shutil.move(str(built[0]), staged / built[0].name)
        try:
            staged.rename(final)  # atomic: a concurrent build of the same source just loses
        except OSError:
            if not final.is_dir():
                raise
    return min(final.glob("hexpipe-*.whl"))


_EXTRA_RE = re.compile(r"""extra\s*==\s*["']([A-Za-z0-9_.-]+)["']""")


def extra_requirements(wheel: Path, extra: str | None = None) -> list[str]:
    """The requirements of `extra` (None: the base install, the robot runtime), read from the
    wheel's own METADATA (what will install)."""
    with zipfile.ZipFile(wheel) as zf:
        names = [n for n in zf.namelist() if n.endswith(".dist-info/METADATA")]
        if not names:
            raise HexpipeError(f"{wheel} has no METADATA; it is not a wheel")
        metadata = zf.read(names[0]).decode()
    reqs = []
    for line in metadata.splitlines():
        if not line.startswith("Requires-Dist:"):
            continue
        req, _, marker = line.split(":", 1)[1].strip().partition(";")
        found = _EXTRA_RE.search(marker)
        if (found.group(1) if found else None) == extra:
            reqs.append(req.strip() + (f"; {marker.strip()}" if marker.strip() and
                                       not found else ""))
    return reqs
