"""The JetHexa as URDF, generated from the same `JetHexaSpec` as the MJCF (hexpipe.robot.mjcf).

Same kinematic tree, frames and signs as the MJCF: `base_link` is the torso (MJCF body
`torso`); each leg is `{leg}_coxa` -> `{leg}_femur` -> `{leg}_tibia` -> `{leg}_foot` (fixed),
joints `{leg}_hip` / `{leg}_knee` / `{leg}_ankle` (or the JetHexa ROS names `coxa_joint_LF`,
... with `joint_names="jethexa"`), and the `imu` link at the torso centre. Link frames have +X
along the link, as in the MJCF. Masses and inertias are the MJCF's rods.

`transforms(q)` gives the parent -> child transform of every joint for 18 joint angles, named
as the URDF links, for /tf in recordings (the URDF goes in as /robot_description).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from hexpipe.robot.names import IMU_SITE, JOINT_KINDS, JOINT_NAMES, LEGS
from hexpipe.robot.spec import JETHEXA, JetHexaSpec

BASE_LINK = "base_link"
JOINT_NAME_STYLES = ("hexpipe", "jethexa")
_ROS_KIND = {"hip": "coxa", "knee": "femur", "ankle": "tibia"}
_CHILD = {"hip": "coxa", "knee": "femur", "ankle": "tibia"}


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _mjcf_number(value: float) -> float:
    return float(f"{value:.6g}")


def joint_name(leg: str, kind: str, style: str = "hexpipe") -> str:
    return f"{leg}_{kind}" if style == "hexpipe" else f"{_ROS_KIND[kind]}_joint_{leg}"


def hip_axis(leg_index: int) -> tuple[float, float, float]:
    """+ swings the foot forward on every leg (as the MJCF)."""
    return (0.0, 0.0, 1.0) if leg_index in (1, 3, 5) else (0.0, 0.0, -1.0)


PITCH_AXIS = (0.0, -1.0, 0.0)  # knee and ankle: + lifts the femur / extends the tibia


def joint_origins(spec: JetHexaSpec = JETHEXA) -> list[dict]:
    """Every movable joint in JOINT_NAMES order: parent, child, xyz, yaw, axis, range."""
    ranges = {"hip": spec.hip_range_rad, "knee": spec.knee_range_rad,
              "ankle": spec.ankle_range_rad}
    out = []
    for i, leg in enumerate(LEGS):
        bx, by = spec.leg_base_xy_m[i]
        # the numbers the MJCF prints (6 significant digits), so both files are one robot
        yaw = _mjcf_number(math.radians(spec.leg_mount_yaw_deg[i]))
        bx, by = _mjcf_number(bx), _mjcf_number(by)
        chain = [(BASE_LINK, (bx, by, 0.0), yaw, hip_axis(i)),
                 (f"{leg}_coxa", (_mjcf_number(spec.coxa_length_m), 0.0, 0.0), 0.0,
                  PITCH_AXIS),
                 (f"{leg}_femur", (_mjcf_number(spec.femur_length_m), 0.0, 0.0), 0.0,
                  PITCH_AXIS)]
        for kind, (parent, xyz, jyaw, axis) in zip(JOINT_KINDS, chain):
            out.append({"leg": leg, "kind": kind, "parent": parent,
                        "child": f"{leg}_{_CHILD[kind]}", "xyz": xyz, "yaw": jyaw,
                        "axis": axis, "range": ranges[kind]})
    return out


def fixed_frames(spec: JetHexaSpec = JETHEXA) -> list[tuple[str, str, tuple[float, ...]]]:
    """(parent, child, xyz) of the fixed joints: feet and the IMU."""
    feet = [(f"{leg}_tibia", f"{leg}_foot", (_mjcf_number(spec.tibia_length_m), 0.0, 0.0))
            for leg in LEGS]
    return [*feet, (BASE_LINK, IMU_SITE, (0.0, 0.0, 0.0))]


def _inertial(link: ET.Element, length: float, mass: float, radius: float) -> None:
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_fmt(length / 2, 0, 0), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_fmt(mass))
    ET.SubElement(inertial, "inertia", ixx=_fmt(axial), ixy="0", ixz="0", iyy=_fmt(transverse),
                  iyz="0", izz=_fmt(transverse))


def _rod_visual(link: ET.Element, length: float, radius: float, material: str) -> None:
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag)
        ET.SubElement(el, "origin", xyz=_fmt(length / 2, 0, 0), rpy=_fmt(0, math.pi / 2, 0))
        geom = ET.SubElement(el, "geometry")
        ET.SubElement(geom, "cylinder", radius=_fmt(radius), length=_fmt(length))
        if tag == "visual":
            ET.SubElement(el, "material", name=material)


def build_urdf_tree(spec: JetHexaSpec = JETHEXA, joint_names: str = "hexpipe") -> ET.Element:
    if joint_names not in JOINT_NAME_STYLES:
        raise ValueError(f"joint_names must be one of {JOINT_NAME_STYLES}, not {joint_names!r}")
    robot = ET.Element("robot", name="jethexa")
    for name, rgba in (("dark", "0.15 0.15 0.17 1"), ("accent", "0.85 0.45 0.1 1")):
        ET.SubElement(ET.SubElement(robot, "material", name=name), "color", rgba=rgba)
    base = ET.SubElement(robot, "link", name=BASE_LINK)
    hx, hy, hz = spec.torso_half_size_m
    ex, _, ez = spec.electronics_half_size_m
    m = spec.torso_mass_kg
    inertial = ET.SubElement(base, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0.01", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_fmt(m))
    ET.SubElement(inertial, "inertia", ixx=_fmt(m * (hy**2 + (hz + ez) ** 2) / 3), ixy="0",
                  ixz="0", iyy=_fmt(m * (hx**2 + (hz + ez) ** 2) / 3), iyz="0",
                  izz=_fmt(m * (hx**2 + hy**2) / 3))
    for tag in ("visual", "collision"):
        el = ET.SubElement(base, tag)
        ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(ET.SubElement(el, "geometry"), "box", size=_fmt(2 * hx, 2 * hy, 2 * hz))
        if tag == "visual":
            ET.SubElement(el, "material", name="dark")
    lengths = {"coxa": spec.coxa_length_m, "femur": spec.femur_length_m,
               "tibia": spec.tibia_length_m}
    masses = {"coxa": spec.coxa_mass_kg, "femur": spec.femur_mass_kg,
              "tibia": spec.tibia_mass_kg}
    radii = {"coxa": spec.link_radius_m, "femur": spec.link_radius_m,
             "tibia": spec.link_radius_m * 0.8}
    s = spec.servo
    for j in joint_origins(spec):
        part = _CHILD[j["kind"]]
        link = ET.SubElement(robot, "link", name=j["child"])
        _inertial(link, lengths[part], masses[part], radii[part])
        _rod_visual(link, lengths[part], radii[part], "accent" if part != "femur" else "dark")
        joint = ET.SubElement(robot, "joint", name=joint_name(j["leg"], j["kind"], joint_names),
                              type="revolute")
        ET.SubElement(joint, "parent", link=j["parent"])
        ET.SubElement(joint, "child", link=j["child"])
        ET.SubElement(joint, "origin", xyz=_fmt(*j["xyz"]), rpy=_fmt(0, 0, j["yaw"]))
        ET.SubElement(joint, "axis", xyz=_fmt(*j["axis"]))
        ET.SubElement(joint, "limit", lower=_fmt(j["range"][0]), upper=_fmt(j["range"][1]),
                      effort=_fmt(s.stall_torque_nm), velocity=_fmt(s.no_load_speed_radps))
        ET.SubElement(joint, "dynamics", damping=_fmt(s.damping_nms_per_rad),
                      friction=_fmt(s.frictionloss_nm))
    for parent, child, xyz in fixed_frames(spec):
        link = ET.SubElement(robot, "link", name=child)
        if child != IMU_SITE:
            el = ET.SubElement(link, "collision")
            ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(ET.SubElement(el, "geometry"), "sphere",
                          radius=_fmt(spec.foot_radius_m))
        joint = ET.SubElement(robot, "joint", name=f"{child}_joint", type="fixed")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=_fmt(*xyz), rpy="0 0 0")
    return robot


def robot_urdf(spec: JetHexaSpec | None = None, joint_names: str = "hexpipe") -> str:
    """The URDF document (deterministic for a given spec)."""
    tree = build_urdf_tree(spec or JETHEXA, joint_names)
    _indent(tree)
    return ('<?xml version="1.0"?>\n<!-- JetHexa hexapod, generated by hexpipe.robot.urdf from '
            'JetHexaSpec (same spec as the MJCF). Do not edit by hand. -->\n'
            + ET.tostring(tree, encoding="unicode") + "\n")


def _indent(elem: ET.Element, level: int = 0) -> None:
    """ET.indent, which Python 3.8 (the robot's) lacks."""
    pad = "\n" + "  " * level
    if len(elem):
        if not (elem.text or "").strip():
            elem.text = pad + "  "
        for child in elem:
            _indent(child, level + 1)
        if not (child.tail or "").strip():
            child.tail = pad
    if level and not (elem.tail or "").strip():
        elem.tail = pad


def _quat_xyzw(axis: tuple[float, float, float], angle: float, yaw: float) -> np.ndarray:
    """Rz(yaw) * R(axis, angle) as (x, y, z, w)."""
    half = 0.5 * angle
    ax = np.asarray(axis) * math.sin(half)
    q1 = np.array([ax[0], ax[1], ax[2], math.cos(half)])
    if yaw == 0.0:
        return q1
    qz = np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])
    x1, y1, z1, w1 = qz
    x2, y2, z2, w2 = q1
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                     w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


