"""Deploy a bundle to the robot, report its state, roll back, and drive the runner.

Deploy, step by step (each a fixed script in scripts/, or rsync):
  1. prepare    make DIR/{releases,logs,run,engines}; learn the live release
  2. copy       rsync into DIR/releases/.incoming-<name>/ (resumable: --partial; an interrupted
                copy leaves only that staging dir, which the next deploy continues)
  3. activate   `sha256sum -c` on the robot, rename staging -> releases/<name>, then switch
                `current` with one rename; `previous` keeps the old one for --rollback
  4. engine     optional: trtexec on the robot + parity against the bundle's saved outputs
  5. start      optional: (re)start the runner on the new release
The same bundle again is a no-op: nothing is copied, nothing switches.
"""

from __future__ import annotations

import re
import subprocess
from collections.abc import Callable

from hexpipe.deploy.bundle import Bundle
from hexpipe.deploy.remote import run_script, ssh_failure_message
from hexpipe.deploy.target import SshTarget
from hexpipe.errors import HexpipeError

Progress = Callable[[str], None]
RSYNC_IO_TIMEOUT_S = 60


def _quiet(_: str) -> None:
    pass


def rsync_argv(target: SshTarget, src_dir: str, remote_path: str,
               bwlimit_kbps: int | None = None) -> list[str]:
    """rsync of a local folder's content into a remote folder (partial files kept)."""
    argv = ["rsync", "-rltp", "--partial", "--delete", "--chmod=Dgo-w,Fgo-w",
            f"--timeout={RSYNC_IO_TIMEOUT_S}", "--stats", "-e", target.rsync_shell()]
    if bwlimit_kbps:
        argv.append(f"--bwlimit={int(bwlimit_kbps)}")
    return [*argv, src_dir.rstrip("/") + "/", target.rsync_path(remote_path.rstrip("/") + "/")]


def run_rsync(target: SshTarget, argv: list[str], input_text: str | None = None,
              ok_codes: tuple[int, ...] = (0,)) -> str:
    """Run rsync; a failure becomes one HexpipeError line. Returns rsync's stdout (--stats).

    `ok_codes`: exit codes the caller checks file by file itself (23 partial, 24 vanished).
    """
    try:
        proc = subprocess.run(argv, check=False, capture_output=True, text=True, input=input_text,
                              stdin=None if input_text is not None else subprocess.DEVNULL)
    except FileNotFoundError as exc:
        raise HexpipeError("rsync is not installed here; install rsync (and on the robot)") \
            from exc
    if proc.returncode in ok_codes:
        return proc.stdout
    if any(m in proc.stderr for m in ("Host key verification failed", "Permission denied",
                                      "Could not resolve hostname", "Connection refused")):
        raise HexpipeError(ssh_failure_message(target, proc.stderr))
    tail = [line for line in proc.stderr.strip().splitlines() if line.strip()][-2:]
    raise HexpipeError(f"rsync to {target.describe()} failed (exit {proc.returncode}: "
                       f"{' | '.join(tail)}); run the same command again to resume")


def plan(target: SshTarget, bundle: Bundle, remote_dir: str) -> dict:
    """What a deploy would do (for --dry-run): nothing here touches the robot."""
    dest = f"{remote_dir}/releases/.incoming-{bundle.name}"
    return {"target": target.describe(), "remote_dir": remote_dir, "release": bundle.name,
            "manifest_sha256": bundle.manifest_sha256, "bundle": str(bundle.path),
            "files": bundle.files(),
            "ssh": target.ssh_argv("<fixed script from hexpipe/deploy/scripts>"),
            "rsync": rsync_argv(target, str(bundle.path), dest)}


