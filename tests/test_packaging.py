"""Packaging in layers: the base install is the robot runtime, on Python >= 3.8.

Fast (default run): the CLI and the runtime run with torch, mujoco, gymnasium and SB3 made
unimportable; the CLI's annotations evaluate the way Python 3.8 needs; a missing extra is a
one-line error. Slow (`-m slow`): the wheel goes into fresh Python 3.8 and 3.10 venvs with no
extra (from PyPI), and the runtime drives the emulated robot there for 2 s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import typing
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
SMOKE = REPO / "tests" / "robot_smoke.py"
HEAVY = ("torch", "mujoco", "gymnasium", "stable_baselines3")
POLICY = REPO / "models" / "rocky" / "policy.onnx"

# Makes the heavy packages unimportable (as if not installed), then runs argv[1:] as a script.
_BLOCK = """
import runpy, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in %r:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Block())
sys.argv = sys.argv[1:]
if sys.argv[0] == '-m':
    sys.argv = sys.argv[1:]
    runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)
else:
    runpy.run_path(sys.argv[0], run_name='__main__')
"""


def _blocked(*argv: str, cwd: Path = REPO, blocked=HEAVY) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([PY, "-c", _BLOCK % (tuple(blocked),), *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, check=False, timeout=120)


def test_cli_help_without_heavy_packages():
    for args in (["--help"], ["run", "--backend", "hiwonder", "--help"], ["deploy", "--help"],
                 ["logs", "pull", "--help"], ["inspect", "--help"]):
        res = _blocked("-m", "hexpipe.cli", *args)
        assert res.returncode == 0, (args, res.stderr[-2000:])
        assert "Usage" in res.stdout


def test_runtime_drives_emulated_robot_without_heavy_packages(tmp_path):
    res = _blocked(str(SMOKE), str(tmp_path), str(POLICY))
    assert res.returncode == 0, res.stderr[-3000:]
    seen = json.loads(res.stdout.strip().splitlines()[-1])
    assert seen["end_reason"] == "duration" and not seen["trips"], seen
    assert seen["heavy_modules"] == []
    assert "robot.mcap" in seen["files"] and seen["ticks"] >= 90


def test_missing_extra_is_one_line():
    res = _blocked("-m", "hexpipe.cli", "eval", "--terrain", "flat", "--open-loop",
                   "--episodes", "1")
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert "'sim' extra" in lines[0] and "pip install 'hexpipe[sim]'" in lines[0]


def test_require_names_the_extra():
    from hexpipe.extras import MissingExtra, require

    require("sim", "json")  # present: nothing happens
    with pytest.raises(MissingExtra, match=r"'logs' extra .*hexpipe\[logs\]"):
        require("logs", "no_such_module_hexpipe_test")


def _commands(app):
    for command in app.registered_commands:
        yield command.callback
    for group in app.registered_groups:
        yield from _commands(group.typer_instance)


def _norm(tp):
    """A type as (origin, args) with `X | Y` and Union[X, Y] alike."""
    import types

    origin = typing.get_origin(tp)
    if origin is None:
        return tp
    if origin is types.UnionType:
        origin = typing.Union
    return origin, tuple(_norm(a) for a in typing.get_args(tp))


def test_cli_annotations_evaluate_the_python38_way():
    """What hexpipe.compat does on 3.8 gives the same types as 3.10+ (every command)."""
    import inspect

    from hexpipe.cli import app
    from hexpipe.compat import evaluate

    n = 0
    for func in _commands(app):
        target = inspect.unwrap(func)
        hints = typing.get_type_hints(target)
        for name, ann in target.__annotations__.items():
            if isinstance(ann, str) and name != "return":
                assert _norm(evaluate(ann, target.__globals__)) == _norm(hints[name]), (func, name)
                n += 1
    assert n > 50


def test_compat_rewrites_unions_and_generics():
    from hexpipe.compat import evaluate

    ns = {"Path": Path}
    t = typing
    assert evaluate("Path | None", ns) == t.Optional[Path]  # noqa: UP045
    assert evaluate("int | float | None", ns) == t.Union[int, float, None]  # noqa: UP007
    assert evaluate("list[Path] | None", ns) == t.Optional[t.List[Path]]  # noqa: UP006,UP045
    assert evaluate("dict[str, tuple[int, ...]]", ns) == t.Dict[str, t.Tuple[int, ...]]  # noqa: UP006


def test_base_requirements_are_the_runtime_only():
    """The wheel's base Requires-Dist: the runtime list, nothing heavy; extras are layered."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert project["requires-python"] == ">=3.8"
    base = {r.split(">")[0].split("=")[0].split(";")[0].strip().lower()
            for r in project["dependencies"]}
    assert base == {"numpy", "pyyaml", "onnxruntime", "mcap", "pyserial", "smbus2", "typer",
                    "rich"}
    extras = project["optional-dependencies"]
    assert {"sim", "train", "logs", "all", "dev"} <= set(extras)
    assert any(r.startswith("mujoco") and "3.11" in r for r in extras["sim"])


