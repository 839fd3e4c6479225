"""Stage `hexpipe cpg`: run the CPG open loop, write joint references, a plot and the numbers.

Outputs (all next to ``out``):
- ``<out>.csv``: column ``t`` [s] then the 18 joint references [rad] in JOINT_NAMES order,
  one row per CPG step (cpg_dt_s).
- ``<out stem>.json``: the resolved configuration (CPGController.to_config(), the run's
  arguments) and the gait measured from the traces (period, stance fraction per leg, phase
  differences, each against its target), for the first gait and, with ``to``, the second.
- ``plot`` (PNG, optional): per-leg hip/knee/ankle traces with stance shaded and a gait
  diagram, like the paper's Figure 3; a dashed line marks the transition.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.cpg.analysis import gait_metrics, phase_error_rad
from hexpipe.cpg.controller import CPGController
from hexpipe.cpg.gaits import Gait, get_gait
from hexpipe.cpg.mapping import JointMapping
from hexpipe.cpg.network import DEFAULT_CPG_DT_S, CPGParams
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES, LEGS

SETTLE_PERIODS = 3  # measure each gait over its last this-many periods


def simulate(controller: CPGController, seconds: float, to_gait: Gait | None = None,
             at_s: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step the controller every cpg_dt_s for ``seconds``; returns t (n,), joints (n, 18)
    and the hip oscillators' stance flags (n, 6)."""
    dt = controller.cpg_dt_s
    n = round(seconds / dt)
    t = np.arange(n + 1) * dt
    q = np.empty((n + 1, 18))
    stance = np.empty((n + 1, 6), dtype=bool)
    q[0] = controller.joint_targets()
    stance[0] = controller.network.hip_in_stance()
    switch_step = None if to_gait is None else round(at_s / dt)
    for i in range(1, n + 1):
        if i - 1 == switch_step:
            controller.set_target_gait(to_gait)
        q[i] = controller.step(dt)
        stance[i] = controller.network.hip_in_stance()
    return t, q, stance


def _judge(metrics: dict, gait: Gait) -> dict:
    """Add the measured-vs-target errors to one gait's metrics."""
    if not metrics.get("ok"):
        return metrics
    stance = np.array(list(metrics["stance_fraction"].values()))
    metrics["target"] = gait.to_dict()
    metrics["period_error_rel"] = metrics["period_s"] / gait.period_s - 1.0
    metrics["stance_error_max"] = float(np.abs(stance - gait.duty).max())
    metrics["phase_error_max_rad"] = float(np.abs(phase_error_rad(
        metrics["phase_diffs_rad"], gait.phase_diffs_rad)).max())
    return metrics


def run(gait: str = "tripod", seconds: float = 10.0, out: Path = Path("cpg.csv"),
        plot: Path | None = None, to: str | None = None, at_s: float | None = None,
        rate_cpm: float | None = None, cpg_dt_s: float = DEFAULT_CPG_DT_S,
        params: CPGParams | None = None, mapping: JointMapping | None = None,
        seed: int | None = None) -> dict:
    """Run the CPG and write the CSV, the JSON sidecar and (optionally) the plot.

    ``seed`` starts every oscillator from a random state (shows the convergence); without it
    the network starts on the limit cycle of ``gait``. Returns the sidecar's content.
    """
    g0 = get_gait(gait, rate_cpm)
    g1 = get_gait(to, rate_cpm) if to is not None else None
    if not seconds > 0.0:
        raise HexpipeError(f"--seconds {seconds} must be > 0")
    if g1 is not None:
        at_s = seconds / 2.0 if at_s is None else at_s
        if not 0.0 < at_s < seconds:
            raise HexpipeError(f"--at {at_s} s must lie inside the run (0, {seconds}) s")
    elif at_s is not None:
        raise HexpipeError("--at needs --to (the gait to switch to)")
    out = Path(out)
    if out.suffix.lower() != ".csv":
        raise HexpipeError(f"--out {out} must end in .csv")
    if plot is not None and Path(plot).suffix.lower() != ".png":
        raise HexpipeError(f"--plot {plot} must end in .png")
    params = params or CPGParams()
    controller = CPGController(g0, params, mapping or JointMapping(), cpg_dt_s)
    if seed is None:
        controller.reset()
    else:
        controller.reset(np.random.default_rng(seed), random_state=True)
    config = controller.to_config()

    t, q, stance = simulate(controller, seconds, g1, at_s)

    end_first = at_s if g1 is not None else seconds
    metrics = {g0.name if g1 is None else f"{g0.name} (before --at)": _judge(gait_metrics(
        t, q, max(0.0, end_first - (SETTLE_PERIODS + 0.6) * g0.period_s), end_first), g0)}
    if g1 is not None:
        m1 = _judge(gait_metrics(
            t, q, max(at_s, seconds - (SETTLE_PERIODS + 0.6) * g1.period_s), seconds), g1)
        # Share of the eq. 6-7 change still to go when the measuring window opens (near 0:
        # the numbers describe the new gait, not the transition).
        t_open = m1["window_s"][0] if m1.get("ok") else seconds
        m1["transition_remaining"] = float(np.exp(-params.kappa * (t_open - at_s)))
        metrics[f"{g1.name} (end of run)"] = m1
    jumps = np.abs(np.diff(q, axis=0)).max(axis=0)
    sidecar_path = out.with_suffix(".json")
    sidecar = {
        "stage": "cpg",
        "args": {"gait": gait, "seconds": seconds, "to": to, "at_s": at_s,
                 "rate_cpm": rate_cpm, "cpg_dt_s": cpg_dt_s, "seed": seed},
        "config": config,
        "transition_to": None if g1 is None else g1.to_dict(),
        "metrics": metrics,
        "max_step_change_rad": dict(zip(JOINT_NAMES, jumps.tolist())),
        "files": {"csv": str(out), "json": str(sidecar_path),
                  "plot": None if plot is None else str(plot)},
    }

    out.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join(("t", *JOINT_NAMES))
    from hexpipe.atomic import atomic_output, write_text_atomic

    with atomic_output(out) as tmp:  # a failure or Ctrl-C leaves no half-written CSV
        np.savetxt(tmp, np.column_stack((t, q)), delimiter=",", header=header, comments="",
                   fmt="%.6f")
    write_text_atomic(sidecar_path, jsonio.dumps(sidecar, indent=2) + "\n")
    if plot is not None:
        Path(plot).parent.mkdir(parents=True, exist_ok=True)
        plot_traces(Path(plot), t, q, stance, config, g0, g1, at_s)
    return sidecar