def deploy_bundle(target: SshTarget, bundle: Bundle, remote_dir: str, *,
                  build_engine: bool = False, trtexec: str = "auto", start: bool = False,
                  bwlimit_kbps: int | None = None, progress: Progress = _quiet,
                  setup_python: str | None = None) -> dict:
    """Copy, verify and activate `bundle` on the robot; return what happened."""
    report: dict = {"target": target.describe(), "remote_dir": remote_dir,
                    "release": bundle.name, "manifest_sha256": bundle.manifest_sha256}
    progress(f"connecting to {target.describe()}")
    prep = run_script(target, "prepare.sh", [remote_dir, bundle.name])
    report["remote_dir_resolved"] = prep.get("remote_dir")
    report["was_live"] = prep.get("current") or None
    present = prep.get("present_manifest_sha256") == bundle.manifest_sha256
    if present and prep.get("current") == bundle.name:
        report["action"] = "unchanged"
        progress(f"release {bundle.name} is already live: nothing to copy or switch")
    else:
        if present:
            progress(f"release {bundle.name} is already on the robot: not copying it again")
            report["copied"] = False
        else:
            progress(f"copying bundle {bundle.name}")
            stats = run_rsync(target, rsync_argv(
                target, str(bundle.path), f"{remote_dir}/releases/.incoming-{bundle.name}",
                bwlimit_kbps))
            report["copied"] = True
            report["bytes_sent"] = rsync_stat(stats, "Total bytes sent")
        progress("verifying on the robot and switching current")
        act = run_script(target, "activate.sh",
                         [remote_dir, bundle.name, bundle.manifest_sha256], check=False)
        if act.returncode != 0:
            bad = "; ".join(act.all("bad_file")[:5])
            why = act.get("error") or f"manifest check failed ({bad})"
            raise HexpipeError(f"release {bundle.name} did not verify on {target.describe()}: "
                               f"{why}; the previous release stays live. Deploy again to "
                               "re-copy it")
        report["action"] = "activated"
        report["switched"] = act.get("switched")
    if setup_python:
        progress(f"installing the venv on the robot from the wheelhouse ({setup_python})")
        res = run_script(target, "setup.sh", [remote_dir, bundle.name, setup_python],
                         timeout_s=1800)
        report["setup"] = {k: res.get(k) for k in ("venv", "python", "hexpipe", "check")}
    if build_engine:
        progress("building the TensorRT engine on the robot (trtexec)")
        report["engine"] = engine(target, remote_dir, trtexec)
    if start:
        progress("starting the runner")
        report["runner"] = start_runner(target, remote_dir, restart=report["action"] != "unchanged")
    return report


def rsync_stat(stats: str, label: str) -> int | None:
    """One number from rsync --stats output (e.g. 'Total bytes sent: 1,234')."""
    found = re.search(rf"^{re.escape(label)}:\s*([\d,]+)", stats, re.MULTILINE)
    return int(found.group(1).replace(",", "")) if found else None


def engine(target: SshTarget, remote_dir: str, trtexec: str = "auto") -> dict:
    """Build and parity-check a TensorRT engine of the live release on the robot."""
    res = run_script(target, "build_engine.sh", [remote_dir, trtexec], timeout_s=1800,
                     check=False)
    out = {"parity": res.get("parity"), "max_abs_err": res.get("parity_max_abs_err"),
           "atol": res.get("parity_atol"), "engine": res.get("engine")}
    if res.returncode != 0:
        raise HexpipeError(f"engine build on {target.describe()} failed: "
                           f"{res.get('error', 'no message')}"
                           + (f" (max abs err {out['max_abs_err']}, atol {out['atol']})"
                              if out["max_abs_err"] else ""))
    return out


def runner(target: SshTarget, remote_dir: str, action: str) -> dict:
    """start | stop | status of the runner on the robot."""
    res = run_script(target, "runner_ctl.sh", [remote_dir, action])
    return {k: res.get(k) for k in ("runner", "runner_kind", "runner_pid", "runner_release")
            if res.get(k) is not None}


def start_runner(target: SshTarget, remote_dir: str, restart: bool = True) -> dict:
    """Start the runner; a runner already up is restarted (on a new release) or left alone."""
    now = runner(target, remote_dir, "status")
    if now.get("runner") == "up":
        if not restart:
            return {**now, "note": "already running this release"}
        runner(target, remote_dir, "stop")
    return runner(target, remote_dir, "start")


def status(target: SshTarget, remote_dir: str) -> dict:
    """The live release, whether its files still match its manifest, and the runner."""
    res = run_script(target, "status.sh", [remote_dir])
    report = {"target": target.describe(), "remote_dir": remote_dir,
              "live": None if res.get("live") in (None, "none") else res.get("live"),
              "previous": res.get("previous") or None,
              "manifest": res.get("manifest"), "bad_files": res.all("bad_file"),
              "extra_files": res.all("extra_file"), "engine": res.get("engine"),
              "runner": res.get("runner", "down"), "runner_kind": res.get("runner_kind"),
              "runner_pid": res.get("runner_pid"), "runner_release": res.get("runner_release")}
    report["ok"] = bool(report["live"]) and report["manifest"] == "ok" \
        and not report["extra_files"]
    return report


def rollback(target: SshTarget, remote_dir: str) -> dict:
    """Make the previous release live again (verified first)."""
    res = run_script(target, "rollback.sh", [remote_dir], check=False)
    if res.returncode != 0:
        why = res.get("error") or "; ".join(res.all("bad_file")[:5]) or "no message"
        raise HexpipeError(f"rollback on {target.describe()} failed: {why}; "
                           "the live release is unchanged")
    return {"live": res.get("current"), "previous": res.get("previous")}
