"""The training callback: progress bar, progress.csv, periodic eval, best model, checkpoints."""

from __future__ import annotations

import time

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from hexpipe.learn.evaluation import EVAL_FIELDS, PROGRESS_FIELDS, append_csv, evaluate


class TrainCallback(BaseCallback):
    def __init__(self, trainer, eval_env, progress: bool = True) -> None:
        super().__init__()
        self.trainer = trainer
        self.cfg = trainer.cfg
        self.eval_env = eval_env
        self.show_progress = progress
        self._start = time.perf_counter()
        self._wall0 = float(trainer.state.get("wall_s") or 0.0)
        self._ep = [dict(reward=0.0, length=0) for _ in range(self.cfg.n_envs)]
        self._progress = None
        self._task = None
        self._next_eval = None
        self._next_ckpt = None
        self._steps_at_start = 0

    def wall_s(self) -> float:
        return self._wall0 + time.perf_counter() - self._start

    def _on_training_start(self) -> None:
        done = self.num_timesteps
        self._steps_at_start = done
        self._next_eval = (done // self.cfg.eval_every + 1) * self.cfg.eval_every
        self._next_ckpt = (done // self.cfg.checkpoint_every + 1) * self.cfg.checkpoint_every
        if self.show_progress:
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
                "train", total=self.cfg.steps, completed=done, status="",
                name=f"{self.cfg.terrain} {self.cfg.algo}+{self.cfg.controller}")

    def close_progress(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None

    def _status(self) -> str:
        last = self.trainer.state.get("last_eval_reward")
        return "" if last is None else f"eval reward {last:.1f}"

    def _on_step(self) -> bool:
        if self.n_calls % 100 == 0:  # an unstable sim poisons the replay buffer: stop early
            from hexpipe.guards import check_physics

            for env in getattr(self.training_env, "envs", []):
                u = env.unwrapped
                check_physics(u.model, u.data, "training env")
        infos = self.locals.get("infos", [])
        rewards = self.locals.get("rewards", np.zeros(len(infos)))
        dones = self.locals.get("dones", np.zeros(len(infos), bool))
        for i, info in enumerate(infos):
            ep = self._ep[i]
            ep["reward"] += float(rewards[i])
            ep["length"] += 1
            for name, value in info.get("reward_terms", {}).items():
                self.logger.record_mean(f"reward/{name}", value)
            if dones[i]:
                append_csv(self.trainer.run_dir / "progress.csv", PROGRESS_FIELDS, {
                    "env_steps": self.num_timesteps, "wall_s": round(self.wall_s(), 2),
                    "episode_reward": round(ep["reward"], 4), "episode_length": ep["length"],
                    "forward_speed": round(float(info.get("episode_forward_speed", np.nan)), 4),
                    "eval_reward": self.trainer.state.get("last_eval_reward")})
                self._ep[i] = dict(reward=0.0, length=0)
        if self.num_timesteps >= self._next_eval:
            self._next_eval += self.cfg.eval_every
            self._evaluate()
        if self.num_timesteps >= self._next_ckpt:
            self._next_ckpt += self.cfg.checkpoint_every
            self.trainer.state["wall_s"] = self.wall_s()
            self.trainer.save_checkpoint(self.model)
        if self._progress is not None and self.num_timesteps % 50 == 0:
            self._progress.update(self._task, completed=self.num_timesteps,
                                  status=self._status())
        return True

    def _evaluate(self) -> None:
        baseline = (self.trainer.state.get("open_loop_eval") or {}).get("eval_reward")
        result = evaluate(self.model, self.eval_env, self.cfg, baseline_reward=baseline)
        state = self.trainer.state
        state["last_eval_reward"] = round(result["eval_reward"], 4)
        for key, value in result.items():
            self.logger.record(f"eval/{key}", float(value))
        append_csv(self.trainer.run_dir / "evaluations.csv", EVAL_FIELDS,
                   {"env_steps": self.num_timesteps, "wall_s": round(self.wall_s(), 2),
                    **{k: (round(v, 4) if isinstance(v, float) else v)
                       for k, v in result.items()}})
        if result["success"] and state.get("first_success_step") is None:
            state["first_success_step"] = int(self.num_timesteps)
            state["first_success_wall_s"] = round(self.wall_s(), 1)
        if result["eval_reward"] > (state.get("best_eval_reward") or -np.inf):
            state["best_eval_reward"] = result["eval_reward"]
            self.model.save(str(self.trainer.run_dir / "best_model.zip"))
        if self._progress is None:  # no terminal (nohup, CI, a sweep): one plain line
            print(self.eval_line(result), flush=True)

    def eval_line(self, result: dict) -> str:
        """One line per evaluation: steps, reward, speed, falls, eta (from this session's rate)."""
        done, total = int(self.num_timesteps), int(self.cfg.steps)
        elapsed = time.perf_counter() - self._start
        new = done - self._steps_at_start
        eta = (total - done) * elapsed / new if new > 0 else float("nan")
        return (f"eval {done}/{total} steps: reward {result['eval_reward']:.1f}, speed "
                f"{result['eval_forward_speed']:.3f} m/s, falls {int(result['eval_falls'])}, "
                f"eta {eta / 60:.1f} min")
