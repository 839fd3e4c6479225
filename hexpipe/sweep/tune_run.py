"""Ray Tune plumbing: connect to Ray, build the Tuner (grid / Optuna / ASHA), show progress.

Layout of a sweep directory DIR:
    DIR/sweep.yaml        the validated sweep file that made it (checked again on --resume)
    DIR/runs/<trial id>/  one ordinary `hexpipe train` run directory per trial
    DIR/tune/             Tune's experiment state (what `--resume` restores)
    DIR/results.csv, DIR/summary.md, DIR/curves.png   (hexpipe.sweep.report)
"""

from __future__ import annotations

import logging
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

from hexpipe.errors import HexpipeError
from hexpipe.sweep.spec import SweepConfig, trial_train_config

EXPERIMENT = "tune"


# ---- connecting ------------------------------------------------------------------------------
def parse_address(address: str) -> tuple[str, int]:
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise HexpipeError(f"--address {address!r} is not valid; use auto or HOST:PORT "
                           "(e.g. 10.0.0.5:6379)")
    return host, int(port)


def resolve_auto() -> str:
    """What `ray.init(address="auto")` would join: $RAY_ADDRESS, else the cluster that the last
    `ray start` on this machine recorded. Resolved here so a stale record fails in one line
    instead of Ray retrying it for minutes."""
    env = os.environ.get("RAY_ADDRESS", "").strip()
    if env and env != "auto":
        return env
    tmp = os.environ.get("RAY_TMPDIR") or tempfile.gettempdir()  # where Ray keeps its sessions
    record = Path(tmp) / "ray" / "ray_current_cluster"
    address = record.read_text().strip() if record.is_file() else ""
    if not address:
        raise HexpipeError("--address auto found no Ray cluster on this machine (no RAY_ADDRESS, "
                           "no `ray start`); start one with `ray start --head` or give HOST:PORT")
    return address


def check_reachable(address: str | None, timeout_s: float = 3.0,
                    health_timeout_s: float = 20.0) -> None:
    """Fail fast (one line) when the cluster address has nobody listening."""
    if address is None:
        return
    host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = exc.strerror or exc.__class__.__name__
        raise HexpipeError(f"cannot reach a Ray cluster at {address} ({reason}); start one with "
                           "`ray start --head --port PORT` or leave --address out to run "
                           "locally") from None
    # Something listens; is it Ray? `ray.init` would retry a non-Ray port for minutes, so ask
    # `ray health-check` in a child process with a deadline first.
    ray_bin = Path(sys.executable).with_name("ray")
    try:
        probe = subprocess.run([str(ray_bin), "health-check", "--address", address],
                               capture_output=True, timeout=health_timeout_s)
        healthy = probe.returncode == 0
    except subprocess.TimeoutExpired:
        healthy = False
    except OSError:
        return  # no `ray` script beside this Python: let ray.init decide
    if not healthy:
        raise HexpipeError(f"{address} answers but not as a healthy Ray cluster (ray "
                           f"health-check failed or took over {health_timeout_s:.0f} s); give "
                           "the head's GCS port (`ray start --head --port PORT`)")


def connect(address: str | None) -> None:
    """Start a private local Ray (address None) or join a running cluster (auto / HOST:PORT)."""
    # Tune's own console tables would fight the rich progress; the sweep shows its own.
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    import ray

    kwargs = {"log_to_driver": False, "logging_level": logging.WARNING,
              "configure_logging": True}
    if address == "auto":
        address = resolve_auto()
    if address is not None:
        check_reachable(address)
    if ray.is_initialized():  # an embedding program (or a test) already started Ray
        return
    if address is None:
        _start_local(ray, kwargs)
        return
    try:
        ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise HexpipeError(f"cannot join the Ray cluster at {address}: {first}") from None


def _start_local(ray, kwargs: dict, attempts: int = 2) -> None:
    """Start a private local Ray. Ray gives its node a fixed 30 s to register and then raises a
    bare Exception with a long traceback (seen on this 2-core machine under a load of ~20): try
    once more, then fail in one line."""
    for attempt in range(attempts):
        try:
            ray.init(address="local", include_dashboard=False, **kwargs)
            return
        except Exception as exc:  # noqa: BLE001 -- Ray raises a bare Exception here
            ray.shutdown()
            if attempt + 1 == attempts:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
                raise HexpipeError(
                    f"local Ray did not start ({first}); the machine may be overloaded: retry "
                    "when the load is lower, or start Ray yourself (`ray start --head`) and pass "
                    "--address auto") from None


