"""The env's whole configuration, one dataclass tree (YAML-able via hexpipe.config).

Validated on load (`hexpipe.config.from_dict`): unknown keys, wrong types, Literal choices and
the ranges declared with `bounded` are refused with one line. Configs written before the
sensor model and bus model existed (`sensors.joint_quantization_rad`, `quat_noise_rad`, ...)
go through `upgrade_env_dict`, the one conversion path from the old layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hexpipe.config import bounded
from hexpipe.control.action_mapping import HEADING_GAIN_MAX
from hexpipe.control.cpg_config import CPGConfig
from hexpipe.control.estimator import EstimatorConfig
from hexpipe.control.periods import ControlConfig
from hexpipe.control.sensor_model import LEGACY_SENSOR_KEYS, SensorConfig, upgrade_sensor_dict
from hexpipe.sim.randomization import RandomizationConfig
from hexpipe.sim.rewards import RewardConfig


def upgrade_env_dict(env: dict) -> dict:
    """An env config dict in the current layout (old sensor sections converted, once)."""
    sensors = env.get("sensors")
    if not isinstance(sensors, dict) or not any(k in sensors for k in LEGACY_SENSOR_KEYS):
        return env
    return {**env, "sensors": upgrade_sensor_dict(sensors)}


@dataclass(frozen=True)
class TerminationConfig:
    max_tilt_rad: float = bounded(0.8, gt=0, le=3.1416)  # roll/pitch tilt of the body z axis beyond ~46 deg = a fall
    torso_contact_is_fall: bool = True  # the torso box touching the ground = a fall


@dataclass(frozen=True)
class ActionMappingConfig:
    rate_span: float = bounded(0.5, ge=0, lt=1)  # gait rate N0 (1 +- rate_span)
    turn_span: float = bounded(0.4, ge=0, lt=1)  # hip stride 1 -+ turn_span left / right
    # low-pass on the action per policy period (control.action_mapping.ActionFilter); 1: none
    filter_alpha: float = bounded(1.0, gt=0, le=1)
    # proportional heading hold on the policy's a1 [1/rad] (control.action_mapping.HeadingHold):
    # the policy wrappers apply it, not the env (the open loop has no policy); set after
    # training (scripts/set_heading_gain.py), or in a train config, where the trainer runs it
    # in the loop (learn.wrappers.HeadingHoldInLoop); 0: off
    heading_gain: float = bounded(0.0, ge=0, le=HEADING_GAIN_MAX)
    # standing start: the CPG runs open loop until every hip radius >= start_gate_radius R, then
    # the filter starts at the policy's action (control.action_mapping.ActionFilter); set after
    # training (scripts/set_start_gate.py) or in a train config (the env runs it); 0: off (no
    # shipped policy has one: docs/method.md "Low grass from standstill")
    start_gate_radius: float = bounded(0.0, ge=0, lt=1)


@dataclass(frozen=True)
class EnvConfig:
    terrain: str = "flat"  # terrain name (flat, low-grass, rocky, tall-grass) or scene.xml path
    terrain_seed: int = bounded(0, ge=0)
    difficulty: float = bounded(1.0, ge=0, le=10)
    episode_s: float = bounded(20.0, gt=0, le=3600)  # [s]
    v_tar_mps: float = bounded(0.1, ge=-2, le=2)  # target forward speed [m/s]
    vary_terrain_seed: bool = True  # new heightfield per episode (when randomization is on)
    # CPG env: share of episodes that start standing still, the CPG at rest (radius
    # STANDING_RADIUS_FRAC R) instead of on its limit cycle; reset option start= overrides.
    standing_start_prob: float = bounded(0.0, ge=0, le=1)
    joint_action_scale_rad: float = bounded(0.5, gt=0, le=3.2)  # joints env: target = home + scale * a
    control: ControlConfig = field(default_factory=ControlConfig)
    cpg: CPGConfig = field(default_factory=CPGConfig)
    action_mapping: ActionMappingConfig = field(default_factory=ActionMappingConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)  # lin_vel "estimated"
    randomization: RandomizationConfig = field(
        default_factory=lambda: RandomizationConfig(enabled=False))
