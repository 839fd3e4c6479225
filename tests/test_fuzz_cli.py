"""Fuzz the CLI with the classes of bad input of issue 16 (hangs, data loss, silent corruption,
unchecked bundles, tracebacks, accepted nonsense).

Every case runs in-process (typer's CliRunner: one import of torch / mujoco for all) with the
working directory in its own temporary folder beside a "sentinel" folder of files the command
must not touch, and asserts: an exit code that is neither 0 nor 1 (1 = an unhandled exception),
the expected one (2 bad input, 3 safety stop, 4 damaged data), no traceback, one "error:" line,
no sentinel file changed, and a bounded time. The signal tests need real processes.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hexpipe.cli import app

REPO = Path(__file__).resolve().parents[1]
POLICY = REPO / "models" / "rocky" / "policy.onnx"
MAX_CASE_S = 30.0  # generous on a loaded 2-core machine; the bar is 10 s


def cli(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=True)


# ---- fixtures: one good recording and its damaged variants -----------------------------------
@pytest.fixture(scope="session")
def fx(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("fuzz-fixtures")
    good = d / "good.mcap"
    r = cli("run", "--open-loop", "--duration", "2", "--fast", "--record", good)
    assert r.exit_code == 0, r.output
    data = good.read_bytes()
    chunks, pos = [], 8
    while pos + 9 <= len(data):
        op, ln = struct.unpack_from("<BQ", data, pos)
        if op == 0x06:
            chunks.append((pos, ln))
        if op == 0x02 or op == 0x0F:
            break
        pos += 9 + ln
    p0, ln0 = chunks[1]
    files = {"good": good}
    for name, off in (("flip_mid", p0 + 9 + ln0 // 2), ("flip_early", p0 + 9 + 60)):
        b = bytearray(data)
        b[off] ^= 0xFF
        files[name] = d / f"{name}.mcap"
        files[name].write_bytes(bytes(b))
    b = bytearray(data)
    struct.pack_into("<Q", b, p0 + 1, ln0 + 12345)  # a corrupt chunk length field
    files["badlen"] = d / "badlen.mcap"
    files["badlen"].write_bytes(bytes(b))
    files["magic"] = d / "magic.mcap"
    files["magic"].write_bytes(b"\x89MCAP0\r\n")
    files["truncated"] = d / "truncated.mcap"
    files["truncated"].write_bytes(data[: len(data) // 2])
    files["wrongshape"] = _wrong_shape_onnx(d / "wrongshape.onnx")
    files["nan_joints"] = _synthetic_log(d / "nan_joints.mcap", nan=True)
    files["clock_jump"] = _synthetic_log(d / "clock_jump.mcap", jump_s=2.0)
    for name, text in {"p_kp": "kp_scale: abc\n", "p_lms": "link_mass_scale: [1.0, 1.0]\n",
                       "p_lat": "obs_latency_steps: 1000000.0\n", "p_nan": "friction: .nan\n",
                       "p_neg": "friction: -1.0\n",
                       "train_bad": "sac: {learning_rate: fast}\n",
                       "train_neg": "sac: {gamma: -1}\nseed: -5\n"}.items():
        files[name] = d / f"{name}.yaml"
        files[name].write_text(text)
    rocky = REPO / "data" / "terrains" / "rocky"
    for name, damage in (("scene_trunc", "scene.xml"), ("png_trunc", "heightfield.png")):
        t = d / name
        shutil.copytree(rocky, t)
        f = t / damage
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
        files[name] = t / "scene.xml"
    return files


def _synthetic_log(path: Path, nan: bool = False, jump_s: float = 0.0) -> Path:
    """10 s at 50 Hz; NaN joint readings, or a clock that jumps back `jump_s` half way."""
    import numpy as np

    from hexpipe.logs import topics
    from hexpipe.logs.recorder import McapRecorder
    from hexpipe.robot.names import JOINT_NAMES

    with McapRecorder(path, metadata={"source": "test_fuzz_cli"}) as rec:
        for i in range(500):
            t = i * 0.02 - (jump_s if i >= 250 else 0.0)
            ns = round((t + 10.0) * 1e9)
            cmd = 0.1 * np.sin(t + np.arange(18))
            rec.write_joint_state(topics.JOINT_STATES, ns, JOINT_NAMES,
                                  np.full(18, np.nan) if nan else cmd, np.zeros(18))
            rec.write_joint_state(topics.JOINT_COMMANDS, ns, JOINT_NAMES, cmd)
            rec.write_imu(ns, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3),
                          np.array([0.0, 0.0, 9.81]))
    return path


def _wrong_shape_onnx(path: Path) -> Path:
    """An ONNX with the shipped policy's hexpipe metadata but input [1, 10]."""
    import onnx
    from onnx import TensorProto, helper

    src = onnx.load(str(POLICY))
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "W"], ["action"])], "wrong",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 10])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 2])],
        [helper.make_tensor("W", TensorProto.FLOAT, [10, 2], [0.0] * 20)])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    for p in src.metadata_props:
        model.metadata_props.add(key=p.key, value=p.value)
    onnx.save(model, str(path))
    return path


