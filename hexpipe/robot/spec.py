"""The JetHexa as numbers: one frozen spec from which the MJCF and the leg kinematics are made.

Sources (collected with the rest in docs/hardware.md):
- Leg base positions: Wang et al. 2025, Table 2 (mm, +y left): front (93.6, +-50.805), middle
  (0, +-73.575), rear (-93.6, +-50.805). Overall size 397 x 426 x 238 mm (section 6.1).
- Link lengths and mount yaw: the public JetHexa ROS description (URDF): coxa 45.05 mm, femur
  77.03 mm, tibia to foot 123 mm; legs mounted at yaw 45 / 90 / 135 deg from +X, mirrored right.
- Masses: the URDF's masses are placeholders; we take a community JetHexa MJCF's values
  (torso 1.369 kg incl. Jetson, battery, lidar; per leg coxa 0.026, femur 0.088, tibia 0.090 kg,
  i.e. one HX-35H servo ~0.064 kg plus bracket per link) -> 2.593 kg total, inside Hiwonder's
  published 2.3-2.6 kg class.
- Servo: HX-35H, 35 kg*cm = 3.43 N*m stall torque (forcerange), 0.18 s / 60 deg at 11.1 V
  (~5.8 rad/s no load), 240 deg range (+-2.09 rad) of which the frame allows the joint ranges
  below. Position servo gains: the HX-35H's internal P loop saturates at stall torque for an error
  of a few degrees; kp = 40 N*m/rad reaches 3.43 N*m at 4.9 deg error and gives ~1 deg sag when
  standing. kv = 0.6 N*m*s/rad, armature 0.002 kg*m^2 (rotor inertia through the ~250:1 gear),
  joint damping 0.05 N*m*s/rad and frictionloss 0.03 N*m (gear train) are engineering estimates,
  to be refined with `hexpipe compare` / sysid against a real robot.

Joint sign conventions are in hexpipe/robot/names.py. At hip = knee = ankle = 0 the whole leg is
straight and horizontal along its mount yaw; the standing (home) pose has the femur 5.7 deg up
and the tibia 85 deg below horizontal (size 394 x 432 x 237 mm, torso 125 mm up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hexpipe.robot.names import JOINT_NAMES, LEGS


@dataclass(frozen=True)
class ServoSpec:
    model: str = "HX-35H"
    stall_torque_nm: float = 3.43  # 35 kg*cm
    no_load_speed_radps: float = 5.8  # 0.18 s / 60 deg at 11.1 V
    kp_nm_per_rad: float = 40.0
    kv_nms_per_rad: float = 0.6
    armature_kgm2: float = 0.002
    damping_nms_per_rad: float = 0.05
    frictionloss_nm: float = 0.03
    position_resolution_rad: float = math.radians(0.24)  # 1000 units over 240 deg


@dataclass(frozen=True)
class JetHexaSpec:
    # Leg bases in the torso frame [m], LEGS order (LF, RF, LM, RM, LR, RR).
    leg_base_xy_m: tuple[tuple[float, float], ...] = (
        (0.0936, 0.050805), (0.0936, -0.050805),
        (0.0, 0.073575), (0.0, -0.073575),
        (-0.0936, 0.050805), (-0.0936, -0.050805),
    )
    leg_mount_yaw_deg: tuple[float, ...] = (45.0, -45.0, 90.0, -90.0, 135.0, -135.0)
    coxa_length_m: float = 0.04505
    femur_length_m: float = 0.07703
    tibia_length_m: float = 0.123  # tibia joint to foot centre
    foot_radius_m: float = 0.010
    link_radius_m: float = 0.012
    # Torso collision box [m] (half sizes), centred at the torso origin = leg base plane.
    torso_half_size_m: tuple[float, float, float] = (0.115, 0.07, 0.022)
    # Electronics stack (Jetson, lidar, battery) on top: visual only; brings the height to ~238 mm.
    electronics_half_size_m: tuple[float, float, float] = (0.09, 0.06, 0.045)
    torso_mass_kg: float = 1.369
    coxa_mass_kg: float = 0.026
    femur_mass_kg: float = 0.088
    tibia_mass_kg: float = 0.090
    # Joint ranges [rad] (servo +-2.09 rad, limited by the frame and leg-leg contact).
    hip_range_rad: tuple[float, float] = (-1.2, 1.2)
    knee_range_rad: tuple[float, float] = (-1.7, 1.7)
    ankle_range_rad: tuple[float, float] = (-2.4, 1.2)
    # Home (standing) pose per leg [rad]: femur 5.7 deg up, tibia 85 deg below horizontal.
    home_leg_rad: tuple[float, float, float] = (0.0, 0.1, -1.584)
    foot_friction: float = 1.0
    servo: ServoSpec = field(default_factory=ServoSpec)
    timestep_s: float = 0.002

    @property
    def total_mass_kg(self) -> float:
        leg = self.coxa_mass_kg + self.femur_mass_kg + self.tibia_mass_kg
        return self.torso_mass_kg + 6 * leg

    @property
    def home_joint_rad(self) -> np.ndarray:
        return np.tile(np.asarray(self.home_leg_rad, dtype=np.float64), 6)

    @property
    def joint_range_rad(self) -> np.ndarray:
        """(18, 2) lower/upper limits in JOINT_NAMES order."""
        per_leg = [self.hip_range_rad, self.knee_range_rad, self.ankle_range_rad]
        return np.array(per_leg * 6, dtype=np.float64)

    def foot_in_leg_frame(self, leg_rad: np.ndarray) -> np.ndarray:
        """Foot centre in the leg mount frame (x outward along the mount, z up) [m]; (..., 3)."""
        q = np.asarray(leg_rad, dtype=np.float64)
        hip, knee, ankle = q[..., 0], q[..., 1], q[..., 2]
        radial = (self.coxa_length_m + self.femur_length_m * np.cos(knee)
                  + self.tibia_length_m * np.cos(knee + ankle))
        z = self.femur_length_m * np.sin(knee) + self.tibia_length_m * np.sin(knee + ankle)
        return np.stack([radial * np.cos(hip), radial * np.sin(hip), z], axis=-1)

    def foot_positions_body(self, joint_pos_rad: np.ndarray) -> np.ndarray:
        """Forward kinematics: (18,) joint angles -> (6, 3) foot centres in the torso frame [m].

        The hip sign is flipped on the left legs (their hip axis points down) so that a positive
        hip angle swings every foot forward.
        """
        q = np.asarray(joint_pos_rad, dtype=np.float64).reshape(6, 3)
        out = np.empty((6, 3))
        for i in range(6):
            side = 1.0 if i in (1, 3, 5) else -1.0  # right legs: +z hip axis, left: -z
            local = self.foot_in_leg_frame(np.array([side * q[i, 0], q[i, 1], q[i, 2]]))
            yaw = math.radians(self.leg_mount_yaw_deg[i])
            c, s = math.cos(yaw), math.sin(yaw)
            bx, by = self.leg_base_xy_m[i]
            out[i] = (bx + c * local[0] - s * local[1], by + s * local[0] + c * local[1],
                      local[2])
        return out

    @property
    def standing_height_m(self) -> float:
        """Torso origin height above flat ground in the home pose (feet touching)."""
        foot = self.foot_in_leg_frame(np.asarray(self.home_leg_rad))
        return float(-foot[2] + self.foot_radius_m)

    def overall_size_m(self) -> tuple[float, float, float]:
        """Length x width x height of the home pose's bounding box [m]."""
        feet = self.foot_positions_body(self.home_joint_rad)
        r = self.foot_radius_m
        length = max(feet[:, 0].max() + r, self.torso_half_size_m[0]) * 2
        width = (np.abs(feet[:, 1]).max() + r) * 2
        top = self.torso_half_size_m[2] + 2 * self.electronics_half_size_m[2]
        return float(length), float(width), float(self.standing_height_m + top)


JETHEXA = JetHexaSpec()

__all__ = ["JETHEXA", "JOINT_NAMES", "LEGS", "JetHexaSpec", "ServoSpec"]
