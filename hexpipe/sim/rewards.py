"""Reward terms of the paper (Wang et al. 2025, section 4), each a small named function.

    r = lambda_v * r_v - lambda_theta * r_theta - fall_penalty * fell
    r_v     = 1 / (|v - v_tar| + 1) - 1 / (v_tar + 1)    (v: forward speed [m/s])
    r_theta = 2 arccos(|q_w|)                             (q: body quaternion, w first)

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


@dataclass(frozen=True)
class RewardConfig:
    lambda_v: float = 10.0
    lambda_theta: float = 3.0
    fall_penalty: float = 10.0


def reward_velocity(v_mps: float, v_tar_mps: float) -> float:
    """r_v: 1 / (|v - v_tar| + 1) - 1 / (v_tar + 1)."""
    return 1.0 / (abs(v_mps - v_tar_mps) + 1.0) - 1.0 / (v_tar_mps + 1.0)


def cost_orientation(quat_wxyz: np.ndarray) -> float:
    """r_theta: 2 arccos(|q_w|), the body's rotation angle from the reference [rad]."""
    return 2.0 * math.acos(min(abs(float(quat_wxyz[0])), 1.0))  # scalar math: per env step


def reward_terms(v_mps: float, v_tar_mps: float, quat_wxyz: np.ndarray, fell: bool,
                 cfg: RewardConfig) -> dict[str, float]:
    """All terms, weighted; the env's reward is their sum and `info` reports each."""
    return {
        "velocity": cfg.lambda_v * reward_velocity(v_mps, v_tar_mps),
        "orientation": -cfg.lambda_theta * cost_orientation(quat_wxyz),
        "fall": -cfg.fall_penalty * float(fell),
    }