@pytest.fixture(scope="module", autouse=True)
def repo_untouched():
    """No case may change the repository's data, models, configs (they are inputs here)."""
    roots = [REPO / "data", REPO / "models", REPO / "configs"]
    before = {str(r): _snapshot(r) for r in roots if r.is_dir()}
    yield
    assert {str(r): _snapshot(r) for r in roots if r.is_dir()} == before


@pytest.fixture()
def sandbox(tmp_path, monkeypatch):
    """cwd = tmp_path/work; tmp_path/keep holds files no command may change."""
    work, keep = tmp_path / "work", tmp_path / "keep"
    work.mkdir()
    keep.mkdir()
    (keep / "mine.txt").write_text("mine\n")
    (keep / "existing.mcap").write_text("not yours\n")
    (keep / "a_file").write_text("a file, not a folder\n")
    (keep / "dir").mkdir()
    (keep / "dir" / "notes.txt").write_text("keep me\n")
    os.chmod(keep / "dir", 0o750)
    monkeypatch.chdir(work)
    before = _snapshot(keep)
    yield work, keep
    assert _snapshot(keep) == before, "a command changed a file it did not create"


def _snapshot(root: Path) -> dict[str, tuple]:
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.stat()
        digest = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
        out[str(p.relative_to(root))] = (st.st_mode, st.st_mtime_ns, digest)
    out["."] = (root.stat().st_mode,)
    return out


# ---- the cases ---------------------------------------------------------------------------------
K = "{keep}"  # replaced by the sandbox's keep folder
F = "{fx:%s}"  # replaced by a fixture file

