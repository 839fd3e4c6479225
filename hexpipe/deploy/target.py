"""The robot's ssh address, validated before anything runs, and the ssh/rsync argument lists.

Validation is strict on purpose: a host, user or remote path reaches a remote shell, so anything
outside a conservative character set is refused with a message instead of being quoted around.
Host-key checking stays on (`StrictHostKeyChecking=yes`); with `known_hosts` the keys are checked
against that file instead of ~/.ssh/known_hosts. BatchMode means no password or passphrase
prompt can hang a deploy. Everything else (aliases, jump hosts, keys) comes from ~/.ssh/config.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

from hexpipe.errors import HexpipeError

# Hostnames, ssh_config aliases and IPv4 (letters, digits, '.', '-', '_'; no leading '-').
_HOST_RE = re.compile(r"^[A-Za-z0-9_](?:[A-Za-z0-9_.-]{0,251}[A-Za-z0-9_])?$")
_IPV6_RE = re.compile(r"^[0-9A-Fa-f:.]+$")
_USER_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,31}$")
_REMOTE_DIR_RE = re.compile(r"^[A-Za-z0-9_./+-]+$")

DEFAULT_REMOTE_DIR = "hexpipe"  # relative: inside the remote user's home


def validate_host(host: str) -> str:
    """A hostname, alias, IPv4 or IPv6 address; anything else is refused."""
    if _HOST_RE.match(host) or (":" in host and _IPV6_RE.match(host)):
        return host
    raise HexpipeError(
        f"refusing host {host!r}: use a hostname, an ~/.ssh/config alias or an IP address "
        "(letters, digits, '.', '-', '_')")


def validate_user(user: str) -> str:
    if _USER_RE.match(user):
        return user
    raise HexpipeError(f"refusing user {user!r}: use a plain login name (letters, digits, '._-')")


def validate_port(port: int) -> int:
    if 1 <= int(port) <= 65535:
        return int(port)
    raise HexpipeError(f"refusing port {port}: use 1..65535")


def validate_remote_dir(path: str) -> str:
    """A remote directory: absolute, or relative to the remote home (`~/x` means `x`)."""
    raw = path
    path = path[2:] if path.startswith("~/") else path
    path = path.rstrip("/") or path
    parts = [p for p in path.split("/") if p not in ("", ".")]
    if (not _REMOTE_DIR_RE.match(path) or path.startswith("-") or ".." in parts or not parts):
        raise HexpipeError(
            f"refusing remote dir {raw!r}: use an absolute path or one relative to the robot "
            "user's home, of letters, digits and '._/+-', without '..'")
    return ("/" if path.startswith("/") else "") + "/".join(parts)


def _existing_file(path: Path | None, what: str) -> Path | None:
    if path is None:
        return None
    path = Path(path).expanduser()
    if not path.is_file():
        raise HexpipeError(f"{what} {path} does not exist; pass an existing file")
    return path.resolve()


@dataclass(frozen=True)
class SshTarget:
    """Where the robot is. Build it with `SshTarget.create` (validates every field)."""

    host: str
    user: str | None = None
    port: int | None = None
    identity: Path | None = None
    known_hosts: Path | None = None
    connect_timeout_s: int = 10
    accept_new_host_key: bool = False  # trust on first use (ssh accept-new); changed keys fail

    @classmethod
    def create(cls, host: str, user: str | None = None, port: int | None = None,
               identity: Path | None = None, known_hosts: Path | None = None,
               connect_timeout_s: int = 10, accept_new_host_key: bool = False) -> SshTarget:
        """Validate and build; `host` may be `user@host`."""
        if "@" in host:
            at_user, host = host.rsplit("@", 1)
            if user is not None and user != at_user:
                raise HexpipeError(f"--user {user} and {at_user}@{host} disagree; give one")
            user = at_user
        return cls(host=validate_host(host),
                   user=validate_user(user) if user is not None else None,
                   port=validate_port(port) if port is not None else None,
                   identity=_existing_file(identity, "identity file"),
                   known_hosts=_existing_file(known_hosts, "known-hosts file"),
                   connect_timeout_s=int(connect_timeout_s),
                   accept_new_host_key=bool(accept_new_host_key))

    def ssh_options(self) -> list[str]:
        """ssh options without the host (also the `-e` command rsync runs)."""
        checking = "accept-new" if self.accept_new_host_key else "yes"
        opts = ["ssh", "-o", "BatchMode=yes", "-o", f"StrictHostKeyChecking={checking}",
                "-o", f"ConnectTimeout={self.connect_timeout_s}",
                "-o", "ServerAliveInterval=5", "-o", "ServerAliveCountMax=3"]
        if self.known_hosts is not None:
            opts += ["-o", f"UserKnownHostsFile={self.known_hosts}"]
        if self.identity is not None:
            opts += ["-i", str(self.identity), "-o", "IdentitiesOnly=yes"]
        if self.port is not None:
            opts += ["-p", str(self.port)]
        if self.user is not None:
            opts += ["-l", self.user]
        return opts

    def ssh_argv(self, remote_command: str) -> list[str]:
        """ssh argv running one already-quoted command string on the robot; stdin unused."""
        return [*self.ssh_options(), "-n", "--", self.host, remote_command]

    def rsync_shell(self) -> str:
        """The `rsync -e` value: rsync splits it on spaces and honours single quotes."""
        return shlex.join(self.ssh_options())

    def rsync_path(self, remote_path: str) -> str:
        """`host:path` for rsync (IPv6 in brackets); the path was validated by the caller."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{host}:{remote_path}"

    def describe(self) -> str:
        who = f"{self.user}@" if self.user else ""
        port = f":{self.port}" if self.port else ""
        return f"{who}{self.host}{port}"
