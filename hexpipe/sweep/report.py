"""A sweep's outputs, read back from its trials' run directories (not from Tune's state).

    results.csv   one row per trial: trial id, every swept key, status (TERMINATED = ran all its
                  steps, STOPPED = ended early by ASHA, INTERRUPTED, ERROR), best and final eval
                  reward, final eval speed and falls, env steps, wall time, score, run dir
    summary.md    the table, the best config, mean +- std over seeds per setting
    best_config.yaml  base + the best trial's swept values: a `hexpipe train --config` file
    curves.png    eval reward against env steps: mean and min-max band over seeds per setting
                  (hexpipe.learn.curves, as `hexpipe plot-training`)
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
from pathlib import Path

from hexpipe.sweep.spec import METRICS, SweepConfig, describe

RESULT_FIELDS = ("status", "best_eval_reward", "final_eval_reward", "final_forward_speed",
                 "final_falls", "env_steps", "wall_s", "score", "run_dir")


def _read_evals(run_dir: Path) -> list[dict]:
    path = run_dir / "evaluations.csv"
    if not path.is_file():
        return []
    with path.open() as handle:
        return list(csv.DictReader(handle))


def _num(value) -> float | None:
    if value in (None, ""):
        return None
    if value in ("True", "False"):
        return float(value == "True")
    return float(value)


def trial_row(spec: SweepConfig, trial: dict) -> dict:
    run_dir = Path(trial["run_dir"])
    evals = _read_evals(run_dir)
    rewards = [_num(r["eval_reward"]) for r in evals]
    metric_col = METRICS[spec.metric]
    scores = [_num(r[metric_col]) for r in evals]
    state: dict = {}
    for name in ("summary.json", "checkpoint/state.json"):
        if (run_dir / name).is_file():
            state = json.loads((run_dir / name).read_text())
            break
    last = evals[-1] if evals else {}
    status = trial["status"]
    steps_done = max([state.get("num_timesteps") or 0,
                      *(int(float(r["env_steps"])) for r in evals)]) or None
    if status in ("TERMINATED", "RUNNING", "PENDING", "PAUSED") \
            and not (run_dir / "summary.json").is_file():
        # ended before its last step: by the scheduler (ASHA), or by Ctrl-C / a kill
        status = "STOPPED" if spec.scheduler == "asha" else "INTERRUPTED"
    row = {"trial_id": trial["trial_id"], **trial["params"], "status": status,
           "best_eval_reward": max(rewards) if rewards else None,
           "final_eval_reward": rewards[-1] if rewards else None,
           "final_forward_speed": _num(last.get("eval_forward_speed")),
           "final_falls": _num(last.get("eval_falls")),
           "env_steps": steps_done,
           "wall_s": round(state["wall_s"], 1) if state.get("wall_s") is not None else None,
           "score": (max(scores) if spec.mode == "max" else min(scores)) if scores else None,
           "run_dir": str(run_dir)}
    return row


def _hashable(value):
    if isinstance(value, (list, tuple)):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _hashable(v)) for k, v in value.items()))
    return value


def setting_of(spec: SweepConfig, params: dict) -> tuple:
    """The swept values of a trial except its seed: trials that differ only in seed share it."""
    return tuple((k, _hashable(params.get(k))) for k in spec.swept_keys if k != "seed")


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _mean_std(values: list[float]) -> str:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return "-"
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.3g} +- {std:.2g}"


def write_csv_atomic(path: Path, fields: list[str], rows: list[dict]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(buffer.getvalue())
    tmp.replace(path)


def summary_markdown(spec: SweepConfig, rows: list[dict], wall_s: float | None) -> str:
    keys = spec.swept_keys
    cols = ["trial_id", *keys, *RESULT_FIELDS[:-1]]
    lines = ["# Sweep summary", "",
             f"{len(rows)} trials; metric `{spec.metric}` ({spec.mode}); score = the best "
             f"`{spec.metric}` over a trial's periodic evaluations"
             + (f"; sweep wall time {wall_s:.0f} s." if wall_s is not None else "."), "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |" for r in rows]
    scored = [r for r in rows if r["score"] is not None]
    lines += ["", "## Best config", ""]
    if scored:
        best = (max if spec.mode == "max" else min)(scored, key=lambda r: r["score"])
        lines += [f"Trial `{best['trial_id']}` (score {best['score']:.4g}, run dir "
                  f"`{best['run_dir']}`):", "", "```yaml"]
        import yaml

        lines += yaml.safe_dump({k: best.get(k) for k in keys}, sort_keys=False).splitlines()
        lines += ["```", "", "As a `hexpipe train` config (base + these values): `best_config.yaml`, e.g.",
                  "`hexpipe train --config best_config.yaml --out runs/best`."]
    else:
        lines.append("No trial reported an evaluation.")
    lines += ["", "## Mean +- std over seeds per setting", "",
              "| setting | n | seeds | best eval reward | final eval reward | score |",
              "|---|---|---|---|---|---|"]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(setting_of(spec, r), []).append(r)
    for setting, members in groups.items():
        label = describe(dict(setting), [k for k, _ in setting])
        seeds = ",".join(_fmt(m.get("seed")) for m in members) if "seed" in keys else "-"
        lines.append(f"| {label} | {len(members)} | {seeds} | "
                     f"{_mean_std([m['best_eval_reward'] for m in members])} | "
                     f"{_mean_std([m['final_eval_reward'] for m in members])} | "
                     f"{_mean_std([m['score'] for m in members])} |")
    return "\n".join(lines) + "\n"


def plot_curves(spec: SweepConfig, trials: list[dict], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hexpipe.errors import HexpipeError
    from hexpipe.learn.curves import group_curves, load_run

    runs = []
    for trial in trials:
        try:
            run = load_run(Path(trial["run_dir"]), source="eval")
        except HexpipeError:
            continue  # a trial without evaluations (failed early) has no curve
        setting = setting_of(spec, trial["params"])
        run["label"] = describe(dict(setting), [k for k, _ in setting])
        runs.append(run)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for label, c in group_curves(runs).items():
        line, = ax.plot(c["steps"], c["mean"], label=f"{label} (n={c['n']})")
        if c["n"] > 1:
            ax.fill_between(c["steps"], c["min"], c["max"], color=line.get_color(), alpha=0.2)
    if not runs:
        ax.text(0.5, 0.5, "no trial reported an evaluation", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("env steps")
    ax.set_ylabel("deterministic eval reward")
    ax.set_title("Sweep: mean and min-max band over seeds per setting")
    ax.grid(alpha=0.3)
    if runs:
        ax.legend(fontsize="small")
    fig.tight_layout()
    tmp = out.with_name(out.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out)
    return out


def write_reports(spec: SweepConfig, out: Path, trials: list[dict],
                  wall_s: float | None = None) -> list[dict]:
    out = Path(out)
    rows = [trial_row(spec, t) for t in trials]
    write_csv_atomic(out / "results.csv", ["trial_id", *spec.swept_keys, *RESULT_FIELDS], rows)
    scored = [r for r in rows if r["score"] is not None]
    if scored:
        from hexpipe.config import dump_yaml, merge
        from hexpipe.sweep.spec import dotted_to_nested

        best = (max if spec.mode == "max" else min)(scored, key=lambda r: r["score"])
        params = {k: best.get(k) for k in spec.swept_keys}
        dump_yaml(merge(spec.base, dotted_to_nested(params)), out / "best_config.yaml.tmp")
        (out / "best_config.yaml.tmp").replace(out / "best_config.yaml")
    tmp = out / "summary.md.tmp"
    tmp.write_text(summary_markdown(spec, rows, wall_s))
    tmp.replace(out / "summary.md")
    plot_curves(spec, trials, out / "curves.png")
    return rows