CASES = [
    # tracebacks -> one line (exit 2)
    ("build-terrain nan", ["build-terrain", "rocky", "--difficulty", "nan", "--no-preview"], 2),
    ("build-terrain inf", ["build-terrain", "rocky", "--difficulty", "inf", "--no-preview"], 2),
    ("cpg seconds 1e9", ["cpg", "--seconds", "1e9"], 2),
    ("cpg tiny dt", ["cpg", "--seconds", "3600", "--cpg-dt", "0.0001"], 2),
    ("cpg at nan", ["cpg", "--seconds", "2", "--at", "nan"], 2),
    ("randomize seed -5", ["randomize", "--n", "2", "--seed", "-5", "--out", "r"], 2),
    ("randomize n 1e9", ["randomize", "--n", "1000000000", "--out", "r"], 2),
    ("eval seed -5", ["eval", "--terrain", "flat", "--open-loop", "--seed", "-5"], 2),
    ("eval episode-s 1e9", ["eval", "--terrain", "flat", "--open-loop", "--episode-s", "1e9"],
     2),
    ("eval episode-s nan", ["eval", "--terrain", "flat", "--open-loop", "--episode-s", "nan"],
     2),
    ("train seed -5", ["train", "--terrain", "flat", "--seed", "-5", "--no-progress"], 2),
    ("train config lr fast", ["train", "--terrain", "flat", "--config", F % "train_bad",
                              "--no-progress"], 2),
    ("train config gamma -1", ["train", "--terrain", "flat", "--config", F % "train_neg",
                               "--no-progress"], 2),
    ("run wrong-shape onnx", ["run", "--policy", F % "wrongshape", "--duration", "1", "--fast"],
     2),
    ("eval wrong-shape onnx", ["eval", "--terrain", "flat", "--policy", F % "wrongshape"], 2),
    ("compare closed-loop wrong-shape", ["compare", F % "good", "--closed-loop", "--policy",
                                         F % "wrongshape", "--out", "c"], 2),
    ("run truncated scene", ["run", "--open-loop", "--duration", "1", "--fast", "--terrain",
                             F % "scene_trunc"], 2),
    ("run truncated heightfield", ["run", "--open-loop", "--duration", "1", "--fast",
                                   "--terrain", F % "png_trunc"], 2),
    ("run kp_scale abc", ["run", "--open-loop", "--duration", "1", "--fast", "--params",
                          F % "p_kp"], 2),
    ("run link_mass_scale 2", ["run", "--open-loop", "--duration", "1", "--fast", "--params",
                               F % "p_lms"], 2),
    ("compare kp_scale abc", ["compare", F % "good", "--params", F % "p_kp", "--out", "c"], 2),
    ("compare link_mass_scale 2", ["compare", F % "good", "--params", F % "p_lms", "--out",
                                   "c"], 2),
    # accepted nonsense -> refused
    ("run max-tilt -5", ["run", "--open-loop", "--duration", "1", "--fast", "--max-tilt-deg",
                         "-5"], 2),
    ("run duration nan", ["run", "--open-loop", "--duration", "nan", "--fast"], 2),
    ("run rate inf", ["run", "--open-loop", "--duration", "1", "--fast", "--rate", "inf"], 2),
    ("compare max-lag -1", ["compare", F % "good", "--max-lag-s", "-1", "--out", "c"], 2),
    ("compare grid-hz 0", ["compare", F % "good", "--grid-hz", "0", "--out", "c"], 2),
    ("plot-training smooth 0", ["plot-training", REPO / "models" / "rocky", "--smooth", "0"], 2),
    ("plot-training smooth -3", ["plot-training", REPO / "models" / "rocky", "--smooth", "-3"],
     2),
    ("plot-training source bogus", ["plot-training", REPO / "models" / "rocky", "--source",
                                    "bogus"], 2),
    ("export n-obs 5", ["export", REPO / "models" / "rocky", "--n-obs", "5", "--out", "p.onnx"],
     2),
    ("demo seconds -1", ["demo", "--seconds", "-1", "--out", "d"], 2),
    ("deploy port 0", ["deploy", "--host", "nowhere", "--port", "0", "--dry-run", "--policy",
                       POLICY], 2),
    # once hangs: now refused by the typed parameter set (exit 2)
    ("run obs latency 1e6", ["run", "--open-loop", "--duration", "1", "--fast", "--params",
                             F % "p_lat", "--record", "lat.mcap"], 2),
    ("run friction nan", ["run", "--open-loop", "--duration", "1", "--fast", "--params",
                          F % "p_nan"], 2),
    ("compare friction negative", ["compare", F % "good", "--params", F % "p_neg", "--out",
                                   "c"], 2),
    # data loss -> refused
    ("randomize into existing dir", ["randomize", "--n", "2", "--out", K + "/dir"], 2),
    ("run record existing", ["run", "--open-loop", "--duration", "1", "--fast", "--record",
                             K + "/existing.mcap"], 2),
    ("run record dir", ["run", "--open-loop", "--duration", "1", "--fast", "--record",
                        K + "/dir"], 2),
    ("recover out existing", ["recover", F % "truncated", "--out", K + "/existing.mcap"], 2),
    ("plot-training out dir", ["plot-training", REPO / "models" / "rocky", "--out", K + "/dir"],
     2),
    ("recover out under a file", ["recover", F % "truncated", "--out", K + "/a_file/x.mcap"], 2),
    ("plot-training out under a file", ["plot-training", REPO / "models" / "rocky", "--out",
                                        K + "/a_file/c.png"], 2),
    ("export out under a file", ["export", REPO / "models" / "rocky", "--out",
                                 K + "/a_file/p.onnx"], 2),
    ("compare out under a file", ["compare", F % "good", "--out", K + "/a_file/c"], 2),
    ("demo out under a file", ["demo", "--out", K + "/a_file/d", "--seconds", "1"], 2),
    ("eval out under a file", ["eval", "--terrain", "flat", "--open-loop", "--out",
                               K + "/a_file/e"], 2),
    # silent corruption -> damaged data (exit 4)
    ("inspect flipped byte", ["inspect", F % "flip_mid"], 4),
    ("inspect zstd error", ["inspect", F % "flip_early"], 4),
    ("compare flipped byte", ["compare", F % "flip_mid", "--out", "c"], 4),
    ("compare zstd error", ["compare", F % "flip_early", "--out", "c"], 4),
    ("recover magic only", ["recover", F % "magic", "--out", "r.mcap"], 4),
    # misleading messages
    ("compare NaN joint values", ["compare", F % "nan_joints", "--out", "c"], 2),
    # unchecked bundles
    ("deploy dry-run wrong shape", ["deploy", "--host", "nowhere", "--dry-run", "--policy",
                                    F % "wrongshape", "--work-dir", "dep"], 2),
]



