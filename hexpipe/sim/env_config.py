"""The env's whole configuration, one dataclass tree (YAML-able via hexpipe.config).

Validated on load (`hexpipe.config.from_dict`): unknown keys, wrong types, Literal choices and
the ranges declared with `bounded` are refused with one line. Configs written before the
sensor model and bus model existed (`sensors.joint_quantization_rad`, `quat_noise_rad`, ...)
go through `upgrade_env_dict`, the one conversion path from the old layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hexpipe.config import bounded
from hexpipe.control.periods import ControlConfig
from hexpipe.control.sensor_model import SensorConfig
from hexpipe.sim.randomization import RandomizationConfig
from hexpipe.sim.rewards import RewardConfig

# The sensors section before the one sensor model: these numbers were the training noise,
# now the `train` preset; the env then refreshed every joint every step (bus "ideal").
LEGACY_SENSOR_KEYS = ("joint_quantization_rad", "joint_noise_rad", "gyro_noise_radps",
                      "accel_noise_mps2", "quat_noise_rad", "lin_vel_noise_mps")


def upgrade_env_dict(env: dict) -> dict:
    """An env config dict in the current layout (old sensor sections converted, once)."""
    sensors = env.get("sensors")
    if not isinstance(sensors, dict) or not any(k in sensors for k in LEGACY_SENSOR_KEYS):
        return env
    new = {k: v for k, v in sensors.items() if k not in LEGACY_SENSOR_KEYS}
    new.setdefault("preset", "train")
    new.setdefault("bus", "ideal")
    return {**env, "sensors": new}


@dataclass(frozen=True)
class CPGConfig:
    gait: str = "tripod"
    rate_cpm: float = bounded(60.0, gt=0, le=600)  # nominal gait rate N [cycles/min] -> 1 s period
    params: dict = field(default_factory=dict)  # CPGParams overrides (sigma, lambda, ...)
    mapping: dict = field(default_factory=dict)  # JointMapping overrides (defaults there)


@dataclass(frozen=True)
class TerminationConfig:
    max_tilt_rad: float = bounded(0.8, gt=0, le=3.1416)  # roll/pitch tilt of the body z axis beyond ~46 deg = a fall
    torso_contact_is_fall: bool = True  # the torso box touching the ground = a fall


@dataclass(frozen=True)
class ActionMappingConfig:
    rate_span: float = bounded(0.5, ge=0, lt=1)  # gait rate N0 (1 +- rate_span)
    turn_span: float = bounded(0.4, ge=0, lt=1)  # hip stride 1 -+ turn_span left / right


@dataclass(frozen=True)
class EnvConfig:
    terrain: str = "flat"  # terrain name (flat, low-grass, rocky, tall-grass) or scene.xml path
    terrain_seed: int = bounded(0, ge=0)
    difficulty: float = bounded(1.0, ge=0, le=10)
    episode_s: float = bounded(20.0, gt=0, le=3600)  # [s]
    v_tar_mps: float = bounded(0.1, ge=-2, le=2)  # target forward speed [m/s]
    vary_terrain_seed: bool = True  # new heightfield per episode (when randomization is on)
    joint_action_scale_rad: float = bounded(0.5, gt=0, le=3.2)  # joints env: target = home + scale * a
    control: ControlConfig = field(default_factory=ControlConfig)
    cpg: CPGConfig = field(default_factory=CPGConfig)
    action_mapping: ActionMappingConfig = field(default_factory=ActionMappingConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    randomization: RandomizationConfig = field(
        default_factory=lambda: RandomizationConfig(enabled=False))
