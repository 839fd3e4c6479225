"""The two Tune plug-ins of a sweep (imported only once Ray is): grid x Optuna, rich progress."""

from __future__ import annotations

import pickle
import statistics

from ray.tune import Callback
from ray.tune.search import Searcher

from hexpipe.errors import HexpipeError
from hexpipe.sweep.spec import SweepConfig, describe, trial_train_config


class GridCrossSearch(Searcher):
    """Optuna proposes a setting; the setting runs at every grid point; Optuna learns the mean.

    So `grid: {seed: [0, 1, 2]}` with `num_samples: 8` gives 8 sampled settings x 3 seeds, and
    each setting is scored by its mean over the grid (seeds), which is what error bars need.
    """

    def __init__(self, inner: Searcher, points: list[dict], num_samples: int, metric: str,
                 mode: str) -> None:
        super().__init__(metric=metric, mode=mode)
        self.inner, self.points, self.num_samples = inner, points, num_samples
        self.samples = 0
        self.queue: list[tuple[str, dict]] = []
        self.sample_of: dict[str, str] = {}  # trial id -> sample id
        self.scores: dict[str, list] = {}  # sample id -> metric of each finished grid point

    def set_search_properties(self, metric, mode, config, **spec) -> bool:
        return True  # metric, mode and space were given at construction

    def suggest(self, trial_id: str):
        if not self.queue:
            if self.samples >= self.num_samples:
                return Searcher.FINISHED
            sample_id = f"sample{self.samples}"
            self.samples += 1
            params = self.inner.suggest(sample_id)
            self.scores[sample_id] = []
            self.queue = [(sample_id, {**params, **point}) for point in self.points]
        sample_id, config = self.queue.pop(0)
        self.sample_of[trial_id] = sample_id
        return config

    def on_trial_complete(self, trial_id: str, result: dict | None = None,
                          error: bool = False) -> None:
        sample_id = self.sample_of.get(trial_id)
        if sample_id is None:
            return
        value = None if error or not result else result.get(self.metric)
        self.scores[sample_id].append(value)
        if len(self.scores[sample_id]) == len(self.points):
            values = [v for v in self.scores[sample_id] if v is not None]
            if values:
                self.inner.on_trial_complete(sample_id, {self.metric: statistics.fmean(values)})
            else:
                self.inner.on_trial_complete(sample_id, None, error=True)

    def save(self, checkpoint_path: str) -> None:
        with open(checkpoint_path, "wb") as handle:
            pickle.dump(self.__dict__.copy(), handle)

    def restore(self, checkpoint_path: str) -> None:
        with open(checkpoint_path, "rb") as handle:
            self.__dict__.update(pickle.load(handle))


class RichProgress(Callback):
    """One bar for the sweep and one per trial (env steps, last eval reward)."""

    def __init__(self, spec: SweepConfig) -> None:
        self.spec = spec
        self.progress = None
        self.tasks: dict[str, int] = {}
        self.labels: dict[str, str] = {}

    def __getstate__(self) -> dict:  # Tune pickles its callbacks with the experiment
        return {"spec": self.spec, "progress": None, "tasks": {}, "labels": {}}

    def _start(self) -> None:
        if self.progress is None:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self.progress = Progress(TextColumn("{task.description}"), BarColumn(bar_width=16),
                                     MofNCompleteColumn(), TimeElapsedColumn(),
                                     TextColumn("{task.fields[status]}"))
            self.progress.start()
            self.tasks["__all__"] = self.progress.add_task(
                "[bold]sweep[/] trials", total=self.spec.n_trials, status="")

    def _task(self, trial) -> int:
        self._start()
        if trial.trial_id not in self.tasks:
            params = dict(trial.config)
            try:
                steps = trial_train_config(self.spec, params).steps
            except HexpipeError:
                steps = None
            label = describe(params, self.spec.swept_keys)
            self.labels[trial.trial_id] = label
            self.tasks[trial.trial_id] = self.progress.add_task(
                f"  {trial.trial_id}", total=steps, status=label)
        return self.tasks[trial.trial_id]

    def on_trial_start(self, iteration, trials, trial, **info) -> None:
        self._task(trial)

    def on_trial_result(self, iteration, trials, trial, result, **info) -> None:
        task = self._task(trial)
        reward = result.get("eval/mean_reward")
        status = self.labels[trial.trial_id]
        if reward is not None:
            status += f"  eval {reward:.2f}"
        self.progress.update(task, completed=result.get("env_steps", 0), status=status)

    def _finish(self, trial, status: str) -> None:
        task = self._task(trial)
        self.progress.update(task, status=f"{self.labels[trial.trial_id]}  {status}")
        self.progress.advance(self.tasks["__all__"])

    def on_trial_complete(self, iteration, trials, trial, **info) -> None:
        self._finish(trial, "done")

    def on_trial_error(self, iteration, trials, trial, **info) -> None:
        self._finish(trial, "[red]error[/]")

    def on_experiment_end(self, trials, **info) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None
