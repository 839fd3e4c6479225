"""Evaluation episodes and the CSV logs of training (used by the trainer and its callback)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from hexpipe.learn.config import TrainConfig

PROGRESS_FIELDS = ("env_steps", "wall_s", "episode_reward", "episode_length", "forward_speed",
                   "eval_reward")
EVAL_FIELDS = ("env_steps", "wall_s", "eval_reward", "eval_forward_speed", "eval_speed_error",
               "eval_falls", "success")


def evaluate(model, env, cfg: TrainConfig, episodes: int | None = None,
             baseline_reward: float | None = None) -> dict:
    """Deterministic episodes on the validation terrain seeds (`cfg.eval_seed_base` + k: not
    `hexpipe eval`'s) with nominal physics.

    success = no falls, mean speed within `success_speed_tolerance` of v_tar, and (when a
    baseline is given) a higher reward than the open-loop CPG on the same seeds.
    """
    v_tar = env.unwrapped.cfg.v_tar_mps
    rewards, speeds, falls = [], [], 0
    for k in range(episodes or cfg.eval_episodes):
        obs, _ = env.reset(seed=cfg.eval_seed_base + k,
                           options={"terrain_seed": cfg.eval_seed_base + k})
        total, done, info = 0.0, False, {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, term, trunc, info = env.step(action)
            total += reward
            done = term or trunc
        rewards.append(total)
        speeds.append(info["episode_forward_speed"])
        falls += int(info["fell"])
    speed = float(np.mean(speeds))
    error = abs(speed - v_tar)
    reward = float(np.mean(rewards))
    beats = baseline_reward is None or reward > baseline_reward
    return {"eval_reward": reward, "eval_forward_speed": speed,
            "eval_speed_error": error, "eval_falls": falls,
            "success": bool(falls == 0 and error <= cfg.success_speed_tolerance * v_tar
                            and beats)}


def append_csv(path: Path, fields: tuple[str, ...], row: dict) -> None:
    new = not path.is_file()
    with path.open("a", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        if new:
            writer.writeheader()
        writer.writerow({k: row.get(k) for k in fields})