def _expand(args, fx, keep: Path) -> list[str]:
    out = []
    for a in args:
        a = str(a)
        if a.startswith("{fx:"):
            a = str(fx[a[4:-1]])
        out.append(a.replace(K, str(keep)))
    return out


@pytest.mark.parametrize("name, args, code", CASES, ids=[c[0] for c in CASES])
def test_bad_input_fails_cleanly(name, args, code, fx, sandbox):
    work, keep = sandbox
    t0 = time.monotonic()
    r = cli(*_expand(args, fx, keep))
    elapsed = time.monotonic() - t0
    err = r.stderr
    assert r.exit_code not in (0, 1), f"exit {r.exit_code}: {r.output[-2000:]}"
    assert isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output, r.output[-2000:]
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    if code != 3:  # a safety stop of `run` prints its summary, then one "safety stop" line
        assert len(errors) == 1, err
    assert r.exit_code == code, f"exit {r.exit_code}, wanted {code}: {err[-1000:]}"
    assert elapsed < MAX_CASE_S, f"{name} took {elapsed:.1f} s"
    leftovers = [p.name for p in work.rglob(".*partial*")]
    assert not leftovers, f"temporary files left: {leftovers}"


# ---- valid-but-odd input: a correct result --------------------------------------------------
def test_recover_reads_through_the_index_when_a_chunk_length_is_corrupt(fx, sandbox):
    work, _ = sandbox
    r = cli("recover", fx["good"], "--out", "good_copy.mcap")
    assert r.exit_code == 0 and "was already complete" in r.stdout
    total = int(r.stdout.split("recovered ")[1].split()[0])
    r = cli("recover", fx["badlen"], "--out", "fixed.mcap")
    assert r.exit_code == 0, r.output
    assert "was damaged" in r.stdout and "already complete" not in r.stdout
    assert f"recovered {total} messages" in r.stdout  # the index reaches every chunk
    r = cli("recover", fx["flip_mid"], "--out", "fixed2.mcap")
    assert r.exit_code == 0 and "1 corrupt chunk" in r.stdout and "messages lost" in r.stdout
    r = cli("inspect", "fixed2.mcap")
    assert r.exit_code == 0, r.output


