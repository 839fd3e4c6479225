"""The interface between the control loop and a robot (real JetHexa or MuJoCo stand-in)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hexpipe.control.frame import SensorFrame

__all__ = ["Backend", "SensorFrame"]


class Backend(Protocol):
    """What `hexpipe run` drives. A hardware backend ignores `advance`; sim steps physics."""

    name: str

    def start(self) -> SensorFrame: ...

    def read(self) -> SensorFrame: ...

    def command(self, joint_targets_rad: np.ndarray, move_time_s: float) -> None: ...

    def advance(self, dt_s: float) -> None: ...

    def close(self) -> None: ...