def _grid_cross_searcher(spec: SweepConfig):
    import optuna
    from ray.tune.search.optuna import OptunaSearch

    from hexpipe.sweep.ray_parts import GridCrossSearch

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = OptunaSearch.convert_search_space({k: d.to_tune() for k, d in spec.search.items()})
    inner = OptunaSearch(space=space, metric=spec.metric, mode=spec.mode,
                         sampler=optuna.samplers.TPESampler(seed=spec.search_seed))
    return GridCrossSearch(inner, spec.grid_points(), spec.num_samples, spec.metric, spec.mode)


def _progress_callback(spec: SweepConfig):
    from hexpipe.sweep.ray_parts import RichProgress

    return RichProgress(spec)


# ---- the run ---------------------------------------------------------------------------------
def fit(spec: SweepConfig, out: Path, resume: bool, progress: bool) -> list[dict]:
    """Run (or resume) the sweep in Ray (already connected); return one dict per trial."""
    from ray import tune

    from hexpipe.sweep.trial import train_trial

    out = Path(out).resolve()
    res = spec.resources_per_trial
    trainable = tune.with_resources(
        tune.with_parameters(train_trial, base=spec.base, runs_root=str(out / "runs")),
        {"cpu": res.cpu, "gpu": res.gpu})
    exp_dir = out / EXPERIMENT
    if resume and tune.Tuner.can_restore(str(exp_dir)):
        tuner = tune.Tuner.restore(str(exp_dir), trainable=trainable, resume_unfinished=True,
                                   resume_errored=True)
    else:
        scheduler = None
        if spec.scheduler == "asha":
            from ray.tune.schedulers import ASHAScheduler

            cfgs = [trial_train_config(spec, p) for p in spec.grid_points()]
            scheduler = ASHAScheduler(time_attr="env_steps", max_t=max(c.steps for c in cfgs),
                                      grace_period=min(c.eval_every for c in cfgs),
                                      reduction_factor=2)
        # Reusing a worker process saves each trial the torch/SB3/MuJoCo import (the whole of
        # Ray's overhead in bench_sweep.py). Not with ASHA: a trial it stops could leave its
        # training thread running inside a reused worker; a fresh process per trial ends it.
        reuse = scheduler is None
        if spec.search:
            param_space = {}
            tune_config = tune.TuneConfig(search_alg=_grid_cross_searcher(spec),
                                          num_samples=spec.n_trials, metric=spec.metric,
                                          mode=spec.mode, scheduler=scheduler,
                                          max_concurrent_trials=spec.max_concurrent,
                                          reuse_actors=reuse)
        else:
            param_space = {key: tune.grid_search(list(values))
                           for key, values in spec.grid.items()}
            tune_config = tune.TuneConfig(num_samples=1, metric=spec.metric, mode=spec.mode,
                                          scheduler=scheduler,
                                          max_concurrent_trials=spec.max_concurrent,
                                          reuse_actors=reuse)
        run_config = tune.RunConfig(
            name=EXPERIMENT, storage_path=str(out), verbose=0,
            callbacks=[_progress_callback(spec)] if progress else [],
            failure_config=tune.FailureConfig(max_failures=0))
        tuner = tune.Tuner(trainable, param_space=param_space, tune_config=tune_config,
                           run_config=run_config)
    grid = tuner.fit()
    trials = []
    for trial in grid._experiment_analysis.trials:  # every trial, also those with no result
        params = {key: trial.config.get(key) for key in spec.swept_keys}
        trials.append({"trial_id": trial.trial_id, "params": params, "status": trial.status,
                       "run_dir": str(out / "runs" / trial.trial_id),
                       "error": _error_line(trial)})
    return sorted(trials, key=lambda t: t["trial_id"])


def _error_line(trial) -> str | None:
    if trial.status != "ERROR":
        return None
    path = getattr(trial, "error_file", None) or ""
    try:
        lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip()]
        return lines[-1][:300] if lines else "failed"
    except OSError:
        return "failed (see the trial's error.txt under the tune/ folder)"
