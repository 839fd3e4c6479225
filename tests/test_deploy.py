"""`hexpipe deploy` and `hexpipe logs pull` against a real OpenSSH server on 127.0.0.1.

The "robot" is this machine reached over ssh (sshd_fixture.py); each test deploys into its own
remote dir under tmp_path, so the tests can look at the robot's files directly as well.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from sshd_fixture import sshd  # noqa: F401 - session fixture
from typer.testing import CliRunner

from hexpipe.cli import app
from hexpipe.deploy import release
from hexpipe.deploy.bundle import (
    DEFAULT_RUNNER_COMMAND,
    MANIFEST,
    build_bundle,
    load_bundle,
)
from hexpipe.deploy.logs_pull import INCOMING, RemoteLog, fetch_logs, pull_logs
from hexpipe.deploy.target import SshTarget, validate_remote_dir
from hexpipe.deploy.wheel import build_wheel
from hexpipe.errors import HexpipeError

ROOT = Path(__file__).resolve().parent.parent


def make_policy(path: Path, seed: int, hidden: int = 16) -> Path:
    """A small valid policy ONNX: obs [1, 46] -> tanh MLP -> action [1, 2]."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(seed)
    w1 = numpy_helper.from_array(rng.normal(0, 0.2, (46, hidden)).astype(np.float32), "w1")
    w2 = numpy_helper.from_array(rng.normal(0, 0.2, (hidden, 2)).astype(np.float32), "w2")
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "w1"], ["h"]),
         helper.make_node("Tanh", ["h"], ["ht"]),
         helper.make_node("MatMul", ["ht", "w2"], ["a"]),
         helper.make_node("Tanh", ["a"], ["action"])],
        "policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 46])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 2])],
        initializer=[w1, w2])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    # The policy contract (runtime.policy.check_policy_contract) needs the CPG config too:
    # copy the shipped policy's.
    shipped = onnx.load(str(Path(__file__).resolve().parents[1] / "models" / "rocky"
                            / "policy.onnx"))
    props = {p.key: p.value for p in shipped.metadata_props}
    if "hexpipe.policy_spec" in props:  # exports since the one-robot refactor
        helper.set_model_props(model, {"hexpipe.policy_spec": props["hexpipe.policy_spec"]})
    else:  # the legacy keys
        helper.set_model_props(model, {"hexpipe.control": json.dumps(
            {"sim_dt_s": 0.002, "cpg_dt_s": 0.005, "policy_dt_s": 0.02}),
            "hexpipe.cpg": props["hexpipe.cpg"]})
    onnx.checker.check_model(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))
    return path


@pytest.fixture(scope="session")
def work(tmp_path_factory) -> Path:
    """Local work dir shared by the session: bundles and the wheel cache (built once)."""
    return tmp_path_factory.mktemp("deploy-work")


