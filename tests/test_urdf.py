"""The URDF (hexpipe robot --urdf) against the MJCF built from the same spec."""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hexpipe.robot.names import JOINT_NAMES, LEGS
from hexpipe.robot.urdf import TransformModel, robot_urdf

REPO = Path(__file__).resolve().parents[1]


def test_check_urdf_accepts_both_joint_name_styles(tmp_path):
    exe = shutil.which("check_urdf")
    assert exe, "check_urdf missing: run scripts/system_deps.sh (liburdfdom-tools)"
    for style in ("hexpipe", "jethexa"):
        path = tmp_path / f"{style}.urdf"
        path.write_text(robot_urdf(joint_names=style))
        res = subprocess.run([exe, str(path)], capture_output=True, text=True, check=False)
        assert res.returncode == 0, res.stdout + res.stderr
        assert "Successfully Parsed XML" in res.stdout
        assert "root Link: base_link has 7 child(ren)" in res.stdout
    assert "coxa_joint_LF" in (tmp_path / "jethexa.urdf").read_text()


def test_link_offsets_match_the_mjcf():
    mujoco = pytest.importorskip("mujoco")  # the 'sim' extra
    from hexpipe.robot.mjcf import load_model

    model = load_model()
    root = ET.fromstring(robot_urdf())
    joints = {j.get("name"): j for j in root.iter("joint")}
    checked = 0
    for leg in LEGS:
        for kind, body in (("hip", "coxa"), ("knee", "femur"), ("ankle", "tibia")):
            origin = joints[f"{leg}_{kind}"].find("origin")
            xyz = np.array([float(v) for v in origin.get("xyz").split()])
            np.testing.assert_allclose(xyz, model.body(f"{leg}_{body}").pos, atol=1e-6)
            yaw = float(origin.get("rpy").split()[2])
            quat = model.body(f"{leg}_{body}").quat  # w x y z
            np.testing.assert_allclose(abs(quat[0]), abs(np.cos(yaw / 2)), atol=1e-9)
            mj_axis = model.jnt_axis[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                       f"{leg}_{kind}")]
            axis = [float(v) for v in joints[f"{leg}_{kind}"].find("axis").get("xyz").split()]
            np.testing.assert_allclose(axis, mj_axis, atol=1e-9)
            checked += 1
        foot = joints[f"{leg}_foot_joint"].find("origin").get("xyz").split()
        np.testing.assert_allclose([float(v) for v in foot], model.site(f"{leg}_foot").pos,
                                   atol=1e-6)
    assert checked == 18


def _compose(chain, q):
    """World pose of each link from parent->child transforms."""
    def rot(qx):
        x, y, z, w = qx
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    poses = {"base_link": (np.eye(3), np.zeros(3))}
    for parent, child, xyz, quat in chain:
        R, p = poses[parent]
        poses[child] = (R @ rot(quat), p + R @ np.asarray(xyz))
    return poses


def test_tf_model_feet_match_mujoco_forward_kinematics():
    mujoco = pytest.importorskip("mujoco")
    from hexpipe.robot.mjcf import load_model

    model = load_model()
    data = mujoco.MjData(model)
    tf = TransformModel()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-0.8, 0.8, 18)
        data.qpos[:] = 0
        data.qpos[3] = 1.0
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        poses = _compose(tf.transforms(q) + tf.static_transforms(), q)
        torso = data.body("torso")
        for leg in LEGS:
            mj_foot = torso.xmat.reshape(3, 3).T @ (data.site(f"{leg}_foot").xpos - torso.xpos)
            np.testing.assert_allclose(poses[f"{leg}_foot"][1], mj_foot, atol=1e-9)
    assert len(tf.transforms(np.zeros(18))) == len(JOINT_NAMES)


def test_robot_urdf_cli(tmp_path):
    out = tmp_path / "robot.urdf"
    res = subprocess.run([sys.executable, "-m", "hexpipe.cli", "robot", "--urdf", str(out),
                          "--joint-names", "jethexa"], cwd=REPO, capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert "coxa_joint_RM" in out.read_text()
