"""The one observation builder: sim env, robot runtime and log replay all call `build_observation`.

| index  | meaning                                   | unit   | frame / order                  |
|--------|-------------------------------------------|--------|--------------------------------|
| 0..3   | body orientation quaternion (w, x, y, z)  | -      | world -> body, w >= 0          |
| 4..6   | body linear velocity (vx, vy, vz)         | m/s    | body frame (x fwd, y left, z up)|
| 7..9   | body angular velocity (wx, wy, wz)        | rad/s  | body frame                     |
| 10..27 | joint angles                              | rad    | JOINT_NAMES order              |
| 28..45 | joint velocities                          | rad/s  | JOINT_NAMES order              |

JOINT_NAMES order is leg-major LF, RF, LM, RM, LR, RR; hip, knee, ankle inside a leg.
The quaternion is sign-canonicalised (w >= 0) so q and -q, the same rotation, give one input.
No scaling happens here: any normalization belongs inside the policy (and its ONNX graph).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexpipe.robot.names import JOINT_NAMES

OBS_SIZE = 46
N_JOINTS = 18


@dataclass(frozen=True)
class ObsField:
    name: str
    start: int
    size: int
    unit: str
    description: str

    @property
    def slice(self) -> slice:
        return slice(self.start, self.start + self.size)


OBS_LAYOUT: tuple[ObsField, ...] = (
    ObsField("quat_wxyz", 0, 4, "-", "body orientation quaternion (w, x, y, z), w >= 0"),
    ObsField("lin_vel_body", 4, 3, "m/s", "body-frame linear velocity"),
    ObsField("ang_vel_body", 7, 3, "rad/s", "body-frame angular velocity"),
    ObsField("joint_pos", 10, 18, "rad", "joint angles, JOINT_NAMES order"),
    ObsField("joint_vel", 28, 18, "rad/s", "joint velocities, JOINT_NAMES order"),
)
FIELDS = {f.name: f for f in OBS_LAYOUT}


def build_observation(
    quat_wxyz: np.ndarray,
    lin_vel_body_mps: np.ndarray,
    ang_vel_body_radps: np.ndarray,
    joint_pos_rad: np.ndarray,
    joint_vel_radps: np.ndarray,
) -> np.ndarray:
    """Concatenate the proprioceptive state into the 46-vector the policy sees (float32)."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64).reshape(4).tolist()
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0:
        w, x, y, z, norm = 1.0, 0.0, 0.0, 0.0, 1.0
    if w < 0:
        norm = -norm  # the same rotation with w >= 0
    out = np.empty(OBS_SIZE, dtype=np.float32)
    out[0:4] = (w / norm, x / norm, y / norm, z / norm)  # 4
    out[4:7] = np.asarray(lin_vel_body_mps).reshape(3)  # 3
    out[7:10] = np.asarray(ang_vel_body_radps).reshape(3)  # 3
    out[10:28] = np.asarray(joint_pos_rad).reshape(N_JOINTS)  # 18
    out[28:46] = np.asarray(joint_vel_radps).reshape(N_JOINTS)  # 18
    return out


def split_observation(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Inverse of `build_observation`: a dict of named fields (views into `obs`)."""
    obs = np.asarray(obs)
    if obs.shape[-1] != OBS_SIZE:
        raise ValueError(f"observation has {obs.shape[-1]} values, expected {OBS_SIZE}")
    return {f.name: obs[..., f.slice] for f in OBS_LAYOUT}


def layout_table() -> list[dict]:
    """The layout as plain data (travels in ONNX metadata and recordings)."""
    rows = []
    for f in OBS_LAYOUT:
        for k in range(f.size):
            if f.name.startswith("joint"):
                label = JOINT_NAMES[k]
            elif f.name == "quat_wxyz":
                label = "wxyz"[k]
            else:
                label = "xyz"[k]
            rows.append({"index": f.start + k, "field": f.name, "component": label,
                         "unit": f.unit})
    return rows
