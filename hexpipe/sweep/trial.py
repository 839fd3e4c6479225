"""One sweep trial = one ordinary `hexpipe train` run directory, reported to Tune as it trains.

The trial runs hexpipe.learn.trainer.Trainer through its public API (new run, or resumed from
the run's own checkpoint) in a thread and tails the run's evaluations.csv: every periodic
evaluation the trainer writes becomes one `tune.report`. Nothing in learn/ knows about Ray.

Resuming: the run directory is `<runs_root>/<trial id>`, and Tune keeps trial ids across
`Tuner.restore`, so a restarted trial finds its own directory: a finished run (summary.json)
is only re-reported, a run with a checkpoint continues from it, anything else starts afresh.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import threading
import time
from pathlib import Path

from hexpipe.sweep.spec import METRICS

POLL_S = 0.5


def _as_number(value: str) -> float:
    if value in ("True", "False"):
        return float(value == "True")
    return float(value)


class EvalTail:
    """Reads whole new rows of a growing evaluations.csv."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.header: list[str] | None = None

    def new_rows(self) -> list[dict]:
        if not self.path.is_file():
            return []
        with self.path.open("rb") as handle:
            handle.seek(self.offset)
            chunk = handle.read()
        end = chunk.rfind(b"\n") + 1  # only complete lines; a row being written waits
        if end == 0:
            return []
        self.offset += end
        lines = chunk[:end].decode().splitlines()
        if self.header is None:
            self.header, lines = next(csv.reader([lines[0]])), lines[1:]
        return [dict(zip(self.header, row)) for row in csv.reader(io.StringIO("\n".join(lines)))
                if row]


def metrics_of(row: dict) -> dict:
    """An evaluations.csv row -> the metrics a trial reports (names in spec.METRICS)."""
    return {name: _as_number(row[column]) for name, column in METRICS.items()}


def train_trial(config: dict, base: dict, runs_root: str) -> None:
    """Tune function trainable. `config` holds the swept values (dotted keys)."""
    import ray
    from ray import tune

    from hexpipe.config import merge
    from hexpipe.learn.trainer import Trainer, append_csv, resolve_train_config
    from hexpipe.sweep.spec import dotted_to_nested

    trial_id = tune.get_context().get_trial_id()
    if not Path(runs_root).parent.is_dir():  # DIR is made by the driver before any trial
        raise RuntimeError(f"the sweep directory {Path(runs_root).parent} is not visible on this "
                           "node; on a cluster, mount it at the same path on every node "
                           "(docs/scale.md)")
    run_dir = Path(runs_root) / trial_id
    cfg = resolve_train_config({}, merge(base, dotted_to_nested(config)))
    if (run_dir / "summary.json").is_file():
        trainer = None  # finished before the sweep was stopped: report it, train nothing
    elif (run_dir / "checkpoint" / "model.zip").is_file():
        trainer = Trainer.from_run_dir(run_dir)
    else:
        if run_dir.exists():  # started but killed before its first checkpoint: start over
            shutil.rmtree(run_dir)
        run_dir.mkdir(parents=True)
        trainer = Trainer(cfg, run_dir)
    # Which node ran the trial (and each time it was resumed): provenance for cluster sweeps.
    append_csv(run_dir / "sweep_trial.csv", ("trial_id", "node_id", "pid", "started_unix"),
               {"trial_id": trial_id, "node_id": ray.get_runtime_context().get_node_id(),
                "pid": os.getpid(), "started_unix": round(time.time(), 3)})
    failure: list[BaseException] = []

    def work() -> None:
        try:
            trainer.run(progress=False)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the trial's thread below
            failure.append(exc)

    thread = None
    if trainer is not None:
        thread = threading.Thread(target=work, name=f"train-{trial_id}", daemon=True)
        thread.start()
    tail = EvalTail(run_dir / "evaluations.csv")
    reported = 0
    held: list[dict] = []
    while True:
        alive = thread is not None and thread.is_alive()
        rows, held = [*held, *tail.new_rows()], []
        for i, row in enumerate(rows):
            # The last evaluation waits until the run is saved: a scheduler may stop the trial
            # on that report (ASHA at max_t), which must not cut off model.zip / summary.json.
            if alive and float(row["env_steps"]) >= cfg.steps:
                held = rows[i:]
                break
            tune.report({**metrics_of(row), "run_dir": str(run_dir)})
            reported += 1
        if not alive and not held:
            break
        time.sleep(POLL_S)
    if failure:
        raise failure[0]
    if reported == 0:
        raise RuntimeError(f"trial {trial_id} finished without an evaluation in {run_dir}")