@pytest.fixture(scope="session")
def policies(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("policies")
    return {"a": make_policy(d / "a.onnx", 1), "b": make_policy(d / "b.onnx", 2),
            # ~7.7 MB of weights: big enough to interrupt its copy under --bwlimit
            "big": make_policy(d / "big.onnx", 3, hidden=42000)}


SLEEPER = {"runner": {"command": ["sleep", "600"]}}


@pytest.fixture(scope="session")
def wheel(work) -> Path:
    """The session's hexpipe wheel (built once; passed explicitly so that other edits to the
    source tree during the session cannot change the bundles under the tests)."""
    return build_wheel(work / "wheels")


@pytest.fixture(scope="session")
def bundles(work, policies, wheel) -> dict:
    return {name: build_bundle(p, work, work / "wheels", runtime_overrides=SLEEPER, wheel=wheel)
            for name, p in policies.items()}


@pytest.fixture
def target(sshd) -> SshTarget:  # noqa: F811
    return SshTarget.create(sshd.host, user=sshd.user, port=sshd.port, identity=sshd.identity,
                            known_hosts=sshd.known_hosts)


def cli_ssh_args(target: SshTarget, remote: Path) -> list[str]:
    return ["--host", target.host, "--user", str(target.user), "--port", str(target.port),
            "--identity", str(target.identity), "--known-hosts", str(target.known_hosts),
            "--remote-dir", str(remote)]


def live(remote: Path) -> str:
    return os.readlink(remote / "current").rsplit("/", 1)[-1]


# ---- validation: nothing runs for a bad host, user or path ------------------------------------

@pytest.mark.parametrize("host", ["bad;host", "-oProxyCommand=x", "a b", "$(id)", "h`x`", ""])
def test_bad_host_refused_before_anything_runs(host, tmp_path):
    with pytest.raises(HexpipeError, match="refusing host"):
        SshTarget.create(host)
    marker = tmp_path / "ran"
    result = CliRunner().invoke(app, ["deploy", "--host", host or "''", "--status",
                                      "--remote-dir", str(marker)])
    assert result.exit_code != 0 and "refusing host" in result.output
    assert not marker.exists()


@pytest.mark.parametrize("bad", ["../etc", "a/../../b", "x;rm", "-rf", "/", "a b", "$HOME/x"])
def test_bad_remote_dir_refused(bad):
    with pytest.raises(HexpipeError, match="refusing remote dir"):
        validate_remote_dir(bad)


def test_bad_user_and_port_refused():
    with pytest.raises(HexpipeError, match="refusing user"):
        SshTarget.create("robot", user="root;id")
    with pytest.raises(HexpipeError, match="refusing port"):
        SshTarget.create("robot", port=70000)
    assert validate_remote_dir("~/hexpipe/") == "hexpipe"
    t = SshTarget.create("jethexa@robot.local", port=2222)
    argv = t.ssh_argv("true")
    assert "BatchMode=yes" in argv and "StrictHostKeyChecking=yes" in argv
    assert argv[-2:] == ["robot.local", "true"] and argv[argv.index("-l") + 1] == "jethexa"


def test_unknown_host_key_is_refused(sshd, tmp_path):  # noqa: F811
    empty = tmp_path / "known_hosts"
    empty.write_text("")
    t = SshTarget.create(sshd.host, user=sshd.user, port=sshd.port, identity=sshd.identity,
                         known_hosts=empty)
    with pytest.raises(HexpipeError, match="host key") as err:
        release.status(t, str(tmp_path / "robot"))
    # the message gives the exact line that adds the key, and the flag that trusts it
    msg = str(err.value)
    assert "--accept-new-host-key" in msg and len(msg.splitlines()) == 1
    keyscan = re.search(r"`(ssh-keyscan [^`]+)`", msg).group(1)
    assert keyscan == f"ssh-keyscan -p {sshd.port} {sshd.host} >> {empty}"
    subprocess.run(keyscan, shell=True, check=True, capture_output=True)  # noqa: S602
    assert release.status(t, str(tmp_path / "robot"))["live"] is None  # now it connects


def test_accept_new_host_key_trusts_on_first_contact(sshd, tmp_path):  # noqa: F811
    empty = tmp_path / "known_hosts"
    empty.write_text("")
    t = SshTarget.create(sshd.host, user=sshd.user, port=sshd.port, identity=sshd.identity,
                         known_hosts=empty, accept_new_host_key=True)
    assert release.status(t, str(tmp_path / "robot"))["live"] is None
    host_pub = sshd.known_hosts.read_text().split()[1:3]
    assert host_pub[1] in empty.read_text()  # the key was recorded
    # a changed key is still refused, with what to check
    empty.write_text(f"[{sshd.host}]:{sshd.port} {host_pub[0]} "
                     "AAAAC3NzaC1lZDI1NTE5AAAAIEiIhq5F0ctmTyCeHd2cFx2JmhWtGmxAUPh3pNmUQlYv\n")
    with pytest.raises(HexpipeError, match="CHANGED"):
        release.status(t, str(tmp_path / "robot"))


# ---- the bundle -------------------------------------------------------------------------------

def test_bundle_contents_and_manifest(work, policies, bundles, wheel, tmp_path):
    b = bundles["a"]
    files = b.files()
    for name in ("policy.onnx", "runtime.yaml", "runner.sh", "runner.argv",
                 "requirements-robot.txt", "bundle.json", "parity/expected.json"):
        assert name in files
    assert any(f.startswith("wheels/hexpipe-") and f.endswith(".whl") for f in files)
    subprocess.run(["sha256sum", "-c", "--quiet", "--strict", MANIFEST], cwd=b.path, check=True)
    reqs = (b.path / "requirements-robot.txt").read_text()
    assert "onnxruntime" in reqs and "torch" not in reqs and "mujoco" not in reqs
    # Same inputs, same bundle (and the wheel comes from the cache).
    assert build_bundle(policies["a"], work, work / "wheels", runtime_overrides=SLEEPER,
                        wheel=wheel).name == b.name
    # Without overrides the runner runs the real thing.
    real = build_bundle(policies["a"], tmp_path, work / "wheels", wheel=wheel)
    config = yaml.safe_load((real.path / "runtime.yaml").read_text())
    assert config["runner"]["command"] == DEFAULT_RUNNER_COMMAND
    assert (real.path / "runner.argv").read_text().splitlines()[:4] == \
        ["hexpipe", "run", "--backend", "hiwonder"]
    assert config["rates_s"]["policy_dt_s"] == 0.02
    assert real.name != b.name


def test_bundle_refuses_secrets(work, policies, wheel, tmp_path):
    with pytest.raises(HexpipeError, match="secret"):
        build_bundle(policies["a"], tmp_path, work / "wheels", wheel=wheel,
                     runtime_overrides={"wifi": {"password": "hunter2"}})
    key = tmp_path / "cal.yaml"
    key.write_text("servo_offsets: [0, 1]\nkey: |\n  -----BEGIN OPENSSH PRIVATE KEY-----\n"
                   "  b3BlbnNzaC1rZXktdjEAAAAABG5vbmUAAAAEbm9uZQ\n"
                   "  -----END OPENSSH PRIVATE KEY-----\n")
    with pytest.raises(HexpipeError, match="private key"):
        build_bundle(policies["a"], tmp_path, work / "wheels", calibration=key, wheel=wheel)


# ---- deploy, redeploy, status, tamper, rollback -----------------------------------------------

def test_deploy_redeploy_status_tamper_rollback(target, bundles, tmp_path):
    remote = tmp_path / "robot"
    a, b = bundles["a"], bundles["b"]
    first = release.deploy_bundle(target, a, str(remote))
    assert first["action"] == "activated" and live(remote) == a.name
    st = release.status(target, str(remote))
    assert st["ok"] and st["live"] == a.name and st["manifest"] == "ok"

    again = release.deploy_bundle(target, a, str(remote))
    assert again["action"] == "unchanged" and "copied" not in again

    release.deploy_bundle(target, b, str(remote))
    st = release.status(target, str(remote))
    assert (st["live"], st["previous"]) == (b.name, a.name)

    back = release.rollback(target, str(remote))
    assert (back["live"], back["previous"]) == (a.name, b.name) and live(remote) == a.name
    # Switching to a release already on the robot copies nothing.
    forth = release.deploy_bundle(target, b, str(remote))
    assert forth["action"] == "activated" and forth["copied"] is False

    # Tamper with the live release on the robot: status says which file, exit code non-zero.
    (remote / "releases" / b.name / "runtime.yaml").write_text("runner: {command: [evil]}\n")
    st = release.status(target, str(remote))
    assert not st["ok"] and st["manifest"] == "failed"
    assert any("runtime.yaml" in f for f in st["bad_files"])
    result = CliRunner().invoke(app, ["deploy", "--status",
                                      *cli_ssh_args(target, remote)])
    assert result.exit_code == 1 and "runtime.yaml" in result.output
    # A tampered previous release cannot be rolled back to... and an added file is reported.
    (remote / "releases" / b.name / "runtime.yaml").unlink()
    (remote / "releases" / a.name / "extra.sh").write_text("echo hi\n")
    release.rollback(target, str(remote))  # a verifies (the extra file is not in its manifest)
    st = release.status(target, str(remote))
    assert st["live"] == a.name and st["extra_files"] == ["extra.sh"] and not st["ok"]
    with pytest.raises(HexpipeError, match="rollback"):
        release.rollback(target, str(remote))  # b lost runtime.yaml
    assert live(remote) == a.name


def test_failed_verify_keeps_previous_release(target, bundles, work, policies, wheel, tmp_path):
    remote = tmp_path / "robot"
    release.deploy_bundle(target, bundles["a"], str(remote))
    # A bundle whose file no longer matches its manifest (disk error, edit after build).
    broken = build_bundle(policies["b"], tmp_path / "local", work / "wheels",
                          runtime_overrides=SLEEPER, wheel=wheel)
    (broken.path / "runtime.yaml").write_text("changed after the manifest\n")
    with pytest.raises(HexpipeError, match="did not verify.*previous release stays live"):
        release.deploy_bundle(target, load_bundle(broken.path), str(remote))
    st = release.status(target, str(remote))
    assert st["ok"] and st["live"] == bundles["a"].name
    assert not (remote / "releases" / broken.name).exists()


def test_interrupted_copy_keeps_previous_release_and_resumes(target, bundles, policies, work,
                                                             wheel, tmp_path):
    remote = tmp_path / "robot"
    release.deploy_bundle(target, bundles["a"], str(remote))
    big = bundles["big"]
    size = (big.path / "policy.onnx").stat().st_size
    runtime = tmp_path / "runtime.yaml"
    runtime.write_text(yaml.safe_dump(SLEEPER))
    cmd = [sys.executable, "-m", "hexpipe.cli", "deploy", *cli_ssh_args(target, remote),
           "--policy", str(policies["big"]), "--work-dir", str(work),
           "--runtime-config", str(runtime), "--wheel", str(wheel), "--bwlimit", "2000"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    incoming = remote / "releases" / f".incoming-{big.name}"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and proc.poll() is None:
        partial = list(incoming.glob(".policy.onnx.*")) if incoming.is_dir() else []
        if partial and partial[0].stat().st_size > 1_000_000:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the copy finished before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)  # the laptop dies mid-copy
    proc.wait()
    time.sleep(0.5)  # the robot's rsync notices the closed connection and keeps the part
    st = release.status(target, str(remote))
    assert st["ok"] and st["live"] == bundles["a"].name
    kept = (incoming / "policy.onnx").stat().st_size
    assert 0 < kept < size
    done = release.deploy_bundle(target, big, str(remote))
    assert done["action"] == "activated" and live(remote) == big.name
    assert done["bytes_sent"] < size - kept // 2  # resumed: the kept bytes were not re-sent
    assert release.status(target, str(remote))["ok"]


def test_runner_start_status_stop(target, bundles, tmp_path):
    remote = tmp_path / "robot"
    report = release.deploy_bundle(target, bundles["a"], str(remote), start=True)
    assert report["runner"]["runner"] == "up" and report["runner"]["runner_kind"] == "pidfile"
    pid = int(report["runner"]["runner_pid"])
    try:
        os.kill(pid, 0)
        st = release.status(target, str(remote))
        assert st["runner"] == "up" and st["runner_pid"] == str(pid)
        assert st["runner_release"].endswith(bundles["a"].name)
        # Deploying the same bundle again leaves the running runner alone.
        again = release.deploy_bundle(target, bundles["a"], str(remote), start=True)
        assert again["action"] == "unchanged" and again["runner"]["runner_pid"] == str(pid)
    finally:
        assert release.runner(target, str(remote), "stop")["runner"] == "down"
    time.sleep(0.2)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert release.status(target, str(remote))["runner"] == "down"


FAKE_TRTEXEC = '''#!{python}
"""Stands in for trtexec (none here): the subset build_engine.sh uses, on onnxruntime."""
import json, sys
import numpy as np, onnxruntime as ort
args = dict(a[2:].split("=", 1) for a in sys.argv[1:] if "=" in a)
if "onnx" in args:
    open(args["saveEngine"], "wb").write(open(args["onnx"], "rb").read())
    sys.exit(0)
sess = ort.InferenceSession(args["loadEngine"], providers=["CPUExecutionProvider"])
name, path = args["loadInputs"].rsplit(":", 1)
name = name.strip("'")
obs = np.fromfile(path, dtype="<f4").reshape(1, 46)
out = sess.run(None, {{name: obs}})[0] + {error}
json.dump([{{"name": "action", "dimensions": "1x2", "values": out.ravel().tolist()}}],
          open(args["exportOutput"], "w"))
'''


def test_build_engine_parity(target, bundles, tmp_path):
    remote = tmp_path / "robot"
    release.deploy_bundle(target, bundles["a"], str(remote))
    good, bad = tmp_path / "trtexec_good", tmp_path / "trtexec_bad"
    good.write_text(FAKE_TRTEXEC.format(python=sys.executable, error="0.001"))
    bad.write_text(FAKE_TRTEXEC.format(python=sys.executable, error="0.5"))
    good.chmod(0o755)
    bad.chmod(0o755)
    engine = remote / "engines" / bundles["a"].name / "policy.engine"
    with pytest.raises(HexpipeError, match="differ.*max abs err 0.5"):
        release.engine(target, str(remote), str(bad))
    assert not engine.exists()
    out = release.engine(target, str(remote), str(good))
    assert out["parity"] == "ok" and float(out["max_abs_err"]) == pytest.approx(0.001, abs=1e-5)
    assert engine.is_file()
    assert release.status(target, str(remote))["engine"].endswith("policy.engine")
    with pytest.raises(HexpipeError, match="trtexec not found"):
        release.engine(target, str(remote), str(tmp_path / "missing"))


# ---- logs pull --------------------------------------------------------------------------------

def _write_log(path: Path, n_bytes: int, seed: int, age_s: float = 60.0) -> bytes:
    data = np.random.default_rng(seed).bytes(n_bytes)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    old = time.time() - age_s
    os.utime(path, (old, old))
    return data


def test_logs_pull_resume_verify_and_delete(target, tmp_path):
    remote = tmp_path / "robot"
    logs = remote / "logs"
    a = _write_log(logs / "run-a.mcap", 3_000_000, 1)
    b = _write_log(logs / "day2" / "run-b.mcap", 10_000, 2)
    _write_log(logs / "run-live.mcap", 5_000, 3, age_s=0.0)  # still being written
    (logs / "notes.txt").write_text("not a recording")
    out = tmp_path / "pulled"

    # An earlier pull died half way through run-a.mcap: its first half is kept in .incoming.
    (out / INCOMING).mkdir(parents=True)
    (out / INCOMING / "run-a.mcap").write_bytes(a[:1_500_000])
    rep = pull_logs(target, str(remote), out)
    assert sorted(rep["pulled"]) == ["day2/run-b.mcap", "run-a.mcap"]
    assert rep["active"] == ["run-live.mcap"]
    assert (out / "run-a.mcap").read_bytes() == a and (out / "day2/run-b.mcap").read_bytes() == b
    assert rep["bytes_received"] < 1_700_000  # only the missing half came over
    assert not (out / "run-live.mcap").exists() and not (out / "notes.txt").exists()
    assert (logs / "run-a.mcap").exists()  # nothing deleted on the robot unless asked

    # Pulling again sends nothing; a corrupt partial is detected and re-sent whole.
    again = pull_logs(target, str(remote), out)
    assert again["pulled"] == [] and sorted(again["already"]) == ["day2/run-b.mcap", "run-a.mcap"]
    c = _write_log(logs / "run-c.mcap", 200_000, 4)
    (out / INCOMING / "run-c.mcap").write_bytes(b"\0" * 100_000)
    rep = pull_logs(target, str(remote), out)
    assert rep["pulled"] == ["run-c.mcap"] and (out / "run-c.mcap").read_bytes() == c

    # A checksum that does not match (the file changed on the robot) keeps nothing.
    _write_log(logs / "run-d.mcap", 10, 5)
    rep = fetch_logs(target, str(remote), [RemoteLog("run-d.mcap", 10, "0" * 64)], out)
    assert rep["mismatch"] == ["run-d.mcap"] and not (out / "run-d.mcap").exists()

    # --delete-remote through the CLI: deletes exactly what verified here.
    (logs / "run-d.mcap").unlink()
    result = CliRunner().invoke(app, ["logs", "pull", *cli_ssh_args(target, remote),
                                      "--out", str(out), "--delete-remote"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in logs.rglob("*.mcap")) == ["run-live.mcap"]
    index = (out / "pulled.sha256").read_text()
    assert "run-a.mcap" in index and "run-c.mcap" in index


def test_cli_dry_run_touches_no_robot(target, policies, work, wheel, tmp_path):
    remote = tmp_path / "robot"
    result = CliRunner().invoke(app, ["deploy", *cli_ssh_args(target, remote), "--policy",
                                      str(policies["a"]), "--work-dir", str(work),
                                      "--wheel", str(wheel), "--dry-run"])
    assert result.exit_code == 0, result.output
    assert "release:" in result.output and "rsync" in result.output
    assert not remote.exists()


# ---- deploy --setup: the offline wheelhouse and the robot's venv (issue 15) -------------------

def test_wheelhouse_platform_tags_and_a_small_download(wheel, tmp_path):
    from hexpipe.deploy.wheelhouse import build_wheelhouse, platforms_for

    tags = platforms_for("manylinux2014_aarch64", "2.27")
    assert tags[0] == "manylinux2014_aarch64" and tags[-1] == "manylinux_2_27_aarch64"
    assert "manylinux_2_28_aarch64" not in tags  # Ubuntu 18.04's glibc cannot run those
    with pytest.raises(HexpipeError, match="robot-platform"):
        platforms_for("win_amd64")
    # a real pip download for the robot's Python 3.8 / aarch64 (two small wheels)
    house = build_wheelhouse(wheel, tmp_path / "cache", "3.8", "manylinux2014_aarch64",
                             requirements=["smbus2>=0.4"])
    names = sorted(p.name for p in house.glob("*.whl"))
    assert any(n.startswith("smbus2-") for n in names) and any(n.startswith("pip-")
                                                                 for n in names)
    info = json.loads((house / "wheelhouse.json").read_text())
    assert info["python"] == "3.8" and "manylinux_2_27_aarch64" in info["platforms"]
    again = build_wheelhouse(wheel, tmp_path / "cache", "3.8", "manylinux2014_aarch64",
                             requirements=["smbus2>=0.4"])
    assert again == house  # cached


@pytest.mark.slow
def test_dry_run_setup_builds_the_aarch64_py38_wheelhouse(target, policies, work, wheel,
                                                          tmp_path):
    remote = tmp_path / "robot"
    result = CliRunner().invoke(app, ["deploy", *cli_ssh_args(target, remote), "--policy",
                                      str(policies["a"]), "--work-dir", str(tmp_path / "w"),
                                      "--wheel", str(wheel), "--dry-run", "--setup",
                                      "--robot-python", "3.8", "--robot-platform",
                                      "manylinux2014_aarch64"])
    assert result.exit_code == 0, result.output
    house = Path(re.search(r"^wheelhouse: (.+)$", result.output, re.M).group(1))
    wheels = {p.name.split("-")[0].lower(): p.name for p in house.glob("*.whl")}
    for dist in ("onnxruntime", "numpy", "mcap", "typer", "rich", "pyserial", "smbus2", "pip"):
        assert dist in wheels, (dist, sorted(wheels))
    for dist in ("onnxruntime", "numpy"):
        assert "cp38-cp38" in wheels[dist] and "aarch64" in wheels[dist], wheels[dist]
        assert "manylinux_2_28" not in wheels[dist].replace("manylinux_2_27_aarch64.", "") \
            or "manylinux_2_27" in wheels[dist]
    assert not any(d in wheels for d in ("torch", "mujoco", "gymnasium"))
    assert not remote.exists()


def _local_python(version: str) -> Path | None:
    root = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    found = sorted(root.glob(f"{version}.*/bin/python{version}"))
    return found[-1] if found else None


@pytest.mark.slow
def test_setup_makes_the_robot_venv_offline(target, policies, work, wheel, tmp_path):
    """The whole --setup on the sshd 'robot' (this x86_64 machine, Python 3.8 from pyenv):
    wheelhouse in the bundle, venv made with pip --no-index, `hexpipe run --help` checked."""
    from hexpipe.deploy.bundle import build_bundle
    from hexpipe.deploy.wheelhouse import build_wheelhouse

    py38 = _local_python("3.8")
    assert py38 is not None, "Python 3.8 not found under pyenv"
    house = build_wheelhouse(wheel, work / "wheelhouses", "3.8", "manylinux2014_x86_64", "2.35")
    bundle = build_bundle(policies["a"], tmp_path / "w", work / "wheels",
                          runtime_overrides=SLEEPER, wheel=wheel, wheelhouse=house)
    remote = tmp_path / "robot"
    report = release.deploy_bundle(target, bundle, str(remote), setup_python=str(py38))
    assert report["setup"]["check"] == "hexpipe run --help ok", report
    venv = remote / "venv"
    assert (venv / "bin" / "hexpipe").exists() and report["setup"]["python"] == "3.8"
    res = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "list", "--format=json"],
                         capture_output=True, text=True, check=True)
    names = {p["name"].lower() for p in json.loads(res.stdout)}
    assert "onnxruntime" in names and "torch" not in names and "mujoco" not in names


