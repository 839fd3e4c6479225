"""Run the fixed scripts of `hexpipe/deploy/scripts/` on the robot.

A script travels as the `bash -c` argument of one ssh command, its arguments after it, and the
whole command line is built with `shlex.join`: no user input is ever pasted into shell text.
Scripts answer in `key=value` lines (see scripts/common.sh).
"""

from __future__ import annotations

import shlex
import subprocess
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from hexpipe.deploy.target import SshTarget
from hexpipe.errors import HexpipeError

SSH_FAILED = 255  # ssh's own exit status: could not connect, authenticate or verify the host


def script_text(name: str) -> str:
    """The text of one script in hexpipe/deploy/scripts/."""
    try:
        if hasattr(resources, "files"):
            return (resources.files("hexpipe.deploy") / "scripts" / name).read_text()
        return (Path(__file__).resolve().parent / "scripts" / name).read_text()  # Python 3.8
    except FileNotFoundError:
        raise HexpipeError(f"hexpipe/deploy/scripts/{name} is missing from this install "
                           "(package data); reinstall hexpipe from its source tree") from None


def remote_command(name: str, args: list[str]) -> str:
    """The shell command line that runs script `name` (with common.sh) on the robot."""
    body = script_text("common.sh") + "\n" + script_text(name)
    return shlex.join(["bash", "-c", body, f"hexpipe-{name}", *[str(a) for a in args]])


@dataclass
class RemoteResult:
    """What a remote script said: its exit status and its `key=value` lines, in order."""

    returncode: int
    pairs: list[tuple[str, str]] = field(default_factory=list)
    stdout: str = ""
    stderr: str = ""

    def get(self, key: str, default: str | None = None) -> str | None:
        """The last value given for `key`."""
        values = self.all(key)
        return values[-1] if values else default

    def all(self, key: str) -> list[str]:
        return [v for k, v in self.pairs if k == key]


def parse_pairs(text: str) -> list[tuple[str, str]]:
    pairs = []
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep and key and key.replace("_", "").isalnum():
            pairs.append((key, value))
    return pairs


def host_key_hint(target: SshTarget, stderr: str) -> str:
    """Exactly how to trust the robot's host key (unknown) or what to check (changed)."""
    port = target.port or 22
    name = target.host if port == 22 else f"[{target.host}]:{port}"
    known = str(target.known_hosts) if target.known_hosts else "~/.ssh/known_hosts"
    if "CHANGED" in stderr or "differs from the key" in stderr:
        return (f"the robot's host key CHANGED (reinstalled robot, or someone in between): check "
                f"it on the robot (`ssh-keygen -lf /etc/ssh/ssh_host_ed25519_key.pub`), then "
                f"`ssh-keygen -f {known} -R '{name}'` and add the new key")
    return (f"the robot's host key is not known yet: add it with "
            f"`ssh-keyscan -p {port} {target.host} >> {known}` (compare `ssh-keygen -lf {known}`"
            f" with `ssh-keygen -lf /etc/ssh/ssh_host_ed25519_key.pub` on the robot), or run "
            f"again with --accept-new-host-key to trust it on first contact")


def ssh_failure_message(target: SshTarget, stderr: str) -> str:
    """A one-line explanation of an ssh failure (exit status 255)."""
    last = [line for line in stderr.strip().splitlines() if line.strip()]
    detail = last[-1] if last else "no message"
    hint = "check the host, the user, the key and known_hosts"
    if "Host key verification failed" in stderr or "host key" in stderr.lower():
        hint = host_key_hint(target, stderr)
    elif "Permission denied" in stderr:
        hint = "the key was refused: pass --identity KEY or add the key to the robot"
    return f"ssh to {target.describe()} failed ({detail}); {hint}"


def run_script(target: SshTarget, name: str, args: list[str], timeout_s: float = 120.0,
               check: bool = True) -> RemoteResult:
    """Run script `name` on the robot; ssh failures and (with `check`) script errors raise."""
    argv = target.ssh_argv(remote_command(name, args))
    try:
        proc = subprocess.run(argv, check=False, capture_output=True, text=True, timeout=timeout_s,
                              stdin=subprocess.DEVNULL)
    except FileNotFoundError as exc:
        raise HexpipeError("ssh is not installed here; install openssh-client") from exc
    except subprocess.TimeoutExpired as exc:
        raise HexpipeError(f"{name} on {target.describe()} took over {timeout_s:.0f} s; "
                           "check the connection and try again") from exc
    result = RemoteResult(proc.returncode, parse_pairs(proc.stdout), proc.stdout, proc.stderr)
    if proc.returncode == SSH_FAILED:
        raise HexpipeError(ssh_failure_message(target, proc.stderr))
    if check and proc.returncode != 0:
        error = result.get("error") or (proc.stderr.strip().splitlines() or ["no message"])[-1]
        raise HexpipeError(f"{name[:-3] if name.endswith('.sh') else name} failed on {target.describe()}: {error}")
    return result
