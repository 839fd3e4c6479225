"""Stage `deploy` (and `logs pull`): compose hexpipe.deploy into what the CLI runs.

`run(...)` builds the bundle under `work_dir/` (the wheel cache lives in `work_dir/wheels/`),
then deploys it, or only prints the plan (`dry_run`). `status`, `rollback` and `stop` act on
the robot alone. Every deploy writes `work_dir/deploy-<release>.json` beside its bundle: the
target, the runtime config and what happened, so a release on a robot traces back to its inputs.
"""

from __future__ import annotations

import time
from pathlib import Path

import yaml
from rich.console import Console

from hexpipe import jsonio
from hexpipe.deploy import release
from hexpipe.deploy.bundle import build_bundle
from hexpipe.deploy.target import DEFAULT_REMOTE_DIR, SshTarget, validate_remote_dir
from hexpipe.errors import HexpipeError


def _console() -> Console:
    return Console(stderr=True, highlight=False)


def load_runtime_overrides(path: Path | None) -> dict | None:
    if path is None:
        return None
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise HexpipeError(f"cannot read runtime config {path} ({exc}); pass a YAML file") \
            from None
    if not isinstance(data, dict):
        raise HexpipeError(f"runtime config {path} must be a YAML mapping")
    return data


def run(target: SshTarget, *, policy: Path | None, remote_dir: str = DEFAULT_REMOTE_DIR,
        work_dir: Path = Path("runs/deploy"), build_engine: bool = False, trtexec: str = "auto",
        start: bool = False, dry_run: bool = False, runtime_config: Path | None = None,
        calibration: Path | None = None, wheel: Path | None = None,
        bwlimit_kbps: int | None = None, setup: bool = False,
        robot_python: str = "3.8", robot_platform: str = "manylinux2014_aarch64",
        robot_glibc: str = "2.27", policies: Path | None = None,
        classifier: Path | None = None) -> dict:
    """Build the bundle for `policy` and deploy it to `target` (or print the plan).

    `setup`: also ship an offline wheelhouse for `robot_python` / `robot_platform` and make
    DIR/venv from it on the robot (hexpipe.deploy.wheelhouse, scripts/setup.sh)."""
    remote_dir = validate_remote_dir(remote_dir)
    console = _console()
    if (policies is None) != (classifier is None):
        raise HexpipeError("policy switching needs both --policies DIR and --classifier FILE")
    if classifier is not None:  # policy switching: policy.onnx is the first label's
        if policy is not None:
            raise HexpipeError("--policies/--classifier ship the policy set; drop --policy")
        from hexpipe.deploy.bundle import switching_policy

        policy = switching_policy(Path(policies), Path(classifier))
    if policy is None:
        policy, why = default_policy()
        console.print(f"no --policy given: deploying {policy} ({why})")
    overrides = load_runtime_overrides(runtime_config)
    wheelhouse = None
    if setup and "auto" in (robot_python, robot_platform, robot_glibc):
        found = probe_robot(target)
        robot_python = found["python"] if robot_python == "auto" else robot_python
        robot_platform = found["platform"] if robot_platform == "auto" else robot_platform
        robot_glibc = found["glibc"] if robot_glibc == "auto" else robot_glibc
        console.print(f"robot: Python {robot_python}, {robot_platform}, glibc {robot_glibc} "
                      "(read over ssh)")
    if setup:
        from hexpipe.deploy import wheel as wheel_mod
        from hexpipe.deploy.wheelhouse import build_wheelhouse

        with console.status(f"building the wheelhouse for Python {robot_python} on "
                            f"{robot_platform} (pip download)"):
            whl = Path(wheel) if wheel is not None else \
                wheel_mod.build_wheel(Path(work_dir) / "wheels")
            wheel = whl
            wheelhouse = build_wheelhouse(whl, Path(work_dir) / "wheelhouses", robot_python,
                                          robot_platform, robot_glibc)
    with console.status("building the bundle (policy, runtime config, wheel, manifest)"):
        bundle = build_bundle(Path(policy), Path(work_dir), Path(work_dir) / "wheels",
                              calibration=calibration, runtime_overrides=overrides, wheel=wheel,
                              wheelhouse=wheelhouse, policies=policies, classifier=classifier)
    console.print(f"bundle {bundle.name}: {len(bundle.files())} files in {bundle.path}")
    if dry_run:
        out = {"dry_run": True, "policy": str(policy), **release.plan(target, bundle, remote_dir)}
        if wheelhouse is not None:
            out["wheelhouse"] = str(bundle.path / "wheelhouse")
            out["setup"] = f"{remote_dir}/venv from the wheelhouse (Python {robot_python}, " \
                           f"{robot_platform}), pip --no-index, then `hexpipe run --help`"
        return out
    with console.status("deploying") as spinner:
        report = release.deploy_bundle(
            target, bundle, remote_dir, build_engine=build_engine, trtexec=trtexec, start=start,
            bwlimit_kbps=bwlimit_kbps, progress=lambda msg: spinner.update(msg),
            setup_python=f"python{robot_python}" if setup else None)
    report["policy"] = str(policy)
    report["bundle"] = str(bundle.path)
    report["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    report["runtime_config"] = yaml.safe_load((bundle.path / "runtime.yaml").read_text())
    Path(work_dir, f"deploy-{bundle.name}.json").write_text(jsonio.dumps(report, indent=1) + "\n")
    return report


def probe_robot(target: SshTarget) -> dict:
    """The robot's newest Python >= 3.8, wheel platform and glibc, read over ssh."""
    from hexpipe.deploy.remote import run_script

    res = run_script(target, "probe.sh", [])
    def version(v: str) -> tuple[int, ...]:
        return tuple(int(x) for x in v.split(".") if x.isdigit())

    pythons = res.all("python")
    if not pythons and version(res.get("python3") or "0.0") >= (3, 8):
        pythons = [res.get("python3")]
    if not pythons:
        raise HexpipeError(f"{target.describe()} has no Python >= 3.8 on PATH (JetPack 4.6: "
                           "sudo apt install python3.8 python3.8-venv); or pass --robot-python")
    machine = res.get("machine") or ""
    if machine not in ("aarch64", "x86_64", "armv7l"):
        raise HexpipeError(f"{target.describe()} is a {machine!r} machine; pass "
                           "--robot-platform")
    glibc = res.get("glibc") or "2.17"
    return {"python": max(pythons, key=version),
            "platform": f"manylinux2014_{machine}", "glibc": glibc}


def default_policy(root: Path = Path("."), terrain: str | None = None) -> tuple[Path, str]:
    """The pipeline's current policy: the DVC pipeline's export if there is one, else the
    shipped model of the default terrain. Returns (path, why)."""
    import yaml as _yaml

    params = {}
    if (root / "params.yaml").is_file():
        try:
            params = _yaml.safe_load((root / "params.yaml").read_text()) or {}
        except _yaml.YAMLError:
            params = {}
    terrain = terrain or _default_terrain(params)
    candidates = [(root / out, "the DVC pipeline's current output (dvc.yaml export stage)")
                  for out in _dvc_policy_outputs(root)]
    candidates.append((root / "models" / terrain / "policy.onnx",
                       f"the shipped model for the default terrain {terrain}"))
    skipped = []
    for path, why in candidates:
        if not path.is_file():
            continue
        steps = trained_steps(path)
        if steps is not None and steps < MIN_DEFAULT_STEPS and path != candidates[-1][0]:
            # The pipeline's own params_train.yaml trains a few hundred steps (a smoke test of
            # the stages); such a policy only stumbles, so it is never deployed by default.
            skipped.append(f"skipped {path}: trained {steps} steps (< {MIN_DEFAULT_STEPS}; "
                           "pass --policy to deploy it anyway)")
            continue
        return path, "; ".join([why, *skipped])
    raise HexpipeError(f"no policy found ({', '.join(str(p) for p, _ in candidates)}); pass "
                       "--policy policy.onnx or a model dir")


# Fewest training steps of a policy `deploy` picks without --policy (the shipped models train
# 45k-60k; the DVC pipeline's smoke-test params_train.yaml 400).
MIN_DEFAULT_STEPS = 10_000


def trained_steps(path: Path) -> int | None:
    """Training steps recorded in an exported policy's metadata (hexpipe.config.steps), or
    None when the file has none (not a hexpipe export, or unreadable)."""
    import json

    import onnx

    try:
        model = onnx.load(str(path), load_external_data=False)
    except Exception:  # noqa: BLE001 -- any unreadable file: no step count
        return None
    for prop in model.metadata_props:
        if prop.key == "hexpipe.config":
            try:
                steps = json.loads(prop.value).get("steps")
            except (ValueError, AttributeError):
                return None
            return int(steps) if isinstance(steps, (int, float)) else None
    return None


def _default_terrain(params: dict) -> str:
    """params.yaml's terrain.name (the pipeline's terrain), else rocky (the paper's)."""
    value = params.get("terrain")
    if isinstance(value, dict) and isinstance(value.get("name"), str):
        return value["name"]
    return "rocky"


def _dvc_policy_outputs(root: Path) -> list[str]:
    """policy.onnx outputs of the stages in dvc.yaml (the export stage), in file order."""
    import yaml as _yaml

    path = root / "dvc.yaml"
    if not path.is_file():
        return []
    try:
        stages = (_yaml.safe_load(path.read_text()) or {}).get("stages", {}) or {}
    except _yaml.YAMLError:
        return []
    outs = []
    for stage in stages.values():
        for out in (stage or {}).get("outs", []) or []:
            name = out if isinstance(out, str) else next(iter(out), "")
            if str(name).endswith("policy.onnx") and "${" not in str(name):
                outs.append(str(name))
    return outs


def status(target: SshTarget, remote_dir: str = DEFAULT_REMOTE_DIR) -> dict:
    return release.status(target, validate_remote_dir(remote_dir))


def rollback(target: SshTarget, remote_dir: str = DEFAULT_REMOTE_DIR) -> dict:
    return release.rollback(target, validate_remote_dir(remote_dir))


def stop(target: SshTarget, remote_dir: str = DEFAULT_REMOTE_DIR) -> dict:
    return release.runner(target, validate_remote_dir(remote_dir), "stop")


def logs_pull(target: SshTarget, remote_dir: str = DEFAULT_REMOTE_DIR,
              out: Path = Path("runs/robot-logs"), delete_remote: bool = False,
              settle_s: int = 10) -> dict:
    """Pull the robot's recordings into `out` (see hexpipe.deploy.logs_pull)."""
    from hexpipe.deploy.logs_pull import pull_logs

    console = _console()
    with console.status("pulling recordings") as spinner:
        return pull_logs(target, validate_remote_dir(remote_dir), Path(out),
                         delete_remote=delete_remote, settle_s=settle_s,
                         progress=lambda msg: spinner.update(msg))


def format_report(report: dict) -> str:
    """`key: value` lines for the terminal (lists joined)."""
    lines = []
    for key, value in report.items():
        if isinstance(value, list):
            value = ", ".join(str(v) for v in value) if value else "-"
        elif isinstance(value, dict):
            value = jsonio.dumps(value, sort_keys=True)
        lines.append(f"{key}: {value}")
    return "\n".join(lines)
