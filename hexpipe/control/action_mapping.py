"""The action mapping: 2 policy outputs in [-1, 1] -> the two CPG parameters the policy tunes.

The paper says the policy fine-tunes "specific parameters" of the CPG without naming them. We
pick the pair that gives the policy both forward speed and heading:

| action | CPG parameter                 | mapping                                               |
|--------|-------------------------------|-------------------------------------------------------|
| a[0]   | gait rate N [cycles/min]      | N = N0 * (1 + rate_span * a0), N0 = the gait's rate   |
| a[1]   | left/right stride asymmetry d | hip amplitude scale: left 1 - turn_span * a1,         |
|        |                               |                      right 1 + turn_span * a1         |

a = (0, 0) is the open-loop CPG (the baseline every policy must beat). a1 > 0 lengthens the
right legs' stride, which yaws the robot to the left (counter-clockwise seen from above).
Speed is roughly proportional to N (stride length times step frequency) and heading rate to d,
so the two outputs are close to decoupled. Actions are clipped to [-1, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexpipe.cpg.command import CPGCommand
from hexpipe.robot.names import LEFT_LEGS, RIGHT_LEGS

__all__ = ["ACTION_SIZE", "ActionMapping", "CPGCommand"]

ACTION_SIZE = 2
_LEFT_MASK = np.isin(np.arange(6), LEFT_LEGS).astype(np.float64)
_RIGHT_MASK = np.isin(np.arange(6), RIGHT_LEGS).astype(np.float64)
_SIDE_SIGN = _RIGHT_MASK - _LEFT_MASK  # -1 left, +1 right


@dataclass(frozen=True)
class ActionMapping:
    rate_span: float = 0.5  # a0 = +-1 -> N0 * (1 +- 0.5)
    turn_span: float = 0.4  # a1 = +-1 -> stride 1 -+ 0.4 on the left, 1 +- 0.4 on the right

    def apply(self, action: np.ndarray, nominal_rate_cpm: float) -> CPGCommand:
        a0, a1 = np.asarray(action, dtype=np.float64).reshape(ACTION_SIZE).tolist()
        a0, a1 = min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)
        rate = nominal_rate_cpm * (1.0 + self.rate_span * a0)
        # left 1 - turn_span a1, right 1 + turn_span a1 (the same floats, in two numpy ops)
        scale = (self.turn_span * a1) * _SIDE_SIGN
        scale += 1.0
        return CPGCommand(rate_cpm=float(rate), hip_scale=scale)

    def to_dict(self) -> dict:
        return {"type": "rate_and_turn", "rate_span": self.rate_span,
                "turn_span": self.turn_span,
                "a0": "gait rate N = N0 * (1 + rate_span * a0)",
                "a1": "hip stride scale left 1 - turn_span * a1, right 1 + turn_span * a1"}