# ---- slow: a real install into fresh venvs ---------------------------------------------------

def _pyenv_python(version: str) -> Path | None:
    roots = [Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))]
    for root in roots:
        for cand in sorted((root / "versions").glob(f"{version}.*"), reverse=True):
            exe = cand / "bin" / "python"
            if exe.is_file():
                return exe
    return None


@pytest.fixture(scope="module")
def built_wheel(tmp_path_factory):
    from hexpipe.deploy.wheel import build_wheel

    return build_wheel(tmp_path_factory.mktemp("wheel"), REPO)


@pytest.mark.slow
@pytest.mark.parametrize("version", ["3.8", "3.10"])
def test_wheel_installs_on_fresh_python_without_extras(version, built_wheel, tmp_path):
    base = _pyenv_python(version)
    if base is None:
        pytest.fail(f"Python {version} not found under pyenv; install it (pyenv install "
                    f"{version})")
    venv = tmp_path / "venv"
    subprocess.run([str(base), "-m", "venv", str(venv)], check=True)
    py, hexpipe_exe = venv / "bin" / "python", venv / "bin" / "hexpipe"
    pip = subprocess.run([str(py), "-m", "pip", "install", "-q", str(built_wheel)],
                         capture_output=True, text=True, check=False, timeout=600)
    assert pip.returncode == 0, pip.stderr[-3000:]
    listed = subprocess.run([str(py), "-m", "pip", "list", "--format=json"], check=True,
                            capture_output=True, text=True).stdout
    installed = {p["name"].lower().replace("_", "-") for p in json.loads(listed)}
    assert not installed & {"torch", "mujoco", "gymnasium", "stable-baselines3"}, installed
    assert {"numpy", "onnxruntime", "mcap", "typer", "pyserial"} <= installed
    work = tmp_path / "work"  # not the repo: the installed package must be the one imported
    work.mkdir()
    for args in (["--help"], ["run", "--backend", "hiwonder", "--help"],
                 ["robot", "calibrate", "--help"], ["deploy", "--help"]):
        res = subprocess.run([str(hexpipe_exe), *args], cwd=work, capture_output=True,
                             text=True, check=False, timeout=120)
        assert res.returncode == 0, res.stderr[-3000:]
        assert "Usage" in res.stdout
    # a command of an extra that is not installed: one line naming it
    res = subprocess.run([str(hexpipe_exe), "eval", "--terrain", "flat", "--open-loop"],
                         cwd=work, capture_output=True, text=True, check=False, timeout=120)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "pip install 'hexpipe[sim]'" in res.stderr
    res = subprocess.run([str(py), str(SMOKE), str(work), str(POLICY)], cwd=work,
                         capture_output=True, text=True, check=False, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    seen = json.loads(res.stdout.strip().splitlines()[-1])
    assert seen["python"].startswith(version + ".")
    assert seen["end_reason"] == "duration" and not seen["trips"], seen
    assert seen["heavy_modules"] == [] and "robot.mcap" in seen["files"]
    # the recording made on that Python opens whole here (schemas, /tf, URDF, Unix times)
    from mcap.reader import make_reader

    with open(work / "robot.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    encodings = {c.topic: summary.schemas[c.schema_id].encoding
                 for c in summary.channels.values()}
    assert encodings["/hexpipe/observation"] == "jsonschema"
    assert encodings["/tf"] == encodings["/robot_description"] == "ros2msg"
    assert summary.statistics.message_start_time > 10**18  # Unix ns on the robot


def test_reading_a_log_without_rosbags_names_the_logs_extra(tmp_path):
    """compare reads CDR through rosbags: without it, the one line says `logs`, not 'broken
    file, try recover'."""
    code = ("import numpy as np\n"
            "from hexpipe.logs import McapRecorder\n"
            "from hexpipe.robot.names import JOINT_NAMES\n"
            "import sys\n"
            "with McapRecorder(sys.argv[1]) as rec:\n"
            "    for i in range(5):\n"
            "        rec.write_joint_state('/joint_states', 10**9 + i * 10**7, JOINT_NAMES,\n"
            "                              np.zeros(18))\n")
    script = tmp_path / "rec.py"
    script.write_text(code)
    log = tmp_path / "x.mcap"
    assert _blocked(str(script), str(log)).returncode == 0
    res = _blocked("-m", "hexpipe.cli", "compare", str(log), "--out", str(tmp_path / "c"),
                   blocked=HEAVY + ("rosbags",))
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "'logs' extra" in lines[0] and "recover" not in lines[0], lines
