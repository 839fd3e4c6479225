"""The training callbacks, built on stable-baselines3's.

`training_callbacks` gives the CallbackList the trainer passes to `model.learn`, in this
order on every step:
  EpisodeLog       progress.csv rows from SB3's `Monitor` episode info (r, l and the
                   `episode_forward_speed` info keyword), reward-term means into the logger,
                   the physics guard
  HeldOutEval      an `EvalCallback`: deterministic episodes on the validation terrain seeds,
                   evaluations.csv, best_model.zip, `eval/*` in the logger
  RunCheckpoint    a `CheckpointCallback`: checkpoint/model.zip + the compact replay buffer +
                   state.json
  TrainProgress    the rich progress bar (with a terminal)
The logger itself is SB3's (`configure(tb_dir, ["csv", "tensorboard"])`, set by the trainer).

What the two SB3 subclasses change, and why (the stock classes would change the run):
- Both fire on multiples of `eval_every` / `checkpoint_every` *total* env steps; the stock ones
  count this `learn()` call's callback calls, so after `--resume` at step 3000 they would fire
  at 3000 + k * freq, and with n_envs > 1 at multiples of freq * n_envs steps.
- HeldOutEval runs `learn.evaluation.evaluate`, not `evaluate_policy`: every episode k resets
  with seed and terrain seed `eval_seed_base + k` (a VecEnv's automatic reset between the
  episodes of `evaluate_policy` passes neither), and it reports speed, falls and success against
  the open-loop baseline, which the reward alone cannot give. It keeps EvalCallback's
  `best_mean_reward` / `last_mean_reward`, best_model.zip in `best_model_save_path`, the
  `callback_on_new_best` / `callback_after_eval` hooks and the logger dump after each
  evaluation.
- RunCheckpoint overwrites one checkpoint (model.zip) instead of one zip per checkpoint, saves
  the replay buffer's filled rows (`learn.replay_io`) instead of pickling the preallocated
  buffer (~400 MB at 1e6 rows), and saves the step count the buffer agrees with
  (`trainer.stored_timesteps`), so a resume is exact.
"""

from __future__ import annotations

import os
import time

import numpy as np
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)

from hexpipe.learn.evaluation import EVAL_FIELDS, PROGRESS_FIELDS, append_csv, evaluate


class TrainClock:
    """Training wall time across resumes (state.json `wall_s` + this session) and this
    session's step rate (for the eta)."""

    def __init__(self, wall0: float, steps_at_start: int = 0) -> None:
        self.start = time.perf_counter()
        self.wall0 = float(wall0 or 0.0)
        self.steps_at_start = int(steps_at_start)

    def wall_s(self) -> float:
        return self.wall0 + time.perf_counter() - self.start

    def eta_s(self, done: int, total: int) -> float:
        new = done - self.steps_at_start
        elapsed = time.perf_counter() - self.start
        return (total - done) * elapsed / new if new > 0 else float("nan")