def test_nan_joint_values_are_named_as_such(fx, sandbox):
    r = cli("compare", fx["nan_joints"], "--out", "c")
    assert r.exit_code == 2 and "NaN" in r.stderr and "check the joint names" not in r.stderr


def test_a_backwards_clock_jump_is_reported_on_the_console(fx, sandbox):
    r = cli("compare", fx["clock_jump"], "--out", "c")
    assert r.exit_code == 0, r.output
    warnings = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert any("jumped back up to 1.98" in w and "/joint_states" in w for w in warnings), \
        r.stderr
    assert any("duplicate_stamps x100" in w for w in warnings)


def test_build_terrain_never_deletes_a_users_file_in_its_folder(sandbox):
    work, _ = sandbox
    assert cli("build-terrain", "flat", "--out", "t", "--no-preview").exit_code == 0
    assert cli("build-terrain", "flat", "--out", "t", "--no-preview").exit_code == 0  # rebuild
    (work / "t" / "notes.txt").write_text("mine\n")
    r = cli("build-terrain", "flat", "--out", "t", "--no-preview")
    assert r.exit_code == 2 and "notes.txt" in r.stderr
    assert (work / "t" / "notes.txt").read_text() == "mine\n"
    assert not [p for p in work.iterdir() if p.name.startswith(".")]


def test_existing_outputs_replaced_only_with_force(fx, sandbox):
    work, keep = sandbox
    r = cli("randomize", "--n", "3", "--out", "sets")
    assert r.exit_code == 0
    (work / "sets" / "notes.txt").write_text("mine\n")
    assert cli("randomize", "--n", "2", "--out", "sets").exit_code == 2
    r = cli("randomize", "--n", "2", "--out", "sets", "--force")
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in (work / "sets").iterdir())
    assert names == ["index.json", "notes.txt", "set_000.yaml", "set_001.yaml"]
    assert cli("recover", fx["truncated"], "--out", "t.mcap").exit_code == 0
    assert cli("recover", fx["truncated"], "--out", "t.mcap").exit_code == 2
    assert cli("recover", fx["truncated"], "--out", "t.mcap", "--force").exit_code == 0


# ---- every numeric option has a documented range ---------------------------------------------
def test_every_numeric_option_has_a_documented_range():
    import click
    import typer.main

    from hexpipe import options

    group = typer.main.get_command(app)
    missing = []

    def walk(cmd, prefix):
        if isinstance(cmd, click.Group):
            for name, sub in cmd.commands.items():
                walk(sub, f"{prefix} {name}".strip())
            return
        for p in cmd.params:
            if isinstance(p, click.Option) and isinstance(p.type, (click.types.IntParamType,
                                                                  click.types.FloatParamType)):
                opt = max(p.opts, key=len)
                if opt not in options.RANGES.get(prefix, {}):
                    missing.append(f"{prefix} {opt}")

    walk(group, "")
    assert not missing, f"numeric options without a range in hexpipe.options: {missing}"
    page = (REPO / "docs" / "option-ranges.md").read_text()
    assert options.markdown_table() in page, "docs/option-ranges.md is out of date"


BASE_ARGS = {  # the least each command needs to get to its option checks
    "build-terrain": ["flat", "--no-preview"], "cpg": [], "randomize": ["--out", "r"],
    "eval": ["--terrain", "flat", "--open-loop"], "train": ["--terrain", "flat", "--no-progress"],
    "plot-training": [str(REPO / "models" / "rocky")],
    "export": [str(REPO / "models" / "rocky"), "--out", "p.onnx"],
    "run": ["--open-loop", "--fast"], "compare": ["{fx:good}", "--out", "c"],
    "demo": ["--out", "d"], "deploy": ["--host", "nowhere", "--dry-run", "--policy", str(POLICY)],
    "logs pull": ["--host", "nowhere", "--out", "pulled"],
    "train-classifier": ["--out", "clf"],
}