def _onnx_with_steps(path: Path, steps: int) -> None:
    """A minimal ONNX graph (identity) carrying hexpipe.config with `steps`."""
    import onnx
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 46])
    y = helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 46])
    model = helper.make_model(helper.make_graph([helper.make_node("Identity", ["obs"], ["out"])],
                                                "g", [x], [y]))
    onnx.helper.set_model_props(model, {"hexpipe.config": json.dumps({"steps": steps})})
    onnx.save(model, str(path))


def test_deploy_without_policy_uses_the_pipeline_policy_and_says_which(tmp_path):
    from hexpipe.stages.deploy import default_policy

    root = Path(__file__).resolve().parents[1]
    path, why = default_policy(root)
    # the checkout's own pipeline output (if `make pipeline` ran) is a 400-step smoke policy
    assert path == root / "models" / "rocky" / "policy.onnx" and "shipped" in why
    # a pipeline with its own output: that one wins
    (tmp_path / "dvc.yaml").write_text((root / "dvc.yaml").read_text())
    (tmp_path / "params.yaml").write_text("terrain: {name: tall-grass}\n")
    (tmp_path / "models" / "tall-grass").mkdir(parents=True)
    (tmp_path / "models" / "tall-grass" / "policy.onnx").write_bytes(b"x")
    assert default_policy(tmp_path)[0] == tmp_path / "models" / "tall-grass" / "policy.onnx"
    (tmp_path / "runs" / "dvc").mkdir(parents=True)
    dvc_policy = tmp_path / "runs" / "dvc" / "policy.onnx"
    _onnx_with_steps(dvc_policy, 40_000)
    path, why = default_policy(tmp_path)
    assert path == dvc_policy and "DVC" in why
    # a smoke-test training (the pipeline's default params) is skipped, and the reason given
    _onnx_with_steps(dvc_policy, 400)
    path, why = default_policy(tmp_path)
    assert path == tmp_path / "models" / "tall-grass" / "policy.onnx"
    assert "trained 400 steps" in why and "--policy" in why
    with pytest.raises(HexpipeError, match="no policy found"):
        default_policy(tmp_path / "empty")


def test_cli_deploy_without_policy_says_which(target, work, wheel, tmp_path, monkeypatch):
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    remote = tmp_path / "robot"
    result = CliRunner().invoke(app, ["deploy", *cli_ssh_args(target, remote), "--work-dir",
                                      str(work), "--wheel", str(wheel), "--dry-run"])
    assert result.exit_code == 0, result.output
    assert "no --policy given: deploying" in result.output and "policy.onnx" in result.output
    assert not remote.exists()


def test_probe_reads_the_robots_python_platform_and_glibc(target):
    import platform

    from hexpipe.stages.deploy import probe_robot

    found = probe_robot(target)
    assert found["platform"] == f"manylinux2014_{platform.machine()}"
    assert found["glibc"] == os.confstr("CS_GNU_LIBC_VERSION").split()[1]
    assert tuple(int(x) for x in found["python"].split(".")) >= (3, 8)
