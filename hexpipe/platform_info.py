"""Where a result was computed: CPU model, Python and the numeric libraries' versions.

Why it is recorded: the open-loop CPG and the physics (numpy + MuJoCo) reproduce bit for bit on
any machine, but a policy's forward pass (torch, onnxruntime) picks its kernels by CPU (AVX2,
AVX-512, ...), so its actions can differ in the last bits from one CPU model to another, and a
20 s walk amplifies that into different trajectories (measured 2026-12-19: the same policy.zip
and seeds gave a low-grass mean reward of 3600.5 on an AMD EPYC with AVX-512 against the
committed 3608.0, while the open-loop metrics matched exactly). Exact reproduction of a policy's
metrics is therefore a claim about one platform; `same_platform` says whether it applies here.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata

PACKAGES = ("numpy", "mujoco", "torch", "stable_baselines3", "sb3_contrib", "onnxruntime",
            "gymnasium")


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def platform_info() -> dict:
    """CPU model, machine, Python version and the versions of PACKAGES (None: not installed);
    reads package metadata only (importing torch for its version would cost a second)."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"cpu": cpu_model(), "machine": platform.machine(),
            "python": ".".join(map(str, sys.version_info[:3])), "packages": versions}


def same_platform(recorded: dict | None) -> bool:
    """True when `recorded` (a `platform_info()` dict) is this machine's CPU model and versions."""
    if not recorded:
        return False
    here = platform_info()
    return (recorded.get("cpu") == here["cpu"] and recorded.get("machine") == here["machine"]
            and recorded.get("packages") == here["packages"])
