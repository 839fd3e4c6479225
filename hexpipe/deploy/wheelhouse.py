"""The offline wheelhouse for `hexpipe deploy --setup`: every wheel the robot's base install
needs, for the robot's Python and platform, downloaded here (robots often have no internet).

    pip download --only-binary=:all: --python-version 3.8 --implementation cp --abi cp38
        --platform manylinux2014_aarch64 --platform manylinux_2_17_aarch64 ... _2_27_aarch64
        -d WHEELHOUSE <the hexpipe wheel's base requirements> pip

The platform list: the given tag plus every manylinux_2_N tag up to the robot's glibc (2.27 on
JetPack 4.6 / Ubuntu 18.04), so wheels built for a newer glibc are never picked. `pip` itself
is in it, so the robot makes its venv with `--without-pip` and bootstraps from the wheel (no
python3-pip package needed). Wheelhouses are cached by (python, platforms, requirements).
"""

from __future__ import annotations

import hashlib
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from hexpipe import jsonio
from hexpipe.deploy.wheel import extra_requirements
from hexpipe.errors import HexpipeError

DEFAULT_PYTHON = "3.8"
DEFAULT_PLATFORM = "manylinux2014_aarch64"
DEFAULT_GLIBC = "2.27"
INFO = "wheelhouse.json"
_PY_RE = re.compile(r"^3\.(\d{1,2})$")
_PLATFORM_RE = re.compile(r"^(manylinux2014|manylinux_2_\d+|linux)_(aarch64|x86_64|armv7l)$")


def platforms_for(platform: str, glibc: str = DEFAULT_GLIBC) -> list[str]:
    """`platform` plus the manylinux_2_N tags a glibc `glibc` robot also runs."""
    found = _PLATFORM_RE.match(platform)
    if not found:
        raise HexpipeError(f"--robot-platform {platform!r}: use e.g. manylinux2014_aarch64 "
                           "(Jetson) or manylinux2014_x86_64")
    arch = found.group(2)
    glibc_found = re.match(r"^2\.(\d+)$", glibc)
    if not glibc_found:
        raise HexpipeError(f"--robot-glibc {glibc!r}: use e.g. 2.27 (Ubuntu 18.04)")
    tags = [platform]
    if platform.startswith("manylinux"):
        tags += [f"manylinux_2_{m}_{arch}" for m in range(17, int(glibc_found.group(1)) + 1)]
    return list(dict.fromkeys(tags))


def _dist_name(requirement: str) -> str:
    return re.split(r"[<>=!~;\[ ]", requirement, maxsplit=1)[0].strip().lower().replace("_", "-")


def _wheel_dist(filename: str) -> str:
    return filename.split("-")[0].lower().replace("_", "-")


def pip_download_argv(requirements: list[str], dest: Path, python: str, platforms: list[str],
                      cache_dir: Path | None = None) -> list[str]:
    found = _PY_RE.match(python)
    if not found:
        raise HexpipeError(f"--robot-python {python!r}: give major.minor, e.g. 3.8")
    abi = f"cp3{found.group(1)}"
    argv = [sys.executable, "-m", "pip", "download", "--disable-pip-version-check", "-q",
            "--only-binary=:all:", "--python-version", python, "--implementation", "cp",
            "--abi", abi, "--abi", "abi3", "--abi", "none"]
    for tag in platforms:
        argv += ["--platform", tag]
    argv += ["--platform", "any"]
    if cache_dir is not None:
        argv += ["--cache-dir", str(cache_dir)]
    return [*argv, "-d", str(dest), *requirements]


def build_wheelhouse(hexpipe_wheel: Path, cache_dir: Path, python: str = DEFAULT_PYTHON,
                     platform: str = DEFAULT_PLATFORM, glibc: str = DEFAULT_GLIBC,
                     requirements: list[str] | None = None) -> Path:
    """The wheelhouse folder (cached under `cache_dir`) for the wheel's base requirements."""
    reqs = list(requirements if requirements is not None
                else extra_requirements(Path(hexpipe_wheel))) + ["pip"]
    platforms = platforms_for(platform, glibc)
    key = hashlib.sha256(jsonio.dumps([python, platforms, reqs]).encode()).hexdigest()[:16]
    final = Path(cache_dir) / f"py{python}-{platform}-{key}"
    if (final / INFO).is_file():
        return final
    Path(cache_dir).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir, prefix=".download-") as tmp:
        dest = Path(tmp) / "wheelhouse"
        argv = pip_download_argv(reqs, dest, python, platforms, Path(cache_dir) / "pip-cache")
        proc = subprocess.run(argv, check=False, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = [ln for ln in proc.stderr.strip().splitlines()
                    if ln.strip() and "is ignored" not in ln][-2:]
            raise HexpipeError(f"building the wheelhouse for Python {python} on {platform} "
                               f"failed ({' | '.join(tail)}); check the network to PyPI, or "
                               "--robot-python / --robot-platform")
        wheels = sorted(p.name for p in dest.glob("*.whl"))
        have = {_wheel_dist(w) for w in wheels}
        lacking = [r for r in reqs if _dist_name(r) not in have]
        if lacking:
            raise HexpipeError(f"the wheelhouse lacks wheels for {lacking} on Python {python} "
                               f"{platform}")
        (dest / INFO).write_text(jsonio.dumps({"python": python, "platforms": platforms,
                                               "requirements": reqs, "wheels": wheels},
                                              indent=1) + "\n")
        try:
            dest.rename(final)
        except OSError:
            if not (final / INFO).is_file():
                raise
    return final

