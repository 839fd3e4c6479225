"""Output safety: refuse to replace what exists, write to a temporary name, rename when done.

- `check_output(path, force, option)`: before any work, refuse an existing output (unless
  `force`), a directory where a file goes (or the reverse), and a folder that cannot be written,
  each with one line naming the option and the path.
- `atomic_output(path)`: a context manager yielding a temporary path beside `path`
  (`.NAME.partial-PID`); on success it is renamed over `path` (atomic on one filesystem), on
  any failure it is removed. A crash leaves at worst a hidden `.partial` file, never a
  half-written output under the real name.
- `write_text_atomic(path, text)`: the same for a small text file.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hexpipe.errors import HexpipeError


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_writable_parent(path: Path, option: str) -> None:
    """Refuse a path whose folder (or nearest existing ancestor) cannot be written."""
    parent = _nearest_existing(Path(path).absolute().parent)
    if not parent.is_dir():
        raise HexpipeError(f"{option} {path}: '{parent}' is not a folder; choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise HexpipeError(f"{option} {path}: folder '{parent}' is not writable; choose a "
                           "writable path")


def check_output(path: str | Path, force: bool, option: str = "--out",
                 kind: str = "file") -> Path:
    """Check that `path` may be written as a new `kind` ('file' or 'dir') output."""
    path = Path(path)
    if kind == "file" and path.is_dir():
        raise HexpipeError(f"{option} {path} is a folder; give a file path")
    if kind == "dir" and path.exists() and not path.is_dir():
        raise HexpipeError(f"{option} {path} is a file; give a folder path")
    if kind == "file" and path.exists() and not force:
        raise HexpipeError(f"{option} {path} already exists; pass --force to replace it, or "
                           "choose another path")
    if kind == "dir" and path.is_dir() and any(path.iterdir()) and not force:
        raise HexpipeError(f"{option} {path} already holds files; pass --force to write into "
                           "it (only this command's own files are replaced), or choose an "
                           "empty folder")
    check_writable_parent(path if kind == "file" else path / "x", option)
    return path


def partial_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.partial-{os.getpid()}")


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it to `path` when the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)
