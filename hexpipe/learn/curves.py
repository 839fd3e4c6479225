"""Learning curves (paper Figure 11): reward against env steps, mean and band over seeds.

Runs are grouped by (terrain, algo, controller) from their config.yaml; runs of one group that
differ only in seed are averaged on a common step grid, with a min-max band.
The curve is the periodic deterministic evaluation (evaluations.csv: validation terrain seeds,
nominal physics) when present, else the smoothed training episode reward (progress.csv).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from hexpipe.errors import HexpipeError


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}

    def num(value):
        if value in ("True", "False"):
            return float(value == "True")
        try:
            return float(value)
        except (TypeError, ValueError):
            return np.nan

    return {key: np.array([num(r[key]) for r in rows]) for key in rows[0]}


def load_run(run_dir: Path, source: str = "auto") -> dict:
    from hexpipe.config import load_yaml

    run_dir = Path(run_dir)
    if not (run_dir / "config.yaml").is_file():
        raise HexpipeError(f"'{run_dir}' is not a training run (no config.yaml)")
    cfg = load_yaml(run_dir / "config.yaml")
    evals = _read_csv(run_dir / "evaluations.csv") if (run_dir / "evaluations.csv").is_file() \
        else {}
    progress = _read_csv(run_dir / "progress.csv") if (run_dir / "progress.csv").is_file() \
        else {}
    if source in ("auto", "eval") and evals:
        steps, reward, kind = evals["env_steps"], evals["eval_reward"], "eval"
        success = evals.get("success")
    elif source in ("auto", "train") and progress:
        steps, reward, kind = progress["env_steps"], progress["episode_reward"], "train"
        success = None
    else:
        raise HexpipeError(f"'{run_dir}' has no {source} data yet (evaluations.csv / "
                           "progress.csv)")
    label = f"{cfg.get('algo', '?').upper()}+{cfg.get('controller', '?')}"
    return {"dir": str(run_dir), "label": label, "seed": cfg.get("seed"),
            "terrain": cfg.get("terrain"), "steps": steps, "reward": reward, "kind": kind,
            "success": success}


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(values) < 2:
        return values
    kernel = np.ones(min(window, len(values)))
    valid = np.isfinite(values)
    filled = np.where(valid, values, 0.0)
    num = np.convolve(filled, kernel, mode="same")
    den = np.convolve(valid.astype(float), kernel, mode="same")
    return np.divide(num, den, out=np.full_like(num, np.nan), where=den > 0)


def group_curves(runs: list[dict], window: int = 1) -> dict[str, dict]:
    groups: dict[str, list[dict]] = {}
    for run in runs:
        groups.setdefault(run["label"], []).append(run)
    out = {}
    for label, members in groups.items():
        end = min(r["steps"].max() for r in members)
        grid = np.unique(np.concatenate([r["steps"][r["steps"] <= end] for r in members]))
        ys = np.array([np.interp(grid, r["steps"], smooth(r["reward"], window))
                       for r in members])
        out[label] = {"steps": grid, "mean": ys.mean(0), "min": ys.min(0), "max": ys.max(0),
                      "n": len(members), "seeds": [r["seed"] for r in members]}
    return out


def steps_to_threshold(run: dict) -> float | None:
    """First eval step where the run met the success criterion (evaluations.csv `success`)."""
    if run.get("success") is None:
        return None
    hits = np.flatnonzero(run["success"] > 0.5)
    return float(run["steps"][hits[0]]) if len(hits) else None


def plot_training(run_dirs: list[Path], out: Path, window: int = 1, source: str = "auto",
                  title: str | None = None) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not run_dirs:
        raise HexpipeError("give at least one run directory")
    runs = [load_run(Path(d), source) for d in run_dirs]
    curves = group_curves(runs, window)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for label, c in curves.items():
        line, = ax.plot(c["steps"], c["mean"], label=f"{label} (n={c['n']})")
        if c["n"] > 1:
            ax.fill_between(c["steps"], c["min"], c["max"], color=line.get_color(), alpha=0.2)
    kinds = {r["kind"] for r in runs}
    ax.set_xlabel("env steps")
    ax.set_ylabel("deterministic eval reward" if kinds == {"eval"} else "episode reward")
    terrains = sorted({str(r["terrain"]) for r in runs})
    ax.set_title(title or f"Learning curves on {', '.join(terrains)}")
    ax.grid(alpha=0.3)
    ax.legend()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    table = [{"run": r["dir"], "label": r["label"], "seed": r["seed"],
              "final_reward": float(r["reward"][-1]), "best_reward": float(np.nanmax(r["reward"])),
              "steps_to_threshold": steps_to_threshold(r)} for r in runs]
    return {"plot": str(out), "runs": table}
