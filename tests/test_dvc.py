"""The DVC pipeline (dvc.yaml, params*.yaml, dvc.lock).

Fast tests: dvc.yaml's stages call only existing hexpipe commands and options (parsed by the real
CLI's click parser, so a renamed or removed option fails here), every `${...}` and every tracked
parameter exists, the params files pass hexpipe's own validation, dvc.lock matches dvc.yaml and the
params, and git ignores the outputs but not what DVC needs.

Slow test: `dvc repro` in a temporary copy of this checkout, the outputs, a no-op second repro,
and `dvc status` naming exactly what changed.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = re.compile(r"\$\{([^}]+)\}")
OUT_ROOT = "runs/dvc/"


def _load(name: str):
    return yaml.safe_load((ROOT / name).read_text())


def _lookup(params: dict, dotted: str):
    value = params
    for key in dotted.strip().split("."):
        if not isinstance(value, dict) or key not in value:
            raise KeyError(dotted)
        value = value[key]
    return value


def _resolve(cmd: str, params: dict) -> str:
    """The command as DVC runs it: `${a.b}` from params.yaml (DVC's default vars)."""

    def one(m):
        try:
            return str(_lookup(params, m.group(1)))
        except KeyError:
            raise AssertionError(f"dvc.yaml uses ${{{m.group(1)}}}, which params.yaml lacks") from None

    return TEMPLATE.sub(one, cmd)


def _stages() -> dict:
    return _load("dvc.yaml")["stages"]


def _out_paths(stage: dict) -> list[str]:
    paths = []
    for kind in ("outs", "metrics", "plots"):
        for entry in stage.get(kind, []):
            paths.append(next(iter(entry)) if isinstance(entry, dict) else entry)
    return paths


def _tracked_params(stage: dict) -> tuple[list[str], list[str]]:
    """(dotted keys of params.yaml, other params files tracked whole)."""
    keys, files = [], []
    for entry in stage.get("params", []):
        if isinstance(entry, dict):
            (path, sub), = entry.items()
            assert sub is None, f"{path}: track the whole file (nothing after the colon)"
            files.append(path)
        else:
            keys.append(entry)
    return keys, files


def test_stage_commands_parse_with_the_real_cli():
    import typer.main

    from hexpipe import options
    from hexpipe.cli import app
    from hexpipe.errors import HexpipeError

    group = typer.main.get_command(app)
    params = _load("params.yaml")
    for name, stage in _stages().items():
        argv = shlex.split(_resolve(stage["cmd"], params))
        assert argv[0] == "hexpipe", f"stage {name}: runs {argv[0]!r}, not a hexpipe command"
        cmd, i = group, 1
        while hasattr(cmd, "commands"):  # a group: `hexpipe robot scan`, `hexpipe logs pull`
            assert argv[i] in cmd.commands, f"stage {name}: no command `hexpipe {argv[i]}`"
            cmd, i = cmd.commands[argv[i]], i + 1
        try:
            # Parses every option and argument with the CLI's own types.
            ctx = cmd.make_context(argv[i - 1], argv[i:])
        except Exception as exc:  # typer's (vendored) click UsageError: unknown option, bad type
            if not hasattr(exc, "format_message"):
                raise
            raise AssertionError(f"stage {name}: `{' '.join(argv)}`: {exc.format_message()}") from None
        # ... and the documented ranges the CLI checks before it runs (hexpipe/options.py).
        command = " ".join(argv[1:i])
        given = {opt: ctx.params[p.name] for p in cmd.params for opt in p.opts
                 if opt in argv and opt in options.RANGES.get(command, {})}
        try:
            options.check(command, given)
        except HexpipeError as exc:
            raise AssertionError(f"stage {name}: {exc}") from None


def test_params_deps_and_outs_exist():
    params = _load("params.yaml")
    stages = _stages()
    used = set()
    outs_before: list[str] = []
    for name, stage in stages.items():
        for m in TEMPLATE.finditer(stage["cmd"]):
            used.add(m.group(1).split(".")[0])
        keys, files = _tracked_params(stage)
        for key in keys:
            try:
                _lookup(params, key)
            except KeyError:
                raise AssertionError(f"stage {name} tracks param {key!r}, not in params.yaml") from None
            used.add(key.split(".")[0])
        for f in files:
            assert (ROOT / f).is_file(), f"stage {name} tracks params file {f}, which is missing"
            assert f in stage["cmd"], f"stage {name} tracks {f} but its command does not read it"
        # Every value the command reads from params.yaml is tracked, so changing it reruns it.
        for m in TEMPLATE.finditer(stage["cmd"]):
            key = m.group(1).strip()
            assert any(key == k or key.startswith(k + ".") for k in keys), \
                f"stage {name} reads ${{{key}}} but does not list it under params"
        for dep in stage.get("deps", []):
            if dep.startswith(OUT_ROOT):
                assert any(dep == o or dep.startswith(o.rstrip("/") + "/") for o in outs_before), \
                    f"stage {name} depends on {dep}, which no earlier stage writes"
            else:
                assert (ROOT / dep).exists(), f"stage {name} depends on {dep}, which is missing"
        for out in _out_paths(stage):
            assert out.startswith(OUT_ROOT), f"stage {name} writes {out} outside {OUT_ROOT}"
        outs_before += _out_paths(stage)
    assert not set(params) - used, f"params.yaml sections no stage uses: {set(params) - used}"


def test_params_files_pass_hexpipe_validation():
    from hexpipe.config import load_yaml
    from hexpipe.learn.trainer import resolve_train_config
    from hexpipe.sweep.spec import load_sweep

    params = _load("params.yaml")
    cfg = resolve_train_config({"terrain": params["terrain"]["name"]},
                               load_yaml(ROOT / "params_train.yaml"))
    assert cfg.eval_every <= cfg.steps, "the tiny training must evaluate (the dvc plot)"
    spec = load_sweep(load_yaml(ROOT / "params_sweep.yaml"), "params_sweep.yaml")
    assert spec.base["steps"] >= spec.base["eval_every"]


def test_dvc_lock_matches_dvc_yaml_and_params():
    """dvc.lock records the commands and parameter values of dvc.yaml as committed: a change to
    dvc.yaml or params*.yaml without `make pipeline` (which rewrites dvc.lock) fails here."""
    lock = _load("dvc.lock")["stages"]
    params = _load("params.yaml")
    stages = _stages()
    assert set(lock) == set(stages), "dvc.lock and dvc.yaml name different stages"
    for name, stage in stages.items():
        assert " ".join(lock[name]["cmd"].split()) == _resolve(stage["cmd"], params), \
            f"dvc.lock: stage {name}'s command is stale; run `make pipeline` and commit dvc.lock"
        keys, files = _tracked_params(stage)
        locked = lock[name].get("params", {})
        for key in keys:
            in_lock = locked.get("params.yaml", {})  # a dotted key is stored as one flat key
            in_lock = in_lock[key] if key in in_lock else _lookup(in_lock, key)
            assert in_lock == _lookup(params, key), \
                f"dvc.lock: stage {name}'s param {key} is stale; run `make pipeline`"
        for f in files:
            assert locked.get(f) == _load(f), f"dvc.lock: stage {name}'s {f} is stale"
        locked_deps = {d["path"] for d in lock[name].get("deps", [])}
        assert locked_deps == set(stage.get("deps", [])), f"dvc.lock: stage {name}'s deps differ"


def test_git_ignores_outputs_not_dvc_config():
    if not (ROOT / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout")

    def ignored(path: str) -> bool:
        r = subprocess.run(["git", "check-ignore", "-q", "--no-index", path], cwd=ROOT)
        assert r.returncode in (0, 1), r
        return r.returncode == 0

    for stage in _stages().values():
        for out in _out_paths(stage):
            assert ignored(out), f"{out} (a DVC output) is not git-ignored"
    for path in (".dvc/cache/files/md5/00/x", ".dvc/tmp/x", ".dvc/config.local", "dvc_plots/x"):
        assert ignored(path), f"{path} must be git-ignored"
    for path in (".dvc/config", ".dvcignore", "dvc.yaml", "dvc.lock", "params.yaml",
                 "params_train.yaml", "params_sweep.yaml"):
        assert not ignored(path), f"{path} must be committed, but git ignores it"
    tracked = subprocess.run(["git", "ls-files", ".dvc/config", "dvc.lock", ".dvcignore"],
                             cwd=ROOT, capture_output=True, text=True).stdout.split()
    assert sorted(tracked) == [".dvc/config", ".dvcignore", "dvc.lock"]


# ---------------------------------------------------------------- dvc repro (slow)

def _dvc_binary() -> str | None:
    bindir = str(Path(sys.executable).parent)
    return shutil.which("dvc", path=os.pathsep.join([bindir, os.environ.get("PATH", "")]))


def _copy_checkout(dst: Path) -> None:
    """The working tree as git sees it (tracked + untracked, not ignored) -> a new git repo."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    subprocess.run([*git, "add", "-A"], cwd=dst, check=True)
    subprocess.run([*git, "commit", "-qm", "copy"], cwd=dst, check=True)


def _status(dvc: str, cwd: Path, env: dict) -> dict:
    r = subprocess.run([dvc, "status", "--json"], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout or "{}")


def _changes(status: dict) -> dict[str, set[str]]:
    """{stage: {"changed deps: PATH", "changed deps: params.yaml:KEY", "changed outs: PATH",
    "changed command", ...}} from `dvc status --json`."""
    out: dict[str, set[str]] = {}
    for stage, items in status.items():
        for item in items:
            if isinstance(item, str):
                out.setdefault(stage, set()).add(item)
                continue
            for kind, paths in item.items():
                for path, state in paths.items():
                    keys = [f"{path}:{k}" for k in state] if isinstance(state, dict) else [path]
                    out.setdefault(stage, set()).update(f"{kind}: {k}" for k in keys)
    return out


@pytest.mark.slow
@pytest.mark.timeout(2400)  # ~2 min alone; 10+ min on a machine loaded by other training jobs
def test_dvc_repro_tiny_pipeline(tmp_path):
    dvc = _dvc_binary()
    if dvc is None:
        pytest.skip("dvc is not installed (it is in the dev extra: pip install -e '.[dev]')")
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    repo = tmp_path / "repo"
    repo.mkdir()
    _copy_checkout(repo)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = str(repo)  # the copy's code (an editable install would point here)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # __pycache__ must not change the code deps' hashes
    env["MUJOCO_GL"] = env.get("MUJOCO_GL", "egl")

    # A fresh copy: the committed dvc.lock matches the code and params, only outputs are missing.
    stale = {stage: {c for c in changes if not c.endswith(tuple(_all_outs()))}
             for stage, changes in _changes(_status(dvc, repo, env)).items()}
    stale = {s: c for s, c in stale.items() if c}
    assert not stale, (f"dvc.lock is stale against this checkout: {stale}; run `make pipeline` "
                       "and commit dvc.lock")

    r = subprocess.run([dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True,
                       timeout=2000)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert sum(line.startswith("Running stage") for line in r.stdout.splitlines()) == len(_stages())

    out = repo / "runs" / "dvc"
    params = yaml.safe_load((repo / "params.yaml").read_text())
    train_params = yaml.safe_load((repo / "params_train.yaml").read_text())
    # each output carries the config that produced it
    terrain = yaml.safe_load((out / "terrain" / "terrain.yaml").read_text())
    assert (terrain["terrain"], terrain["seed"]) == (params["terrain"]["name"],
                                                     params["terrain"]["seed"])
    assert (out / "terrain" / "scene.xml").is_file()
    index = json.loads((out / "randomization" / "index.json").read_text())
    assert index["n"] == params["randomize"]["n"] and len(index["sets"]) == index["n"]
    run_cfg = yaml.safe_load((out / "train" / "config.yaml").read_text())
    assert run_cfg["steps"] == train_params["steps"] and run_cfg["terrain"] == terrain["terrain"]
    assert (out / "train" / "model.zip").is_file()
    evals = (out / "train" / "evaluations.csv").read_text().splitlines()
    assert len(evals) == 1 + train_params["steps"] // train_params["eval_every"]
    onnx_meta = json.loads((out / "policy.onnx.json").read_text())
    assert onnx_meta["parity"] and "config_yaml" in onnx_meta
    metrics = json.loads((out / "eval" / "metrics.json").read_text())
    assert metrics["episodes"] == params["eval"]["episodes"]
    assert metrics["config"]["episode_s"] == params["eval"]["episode_s"]
    summary = json.loads((out / "run.summary.json").read_text())
    assert summary["config"]["config"]["duration_s"] == params["run"]["duration_s"]
    assert (out / "run.mcap").stat().st_size > 0
    compare = json.loads((out / "compare" / "metrics.json").read_text())
    assert compare["input"]["path"] == "runs/dvc/run.mcap" and compare["joints"]
    calib = json.loads((out / "calibrate" / "calibration.json").read_text())
    assert calib["fit"] == ["kp_hip", "kp_knee", "kp_ankle", "delay"]
    assert len(calib["windows"]) <= params["calibrate"]["max_windows"]
    assert (out / "calibrate" / "calibration.yaml").is_file()
    assert yaml.safe_load((out / "sweep" / "sweep.yaml").read_text())["grid"] == \
        yaml.safe_load((repo / "params_sweep.yaml").read_text())["grid"]
    rows = (out / "sweep" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 and (out / "sweep" / "curves.png").is_file()

    # nothing changed -> up to date, and a second repro runs nothing
    assert _status(dvc, repo, env) == {}
    r = subprocess.run([dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Running stage" not in r.stdout
    assert "Data and pipelines are up to date." in r.stdout

    # a code change and a parameter change: status names exactly those and their stages
    with open(repo / "hexpipe" / "stages" / "eval.py", "a") as f:
        f.write("\n# changed\n")
    text = (repo / "params.yaml").read_text().replace("max_nfev: 4", "max_nfev: 5")
    (repo / "params.yaml").write_text(text)
    changes = _changes(_status(dvc, repo, env))
    assert changes == {"eval": {"changed deps: hexpipe/stages/eval.py"},
                       "calibrate": {"changed deps: params.yaml:calibrate",
                                     "changed command"}}, changes


def _all_outs() -> list[str]:
    return [o for stage in _stages().values() for o in _out_paths(stage)]
