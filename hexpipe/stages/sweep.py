"""Stage `hexpipe sweep`: validate the sweep file, connect to Ray, run the trials, report.

Everything that can be refused is refused before DIR is created: the sweep file (keys, types,
every swept value against `hexpipe train`), DIR's state (--resume or not) and --address.
"""

from __future__ import annotations

import time
from pathlib import Path

from hexpipe.errors import HexpipeError


def _missing_extra() -> HexpipeError:
    return HexpipeError("hexpipe sweep needs Ray Tune and Optuna; install them with "
                        "pip install 'hexpipe[sweep]'")


def run(config_path: Path, out: Path, address: str | None = None, resume: bool = False,
        progress: bool = True) -> dict:
    from hexpipe.config import dump_yaml, load_yaml, to_dict
    from hexpipe.sweep.spec import load_sweep

    data = load_yaml(config_path)
    spec = load_sweep(data, str(config_path))
    try:
        import optuna  # noqa: F401
        import ray  # noqa: F401
    except ImportError:
        raise _missing_extra() from None
    from hexpipe.sweep import tune_run
    from hexpipe.sweep.report import write_reports

    out = Path(out)
    stored = out / "sweep.yaml"
    if resume:
        if not stored.is_file() or not (out / tune_run.EXPERIMENT).is_dir():
            raise HexpipeError(f"'{out}' holds no sweep to resume (no sweep.yaml and tune/); "
                               "start it without --resume")
        if load_yaml(stored) != to_dict(spec):
            raise HexpipeError(f"'{out}' holds a different sweep than {config_path}; resume it "
                               "with its own file (sweep.yaml in it) or choose another --out")
    elif out.exists() and any(out.iterdir()):
        raise HexpipeError(f"'{out}' is not empty; use --resume to continue the sweep in it "
                           "or choose another --out")
    tune_run.connect(address)  # a bad, dead or non-Ray address is refused here, before any write
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HexpipeError(f"cannot create sweep directory '{out}': {exc.strerror}") from None
    if not resume:
        dump_yaml(to_dict(spec), stored)
    start = time.perf_counter()
    trials = tune_run.fit(spec, out, resume=resume, progress=progress)
    wall_s = time.perf_counter() - start
    rows = write_reports(spec, out, trials, wall_s)
    done = {"TERMINATED", "STOPPED"} if spec.scheduler == "asha" else {"TERMINATED"}
    failed = [t for t in trials if t["status"] == "ERROR"]
    finished = sum(r["status"] in done for r in rows)
    return {"out": str(out), "n_trials": len(trials), "failed": failed, "rows": rows,
            "wall_s": wall_s, "expected_trials": spec.n_trials, "finished": finished,
            "complete": finished == spec.n_trials}
