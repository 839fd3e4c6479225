"""Reward terms of the paper (Wang et al. 2025, section 4), each a small named function.

    r = lambda_v * r_v - lambda_theta * r_theta - fall_penalty * fell
        - lambda_action_rate * |a_t - a_(t-1)|^2            (ours, 0 by default)
    r_v     = 1 / (|v - v_tar| / s + 1) - 1 / (v_tar / s + 1)
              (v: forward speed [m/s]; s = speed_scale_mps, 1 m/s: the paper's form exactly)
    r_theta = 2 arccos(|q_w|)                             (q: body quaternion, w first)

v is the forward speed along the start heading averaged over the last `speed_window_s`
(`SpeedWindow`; 0: over the one policy period, the former behaviour). A tripod gait's speed
swings by more than v_tar within a stride, so with a per-period v the kinked r_v mostly
rewards a small swing -- a slow gait rate -- rather than the mean speed the paper measures
(docs/method.md "Reward weights of the shipped policies" has the numbers).

r_v is 0 at standstill and peaks at 1 - 1/(v_tar + 1) when v = v_tar. r_theta is the total
rotation angle of the body away from the start orientation (roll, pitch and yaw together), so it
also penalizes heading drift. The paper gives no weights; lambda_v = 10 and lambda_theta = 3 put
the per-step reward on the order of 1 (good for SAC's critic) and make a 0.1 rad deviation cost
about a third of the tracking reward. The fall penalty is ours: without it, ending an episode
early can look cheaper than a stretch of negative reward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexpipe.config import bounded


@dataclass(frozen=True)
class RewardConfig:
    lambda_v: float = 10.0
    lambda_theta: float = 3.0
    fall_penalty: float = 10.0
    speed_window_s: float = bounded(0.0, ge=0, le=60)  # r_v's speed: trailing mean [s]; 0: one step
    lambda_action_rate: float = bounded(0.0, ge=0, le=1e6)  # weight of |a_t - a_(t-1)|^2
    # r_v's speed scale [m/s]: 1 is the paper's r_v; smaller sharpens its peak at v_tar
    # (docs/method.md "Reward weights of the shipped policies")
    speed_scale_mps: float = bounded(1.0, gt=0, le=100)
    # weight of the roll and pitch body rates, w_x^2 + w_y^2 [(rad/s)^2] (ground truth): a
    # shaping term for "steadier than the open-loop CPG" (the roll / pitch angular
    # acceleration stds), which r_theta (the attitude angle) does not see; 0: off
    lambda_body_rate: float = bounded(0.0, ge=0, le=1e6)


def reward_velocity(v_mps: float, v_tar_mps: float, scale_mps: float = 1.0) -> float:
    """r_v: 1 / (|v - v_tar| / s + 1) - 1 / (v_tar / s + 1), s = `scale_mps` (1: the paper's)."""
    if scale_mps == 1.0:  # the paper's form, the same floats as before the scale existed
        return 1.0 / (abs(v_mps - v_tar_mps) + 1.0) - 1.0 / (v_tar_mps + 1.0)
    return 1.0 / (abs(v_mps - v_tar_mps) / scale_mps + 1.0) - 1.0 / (v_tar_mps / scale_mps + 1.0)


def cost_orientation(quat_wxyz: np.ndarray) -> float:
    """r_theta: 2 arccos(|q_w|), the body's rotation angle from the reference [rad]."""
    return 2.0 * math.acos(min(abs(float(quat_wxyz[0])), 1.0))  # scalar math: per env step


def reward_terms(v_mps: float, v_tar_mps: float, quat_wxyz: np.ndarray, fell: bool,
                 cfg: RewardConfig, action_change_sq: float = 0.0,
                 body_rate_sq: float = 0.0) -> dict[str, float]:
    """All terms, weighted; the env's reward is their sum and `info` reports each.
    `v_mps`: the (windowed) forward speed; `action_change_sq`: |a_t - a_(t-1)|^2;
    `body_rate_sq`: w_x^2 + w_y^2, the body's roll and pitch rates [(rad/s)^2]."""
    return {
        "velocity": cfg.lambda_v * reward_velocity(v_mps, v_tar_mps, cfg.speed_scale_mps),
        "orientation": -cfg.lambda_theta * cost_orientation(quat_wxyz),
        "fall": -cfg.fall_penalty * float(fell),
        "action_rate": -cfg.lambda_action_rate * float(action_change_sq),
        "body_rate": -cfg.lambda_body_rate * float(body_rate_sq),
    }


class SpeedWindow:
    """Forward speed over a trailing window: (x_now - x_(now - window)) / window.

    Until a full window has passed it averages over the time since `reset` (so the first
    step's speed is that step's). `window_steps` 1 is the per-step speed.
    """

    def __init__(self, window_steps: int, dt_s: float) -> None:
        if window_steps < 1:
            raise ValueError(f"window_steps must be >= 1, got {window_steps}")
        self.window_steps, self.dt_s = int(window_steps), float(dt_s)
        self._x = np.zeros(self.window_steps + 1)
        self.reset(0.0)

    def reset(self, x_m: float) -> None:
        self._x[:] = x_m
        self._n = 0  # steps since reset
        self._i = 0  # ring index of the newest position

    def push(self, x_m: float) -> float:
        """Record the position after one more step; returns the windowed speed [m/s]."""
        size = self.window_steps + 1
        self._i = (self._i + 1) % size
        self._x[self._i] = x_m
        self._n += 1
        k = min(self._n, self.window_steps)
        return (x_m - self._x[(self._i - k) % size]) / (k * self.dt_s)