def next_multiple(done: int, every: int) -> int:
    return (done // every + 1) * every


class EpisodeLog(BaseCallback):
    """One progress.csv row per finished training episode, read from the `episode` info that
    SB3's `Monitor` adds (r, l, and the info keyword `episode_forward_speed`); the env's
    reward terms as running means (`reward/<term>`) in the logger; the physics guard."""

    def __init__(self, trainer, clock: TrainClock) -> None:
        super().__init__()
        self.trainer = trainer
        self.clock = clock

    def _on_step(self) -> bool:
        if self.n_calls % 100 == 0:  # an unstable sim poisons the replay buffer: stop early
            from hexpipe.guards import check_physics

            for env in getattr(self.training_env, "envs", []):
                u = env.unwrapped
                check_physics(u.model, u.data, "training env")
        for info in self.locals.get("infos", []):
            for name, value in info.get("reward_terms", {}).items():
                self.logger.record_mean(f"reward/{name}", value)
            episode = info.get("episode")
            if episode is not None:
                append_csv(self.trainer.run_dir / "progress.csv", PROGRESS_FIELDS, {
                    "env_steps": self.num_timesteps, "wall_s": round(self.clock.wall_s(), 2),
                    "episode_reward": round(float(episode["r"]), 4),
                    "episode_length": int(episode["l"]),
                    "forward_speed": round(float(episode.get("episode_forward_speed",
                                                             np.nan)), 4),
                    "eval_reward": self.trainer.state.get("last_eval_reward")})
        return True


class HeldOutEval(EvalCallback):
    """EvalCallback on the validation terrain seeds with hexpipe's metrics (see the module doc)."""

    def __init__(self, trainer, eval_env, clock: TrainClock, plain_lines: bool,
                 callback_on_new_best: BaseCallback | None = None,
                 callback_after_eval: BaseCallback | None = None) -> None:
        cfg = trainer.cfg
        super().__init__(eval_env, callback_on_new_best=callback_on_new_best,
                         callback_after_eval=callback_after_eval,
                         n_eval_episodes=cfg.eval_episodes, eval_freq=cfg.eval_every,
                         best_model_save_path=str(trainer.run_dir), deterministic=True,
                         verbose=0, warn=False)
        self.trainer = trainer
        self.cfg = cfg
        self.held_out_env = eval_env  # the gym env itself: evaluate() resets it per seed
        self.clock = clock
        self.plain_lines = plain_lines
        self._next_eval = 0

    def _init_callback(self) -> None:
        # EvalCallback's own would warn that the training VecEnv (a SubprocVecEnv with
        # n_envs > 1) is not the type of its DummyVecEnv around the eval env; evaluate() runs
        # the gym env itself and nothing needs syncing (no VecNormalize).
        os.makedirs(self.best_model_save_path, exist_ok=True)
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.init_callback(self.model)

    def _on_training_start(self) -> None:
        best = self.trainer.state.get("best_eval_reward")
        self.best_mean_reward = -np.inf if best is None else float(best)
        last = self.trainer.state.get("last_eval_reward")
        self.last_mean_reward = -np.inf if last is None else float(last)
        self._next_eval = next_multiple(self.model.num_timesteps, self.cfg.eval_every)

    def _on_step(self) -> bool:
        if self.num_timesteps < self._next_eval:
            return True
        self._next_eval += self.eval_freq
        result = self.run_evaluation()
        continue_training = True
        if result["eval_reward"] > self.best_mean_reward:
            self.best_mean_reward = result["eval_reward"]
            self.trainer.state["best_eval_reward"] = result["eval_reward"]
            self.model.save(os.path.join(self.best_model_save_path, "best_model"))
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.plain_lines:  # no terminal (nohup, CI, a sweep): one plain line
            print(self.eval_line(result), flush=True)
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training

    def run_evaluation(self) -> dict:
        baseline = (self.trainer.state.get("open_loop_eval") or {}).get("eval_reward")
        result = evaluate(self.model, self.held_out_env, self.cfg, baseline_reward=baseline)
        state = self.trainer.state
        self.last_mean_reward = result["eval_reward"]
        state["last_eval_reward"] = round(result["eval_reward"], 4)
        for key, value in result.items():
            self.logger.record(f"eval/{key}", float(value))
        wall = self.clock.wall_s()
        append_csv(self.trainer.run_dir / "evaluations.csv", EVAL_FIELDS,
                   {"env_steps": self.num_timesteps, "wall_s": round(wall, 2),
                    **{k: (round(v, 4) if isinstance(v, float) else v)
                       for k, v in result.items()}})
        if result["success"] and state.get("first_success_step") is None:
            state["first_success_step"] = int(self.num_timesteps)
            state["first_success_wall_s"] = round(wall, 1)
        # As EvalCallback: dump so the evaluation is logged at its own step.
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        return result

    def eval_line(self, result: dict) -> str:
        """One line per evaluation: steps, reward, speed, falls, eta (from this session's rate)."""
        done, total = int(self.num_timesteps), int(self.cfg.steps)
        eta = self.clock.eta_s(done, total)
        return (f"eval {done}/{total} steps: reward {result['eval_reward']:.1f}, speed "
                f"{result['eval_forward_speed']:.3f} m/s, falls {int(result['eval_falls'])}, "
                f"eta {eta / 60:.1f} min")


class RunCheckpoint(CheckpointCallback):
    """CheckpointCallback writing the run's one resumable checkpoint (see the module doc)."""

    def __init__(self, trainer, clock: TrainClock) -> None:
        super().__init__(save_freq=trainer.cfg.checkpoint_every,
                         save_path=str(trainer.ckpt_dir), name_prefix="model",
                         save_replay_buffer=True)
        self.trainer = trainer
        self.clock = clock
        self._next_ckpt = 0

    def _on_training_start(self) -> None:
        self._next_ckpt = next_multiple(self.model.num_timesteps, self.save_freq)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next_ckpt:
            self._next_ckpt += self.save_freq
            self.trainer.state["wall_s"] = self.clock.wall_s()
            self.trainer.save_checkpoint(self.model)
        return True


class TrainProgress(BaseCallback):
    """The rich progress bar: steps done of the run's total, elapsed, eta, last eval reward."""

    def __init__(self, trainer) -> None:
        super().__init__()
        self.trainer = trainer
        self.cfg = trainer.cfg
        self._progress = None
        self._task = None

    def _on_training_start(self) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(TextColumn("[bold]train[/] {task.fields[name]}"),
                                  BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                                  TextColumn("eta"), TimeRemainingColumn(),
                                  TextColumn("{task.fields[status]}"))
        self._progress.start()
        self._task = self._progress.add_task(
            "train", total=self.cfg.steps, completed=self.model.num_timesteps, status="",
            name=f"{self.cfg.terrain} {self.cfg.algo}+{self.cfg.controller}")

    def _status(self) -> str:
        last = self.trainer.state.get("last_eval_reward")
        return "" if last is None else f"eval reward {last:.1f}"

    def _on_step(self) -> bool:
        if self._progress is not None and self.num_timesteps % 50 == 0:
            self._progress.update(self._task, completed=self.num_timesteps,
                                  status=self._status())
        return True

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None


def training_callbacks(trainer, eval_env, clock: TrainClock,
                       progress: bool = True) -> tuple[CallbackList, TrainProgress | None]:
    """The CallbackList for `model.learn` and its progress bar (None without one), which the
    trainer closes whatever happens."""
    bar = TrainProgress(trainer) if progress else None
    callbacks = [EpisodeLog(trainer, clock),
                 HeldOutEval(trainer, eval_env, clock, plain_lines=not progress),
                 RunCheckpoint(trainer, clock)]
    return CallbackList(callbacks + ([bar] if bar is not None else [])), bar