def _all_numeric_options():
    from hexpipe import options

    return [(c, o) for c, table in options.RANGES.items() for o in table]


@pytest.mark.parametrize("command, option", _all_numeric_options(),
                         ids=[f"{c} {o}" for c, o in _all_numeric_options()])
def test_every_numeric_option_refuses_nan_and_huge_values(command, option, fx, sandbox):
    work, keep = sandbox
    base = _expand(BASE_ARGS[command], fx, keep)
    for value in ("nan", "-inf", "1e300" if "--seed" not in option else "-5"):
        if value != "-5" and option in ("--seed", "--n", "--steps", "--smooth", "--n-obs",
                                        "--episodes", "--i2c-bus", "--rt-priority", "--port",
                                        "--bwlimit", "--settle-s"):
            value = "-1" if value == "nan" else ("99999999999" if value == "1e300" else "-7")
        r = cli(*command.split(), *base, option, value)
        assert r.exit_code == 2, f"{command} {option} {value}: exit {r.exit_code}: {r.output}"
        assert "Traceback" not in r.output
        assert option in r.stderr or "Invalid value" in r.stderr, r.stderr
    assert not list(work.iterdir()), "a refused command wrote output"


# ---- signals: real processes -----------------------------------------------------------------
def _spawn(*args: str, cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "hexpipe.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _signal_and_wait(proc, *signals, gap_s: float = 0.1) -> tuple[str, float]:
    """Send `signals` (gap_s apart), wait for the exit; (stderr, seconds after the last one).
    The process is killed if it outlives the wait."""
    try:
        for k, sig in enumerate(signals):
            if k:
                time.sleep(gap_s)
            t0 = time.monotonic()
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
        return err, time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()


def _wait_for(path: Path, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.stat().st_size > 20_000:
            return
        time.sleep(0.05)
    rc = proc.poll()
    if rc is None:
        proc.kill()
    raise AssertionError(f"{path} did not grow (rc {rc})")


def test_ctrl_c_twice_exits_130_at_once(tmp_path):
    rec = tmp_path / "twice.mcap"
    proc = _spawn("run", "--open-loop", "--duration", "60", "--record", str(rec), cwd=tmp_path)
    _wait_for(rec, proc)
    err, elapsed = _signal_and_wait(proc, signal.SIGINT, signal.SIGINT)
    assert proc.returncode == 130, err
    assert elapsed < 1.5, f"took {elapsed:.2f} s after the second Ctrl-C"
    assert "Traceback" not in err


def test_sigterm_ends_a_hung_run_within_its_stand_down(tmp_path):
    """A long run (obs_latency_steps 1e6 once froze its sensor clock and ignored SIGTERM; the
    typed parameter set now refuses that value) ends within its stand-down after SIGTERM."""
    rec = tmp_path / "hang.mcap"
    proc = _spawn("run", "--open-loop", "--duration", "600", "--record", str(rec), cwd=tmp_path)
    _wait_for(rec, proc)
    err, elapsed = _signal_and_wait(proc, signal.SIGTERM)
    # The first signal stands the robot down (a clean end of the run, exit 0); a second would
    # abort with 143 / 130 (test_guards).
    assert "Traceback" not in err, err
    assert elapsed < 1.5 + 1.0 + 1.5, f"took {elapsed:.2f} s after SIGTERM"  # stand-down + 1 s


def test_sigterm_interrupts_a_long_command_within_a_second(tmp_path):
    proc = _spawn("eval", "--terrain", "flat", "--open-loop", "--episodes", "50",
                  "--episode-s", "600", "--out", str(tmp_path / "e"), cwd=tmp_path)
    time.sleep(4.0)  # imports, then the episodes
    assert proc.poll() is None
    err, elapsed = _signal_and_wait(proc, signal.SIGTERM)
    assert proc.returncode == 143, err
    assert elapsed < 1.0 + 0.5, f"took {elapsed:.2f} s"
    assert "Traceback" not in err and not (tmp_path / "e" / "metrics.json").exists()
