"""Small gymnasium wrappers used by training and evaluation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class EpisodeSpeed(gym.Wrapper):
    """Adds `episode_forward_speed` [m/s] (x displacement / time) to the last step's info."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._x0 = float(self.env.unwrapped.data.qpos[0])
        self._steps = 0
        return obs, info

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        self._steps += 1
        if term or trunc:
            elapsed = self._steps * self.env.unwrapped.dt
            info["episode_forward_speed"] = (info["x"] - self._x0) / elapsed
        return obs, reward, term, trunc, info


class HeadingHoldInLoop(gym.Wrapper):
    """The shipped heading hold (`control.action_mapping.ActionMapping.steer`) inside the
    training loop: the agent's action is steered on a1 from the observation it acted on, so a
    policy trains with the controller it ships with (as the action filter can be, inside the
    env). The env itself never applies the hold (its open-loop baseline stays plain), and
    after training `hexpipe eval` / `hexpipe run` wrap the policy with `HeadingHold` from the
    same config key, so the dynamics the agent learned are the ones it is scored and run on.
    The replay buffer keeps the agent's own (unsteered) action: the hold is part of the env."""

    def __init__(self, env: gym.Env, mapping) -> None:
        super().__init__(env)
        self.mapping = mapping
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        steered = np.asarray(self.mapping.steer(action, self._obs), dtype=np.float32)
        obs, reward, term, trunc, info = self.env.step(steered)
        self._obs = obs
        return obs, reward, term, trunc, info