class TransformModel:
    """Parent -> child transforms of the URDF's joints (for /tf and /tf_static)."""

    def __init__(self, spec: JetHexaSpec = JETHEXA) -> None:
        self.joints = joint_origins(spec)
        self.fixed = fixed_frames(spec)
        assert [f"{j['leg']}_{j['kind']}" for j in self.joints] == list(JOINT_NAMES)

    def transforms(self, joint_pos_rad) -> list[tuple[str, str, tuple, np.ndarray]]:
        """(parent, child, xyz, quat_xyzw) per joint for 18 angles in JOINT_NAMES order."""
        q = np.asarray(joint_pos_rad, dtype=float).reshape(18)
        return [(j["parent"], j["child"], j["xyz"], _quat_xyzw(j["axis"], float(a), j["yaw"]))
                for j, a in zip(self.joints, q)]

    def arrays(self, joint_pos_rad) -> tuple[np.ndarray, np.ndarray]:
        """(18, 3) translations and (18, 4) quaternions (x, y, z, w) of `transforms`, vectorized
        (the recorder's /tf path)."""
        if not hasattr(self, "_axes"):
            self._axes = np.array([j["axis"] for j in self.joints], dtype=float)
            self._xyz = np.array([j["xyz"] for j in self.joints], dtype=float)
            yaw = np.array([j["yaw"] for j in self.joints], dtype=float)
            self._qz = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(0.5 * yaw),
                                 np.cos(0.5 * yaw)], axis=1)
        half = 0.5 * np.asarray(joint_pos_rad, dtype=float).reshape(18)
        v = self._axes * np.sin(half)[:, None]
        w = np.cos(half)
        z1, w1 = self._qz[:, 2], self._qz[:, 3]  # qz = (0, 0, z1, w1) times q = (v, w)
        quat = np.stack([w1 * v[:, 0] - z1 * v[:, 1],
                         w1 * v[:, 1] + z1 * v[:, 0],
                         w1 * v[:, 2] + z1 * w,
                         w1 * w - z1 * v[:, 2]], axis=1)
        return self._xyz, quat

    def frames(self) -> list[tuple[str, str]]:
        return [(j["parent"], j["child"]) for j in self.joints]

    def static_transforms(self) -> list[tuple[str, str, tuple, np.ndarray]]:
        return [(p, c, xyz, np.array([0.0, 0.0, 0.0, 1.0])) for p, c, xyz in self.fixed]
