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
        bwlimit_kbps: int | None = None) -> dict:
    """Build the bundle for `policy` and deploy it to `target` (or print the plan)."""
    remote_dir = validate_remote_dir(remote_dir)
    if policy is None:
        raise HexpipeError("deploy needs --policy MODEL_DIR or --policy policy.onnx "
                           "(or --status / --rollback / --stop)")
    console = _console()
    overrides = load_runtime_overrides(runtime_config)
    with console.status("building the bundle (policy, runtime config, wheel, manifest)"):
        bundle = build_bundle(Path(policy), Path(work_dir), Path(work_dir) / "wheels",
                              calibration=calibration, runtime_overrides=overrides, wheel=wheel)
    console.print(f"bundle {bundle.name}: {len(bundle.files())} files in {bundle.path}")
    if dry_run:
        return {"dry_run": True, **release.plan(target, bundle, remote_dir)}
    with console.status("deploying") as spinner:
        report = release.deploy_bundle(
            target, bundle, remote_dir, build_engine=build_engine, trtexec=trtexec, start=start,
            bwlimit_kbps=bwlimit_kbps, progress=lambda msg: spinner.update(msg))
    report["bundle"] = str(bundle.path)
    report["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    report["runtime_config"] = yaml.safe_load((bundle.path / "runtime.yaml").read_text())
    Path(work_dir, f"deploy-{bundle.name}.json").write_text(jsonio.dumps(report, indent=1) + "\n")
    return report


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