def plot_traces(path: Path, t: np.ndarray, q: np.ndarray, stance: np.ndarray, config: dict,
                g0: Gait, g1: Gait | None, at_s: float | None) -> None:
    """Figure-3-style plot: six leg panels (hip, knee, ankle) and a gait diagram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    home = np.asarray(config["mapping"]["home_rad"])
    fig, axes = plt.subplots(7, 1, figsize=(11, 12), sharex=True,
                             gridspec_kw={"height_ratios": [1] * 6 + [0.9]})
    for leg, name in enumerate(LEGS):
        ax = axes[leg]
        _shade(ax, t, stance[:, leg], color="0.88")
        ax.plot(t, q[:, 3 * leg], color="C0", lw=1.4, label="hip")
        ax.plot(t, q[:, 3 * leg + 1] - home[1], color="C1", lw=1.0, label="knee - home")
        ax.plot(t, q[:, 3 * leg + 2] - home[2], color="C2", lw=1.0, label="ankle - home")
        ax.set_ylabel(f"{name}\n[rad]")
        ax.grid(alpha=0.3)
        if at_s is not None:
            ax.axvline(at_s, color="k", ls="--", lw=1)
    axes[0].legend(loc="upper right", ncol=3, fontsize=8)
    gd = axes[6]
    for leg in range(6):
        _shade(gd, t, stance[:, leg], color="k", y=(5 - leg, 0.8))
    gd.set_yticks([5 - k + 0.4 for k in range(6)], LEGS)
    gd.set_ylim(0, 6)
    gd.set_xlabel("time [s]")
    gd.set_title("gait diagram (black = stance: hip sweeping backwards)", fontsize=9)
    if at_s is not None:
        gd.axvline(at_s, color="r", ls="--", lw=1)
    p = config["params"]
    title = f"CPG joint references: {g0.name} (eps {g0.duty:.3f}, N {g0.rate_cpm:g}/min)"
    if g1 is not None:
        title += f" -> {g1.name} (eps {g1.duty:.3f}, N {g1.rate_cpm:g}/min) at {at_s:g} s"
    fig.suptitle(title + f"\nsigma {p['sigma']:g}, R {p['amplitude_R']:g}, lambda "
                 f"{p['coupling_lambda']:g}, kappa {p['kappa']:g}, {p['freq_form']}, "
                 f"cpg_dt {config['cpg_dt_s']:g} s; shaded = stance", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _shade(ax, t: np.ndarray, mask: np.ndarray, color: str, y: tuple | None = None) -> None:
    """Shade the time intervals where ``mask`` is true (full height, or a bar at y)."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    for a, b in zip(edges[0::2], edges[1::2]):
        t_a, t_b = t[a], t[min(b, len(t) - 1)]
        if y is None:
            ax.axvspan(t_a, t_b, color=color, lw=0)
        else:
            ax.broken_barh([(t_a, t_b - t_a)], y, color=color)


def params_with(params: CPGParams, **overrides) -> CPGParams:
    """CPGParams with the non-None overrides applied (the CLI's options)."""
    return replace(params, **{k: v for k, v in overrides.items() if v is not None})
