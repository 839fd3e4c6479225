"""The gait rate at which the open-loop CPG walks the target speed: the baseline "tuned CPG +
heading hold, nothing learned" (docs/method.md "A tuned CPG with the heading hold";
scripts/tune_cpg_rate.py). numpy-free and simulator-free: `measure(rate_cpm) -> speed [m/s]` is
given (an open-loop `hexpipe eval` on screening seeds in the script).

Why a secant search: the tripod's forward speed is nearly proportional to its rate (stride
length per cycle about constant; low grass: 0.121 m/s at 60 cycles/min, 0.104 at 52), so the
first step from the nominal rate, N0 * v_tar / v(N0), lands within a few cycles/min and a secant
step or two through the measured points finishes; each measurement is 10 simulated episodes.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

from hexpipe.errors import HexpipeError

RATE_QUANTUM_CPM = 0.5  # rates are tried on a 0.5 cycles/min grid: about 1 mm/s of speed
# The search's sanity range [cycles/min]: wider than what a policy can command around the
# nominal 60 (30-90 at the shipped rate_span 0.5), so only a broken measurement reaches it.
RATE_BOUNDS_CPM = (20.0, 120.0)


def _on_grid(rate_cpm: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, round(rate_cpm / RATE_QUANTUM_CPM) * RATE_QUANTUM_CPM))


def tune_rate(measure: Callable[[float], float], nominal_cpm: float, v_tar_mps: float,
              tol_mps: float = 0.002, max_evals: int = 5,
              bounds_cpm: tuple[float, float] = RATE_BOUNDS_CPM) -> dict:
    """Search the rate whose measured speed is within `tol_mps` of `v_tar_mps`.

    Returns {"rate_cpm", "speed_mps", "tried": [[rate, speed], ...]} with the tried rate closest
    to the target (the first that meets the tolerance ends the search). Raises a one-line
    HexpipeError on a rate that walks nowhere (speed <= 0)."""
    if v_tar_mps <= 0 or tol_mps <= 0 or max_evals < 1:
        raise HexpipeError("tune_rate needs v_tar > 0, tol > 0 and max_evals >= 1")
    lo, hi = bounds_cpm
    tried: list[list[float]] = []

    def probe(rate: float) -> float:
        speed = float(measure(rate))
        tried.append([rate, speed])
        return speed

    rate = _on_grid(nominal_cpm, lo, hi)
    speed = probe(rate)
    while abs(speed - v_tar_mps) > tol_mps and len(tried) < max_evals:
        if len(tried) == 1 or tried[-1][1] == tried[-2][1]:  # proportional step
            if speed <= 0:
                raise HexpipeError(f"the open-loop CPG at {rate:g} cycles/min walks {speed:.3f} "
                                   "m/s: no rate to scale from")
            nxt = rate * v_tar_mps / speed
        else:  # secant through the last two measurements
            (r0, v0), (r1, v1) = tried[-2], tried[-1]
            nxt = r1 + (v_tar_mps - v1) * (r1 - r0) / (v1 - v0)
        nxt = _on_grid(nxt, lo, hi)
        if any(nxt == r for r, _ in tried):  # the grid cannot get closer
            break
        rate, speed = nxt, probe(nxt)
    best = min(tried, key=lambda rs: abs(rs[1] - v_tar_mps))
    return {"rate_cpm": best[0], "speed_mps": best[1], "tried": tried,
            "v_tar_mps": v_tar_mps, "tol_mps": tol_mps}


def config_at_rate(config: dict, rate_cpm: float) -> dict:
    """A model config's terrain and resolved env with the CPG at `rate_cpm` (nothing else
    changed): what `hexpipe eval --open-loop --config` reads."""
    env = copy.deepcopy(config["resolved_env"])
    env.setdefault("cpg", {})["rate_cpm"] = float(rate_cpm)
    return {"terrain": config["terrain"], "resolved_env": env}


def gait_nominal_rate_cpm(env: dict) -> float:
    """The rate of the env's gait preset (the tripod's 60 cycles/min): the paper's open-loop
    CPG, whatever `cpg.rate_cpm` a policy was trained on."""
    from hexpipe.cpg.gaits import get_gait

    return float(get_gait((env.get("cpg") or {}).get("gait", "tripod")).rate_cpm)


def env_rate_cpm(env: dict) -> float:
    """The nominal rate N0 an env's CPG runs (`cpg.rate_cpm`; the gait preset's where unset)."""
    rate = (env.get("cpg") or {}).get("rate_cpm")
    return gait_nominal_rate_cpm(env) if rate is None else float(rate)
