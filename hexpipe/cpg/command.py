"""What a controller above the CPG (the policy's action mapping) tells it each period."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CPGCommand:
    rate_cpm: float  # gait rate N [cycles/min]
    hip_scale: np.ndarray  # (6,) hip amplitude multiplier per leg, LEGS order
