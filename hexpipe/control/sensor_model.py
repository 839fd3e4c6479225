"""The one sensor model: what the JetHexa's sensors give, as named presets (numpy only).

The simulated robot (`hexpipe.sim.robot.SimRobot`), which both the training env and the `sim`
backend of `hexpipe run` drive, degrades MuJoCo's perfect sensors with these numbers. Sources
are in docs/hardware.md.

- `robot`: what the JetHexa gives (the `sim` backend's default).
- `train`: `robot` with wider noise and bias ranges, so the policy does not learn to rely on
  the exact numbers (the training env's default).

Every preset has accelerometer bias, and the MPU6050's digital low-pass filter is modelled as
a first-order lag with the delay the datasheet gives for the DLPF_CFG the robot's driver sets
(`hexpipe.runtime.hiwonder.mpu6050.MPU6050(dlpf_cfg=3)`: accel 44 Hz / 4.9 ms, gyro 42 Hz /
4.8 ms). Noise is white per sample; biases are drawn once per episode (run) from U(-b, b) per
axis; all noise standard deviations are multiplied by the parameter set's
`sensor_noise_scale`.

`SensorConfig` is what configs name: a preset, the bus model (`bus`, see
`hexpipe.control.bus_model`) and the source of the body velocity in the observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from hexpipe.config import bounded
from hexpipe.control.bus_model import BusKind

# MPU6050 register map rev 4.2, CONFIG (0x1A) table: DLPF_CFG -> (accel delay, gyro delay) [s]
DLPF_DELAY_S: dict[int, tuple[float, float]] = {
    0: (0.0, 0.00098), 1: (0.002, 0.0019), 2: (0.003, 0.0028), 3: (0.0049, 0.0048),
    4: (0.0085, 0.0083), 5: (0.0138, 0.0134), 6: (0.019, 0.0186)}
ROBOT_DLPF_CFG = 3  # what hexpipe.runtime.hiwonder.mpu6050.MPU6050 writes by default

HX35H_RESOLUTION_RAD = math.radians(240.0 / 1000.0)  # 1000 position units over 240 deg


@dataclass(frozen=True)
class SensorNoise:
    """The numbers of one preset. Std devs are per sample; biases are U(-b, b) per axis."""

    joint_resolution_rad: float  # readback quantization step
    joint_noise_rad: float  # white noise before quantization
    gyro_noise_radps: float
    gyro_bias_radps: float
    accel_noise_mps2: float
    accel_bias_mps2: float
    dlpf_cfg: int  # MPU6050 CONFIG.DLPF_CFG (0..6): lag of gyro and accel
    lin_vel_noise_mps: float  # only with lin_vel_source "true" (a sim-only velocimeter)

    @property
    def accel_lag_s(self) -> float:
        return DLPF_DELAY_S[self.dlpf_cfg][0]

    @property
    def gyro_lag_s(self) -> float:
        return DLPF_DELAY_S[self.dlpf_cfg][1]


PRESETS: dict[str, SensorNoise] = {
    "robot": SensorNoise(
        # HX-35H readback: 1000 units over 240 deg -> 0.24 deg steps; the quantization
        # dominates the servo's own noise, so no extra noise.
        joint_resolution_rad=HX35H_RESOLUTION_RAD,
        joint_noise_rad=0.0,
        # MPU6050 gyro: datasheet rate noise 0.005 deg/s/sqrt(Hz) (0.0025 rad/s at 44 Hz
        # bandwidth); body vibration on a walking robot dominates -> 0.01 rad/s. The driver
        # removes a power-on bias (MPU6050.calibrate_gyro_bias); what remains, U(+-0.02).
        gyro_noise_radps=0.01,
        gyro_bias_radps=0.02,
        # MPU6050 accel: 400 ug/sqrt(Hz) (0.026 m/s^2 at 44 Hz) plus vibration -> 0.05 m/s^2;
        # zero-g offset is +-50 mg typical uncalibrated and the driver does not calibrate it;
        # 0.1 m/s^2 assumes a factory-trimmed part at room temperature.
        accel_noise_mps2=0.05,
        accel_bias_mps2=0.1,
        dlpf_cfg=ROBOT_DLPF_CFG,
        lin_vel_noise_mps=0.02,
    ),
    "train": SensorNoise(
        joint_resolution_rad=HX35H_RESOLUTION_RAD,
        # Wider than the robot: readback jitter of a unit (0.004 rad) happens on a loaded servo.
        joint_noise_rad=0.002,
        gyro_noise_radps=0.02,  # 2x robot
        gyro_bias_radps=0.03,  # 1.5x robot
        accel_noise_mps2=0.1,  # 2x robot
        accel_bias_mps2=0.2,  # 2x robot: covers an uncalibrated part's 50 mg
        dlpf_cfg=ROBOT_DLPF_CFG,
        lin_vel_noise_mps=0.02,
    ),
}
SensorPreset = Literal["robot", "train"]


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors the simulated robot has and where the observed body velocity comes from."""

    preset: SensorPreset = "train"  # robot | train (see PRESETS)
    bus: BusKind = "lx115200"  # lx115200: joints read round-robin as on the robot; ideal: all
    # "estimated": IMU + leg odometry (what the robot can do); "true": a velocimeter with
    # lin_vel_noise_mps noise (sim only; the robot has none and falls back to the estimator).
    lin_vel_source: Literal["true", "estimated"] = "true"
    attitude_tau_s: float = bounded(1.0, gt=0, le=100)  # attitude filter time constant [s]
    # The observation's quaternion: "quat" the filter's (yaw = integral of the biased gyro),
    # "heading_free" yaw removed (roll/pitch only; docs/method.md "Heading-free attitude"),
    # "heading_relative" the filter's on a gyro whose bias was averaged from
    # `gyro_bias_samples` stationary readings before the walk, yaw relative to the heading at
    # the walk's start (docs/method.md "Heading-relative attitude").
    attitude_obs: Literal["quat", "heading_free", "heading_relative"] = "quat"
    # heading_relative: stationary gyro readings averaged into the bias (100: 0.5 s at the
    # MPU6050's 200 Hz read rate of MPU6050.calibrate_gyro_bias's default interval)
    gyro_bias_samples: int = bounded(100, ge=1, le=100_000)

    @property
    def noise(self) -> SensorNoise:
        return PRESETS[self.preset]


# The sensors section before this model: its numbers were the training noise (now the `train`
# preset), and the env then refreshed every joint every step (bus "ideal").
LEGACY_SENSOR_KEYS = ("joint_quantization_rad", "joint_noise_rad", "gyro_noise_radps",
                      "accel_noise_mps2", "quat_noise_rad", "lin_vel_noise_mps")


def upgrade_sensor_dict(sensors: dict | None) -> dict:
    """A sensors section of the old layout as a SensorConfig dict (the one conversion)."""
    sensors = dict(sensors or {})
    if not any(k in sensors for k in LEGACY_SENSOR_KEYS):
        return sensors
    new = {k: v for k, v in sensors.items() if k not in LEGACY_SENSOR_KEYS}
    new.setdefault("preset", "train")
    new.setdefault("bus", "ideal")
    return new
