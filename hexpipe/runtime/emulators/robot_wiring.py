"""The physical side of an emulated JetHexa: joints wired to the emulated bus's servos.

A real robot's joint turns a servo horn: `wiring[joint] = (servo id, direction, offset_units)`
says which servo, which way, and how far its horn is trimmed. `WiredRobot` moves joints the way
hands do (ServoBusEmulator.set_position on a limp servo), so bring-up procedures can be tested
against a robot wired wrong on purpose (`miswired`). A joint whose servo is absent from the
emulator moves nothing (a missing servo).
"""

from __future__ import annotations

import numpy as np

from hexpipe.robot.names import JOINT_NAMES, RIGHT_LEGS
from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator

CENTER_UNITS = 500.0
UNITS_PER_RAD = 1000.0 / np.radians(240.0)  # HX-35H, as the driver (restated on purpose)


class WiredRobot:
    def __init__(self, emu: ServoBusEmulator, wiring: dict[str, tuple[int, int, float]]) -> None:
        self.emu = emu
        self.wiring = dict(wiring)
        self.q = np.zeros(len(JOINT_NAMES))

    def units(self, joint: str, rad: float) -> float:
        sid, direction, offset = self.wiring[joint]
        return CENTER_UNITS + offset + direction * rad * UNITS_PER_RAD

    def set_joint(self, joint: str, rad: float) -> None:
        i = JOINT_NAMES.index(joint)
        self.q[i] = rad
        sid = self.wiring[joint][0]
        if sid in self.emu.servos:
            self.emu.set_position(sid, self.units(joint, rad))

    def place(self, q) -> None:
        for joint, rad in zip(JOINT_NAMES, np.asarray(q, dtype=float)):
            self.set_joint(joint, float(rad))

    def joint_rad(self, joint: str) -> float:
        sid, direction, offset = self.wiring[joint]
        return (self.emu.position(sid) - CENTER_UNITS - offset) / (direction * UNITS_PER_RAD)


def miswired_wiring(seed: int = 0, swap=("LM_knee", "LM_ankle"), missing="RR_ankle"
                    ) -> tuple[dict[str, tuple[int, int, float]], int | None]:
    """ids 1..18 leg by leg, except: `swap` exchanges two joints' ids, every right-side servo
    is mirrored (direction -1), every horn has an offset of up to +-40 units; `missing` gives
    the id to leave off the bus. Returns (wiring, missing id)."""
    rng = np.random.default_rng(seed)
    wiring = {}
    for i, joint in enumerate(JOINT_NAMES):
        leg = i // 3
        direction = -1 if leg in RIGHT_LEGS else 1
        offset = float(rng.integers(-40, 41))
        wiring[joint] = (i + 1, direction, offset)
    if swap:
        a, b = swap
        (ia, da, oa), (ib, db, ob) = wiring[a], wiring[b]
        wiring[a], wiring[b] = (ib, da, oa), (ia, db, ob)
    missing_id = wiring[missing][0] if missing else None
    return wiring, missing_id
