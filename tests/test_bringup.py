"""Bring-up (hexpipe robot scan | calibrate | check) against the pty servo-bus emulator and the
fake MPU6050, on a robot wired wrong on purpose: two servos with swapped ids, the right side
mirrored, every horn offset, one servo missing."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hexpipe.robot.names import JOINT_NAMES, RIGHT_LEGS
from hexpipe.runtime.emulators.fake_mpu6050 import FakeMPU6050
from hexpipe.runtime.emulators.robot_wiring import WiredRobot, miswired_wiring
from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
from hexpipe.runtime.hiwonder import bringup
from hexpipe.runtime.hiwonder.calibration import Calibration
from hexpipe.runtime.hiwonder.mpu6050 import MPU6050
from hexpipe.runtime.hiwonder.servo_bus import ServoBus

REPO = Path(__file__).resolve().parents[1]


class HandsOperator(bringup.Operator):
    """The person at the robot: pushes the joint asked for, puts it back, places the stance."""

    def __init__(self, robot: WiredRobot, answer: bool = True) -> None:
        self.robot, self.answer = robot, answer
        self.said: list[str] = []
        self.questions: list[str] = []
        self._held: tuple[str, float] | None = None

    def say(self, text: str) -> None:
        self.said.append(text)

    def request(self, step, joint, text) -> None:
        self.said.append(text)
        if step == "push":
            before = self.robot.q[JOINT_NAMES.index(joint)]
            self._held = (joint, before)
            self.robot.set_joint(joint, before + math.radians(20))
        elif step == "release" and self._held:
            self.robot.set_joint(*self._held)
            self._held = None
        elif step == "stance":
            self.robot.place(bringup.ZERO_STANCE_RAD)

    def confirm(self, text: str) -> bool:
        self.questions.append(text)
        return self.answer


@pytest.fixture()
def miswired():
    wiring, missing_id = miswired_wiring(seed=3)
    ids = [i for i in range(1, 19) if i != missing_id]
    with ServoBusEmulator(ids=ids) as emu:
        robot = WiredRobot(emu, wiring)
        robot.place(np.tile([0.0, 0.3, -1.2], 6))  # somewhere, not the stance
        with ServoBus(emu.port, timeout_s=0.01) as bus:
            yield robot, bus, wiring, missing_id


def test_scan_lists_answering_servos_with_voltage_temperature_position(miswired):
    robot, bus, wiring, missing_id = miswired
    robot.emu.set_vin_mv(11800)
    robot.emu.set_temp_c(41, servo_id=5)
    rows = bringup.scan(bus, range(1, 25))
    assert [r["id"] for r in rows] == [i for i in range(1, 19) if i != missing_id]
    by_id = {r["id"]: r for r in rows}
    assert by_id[5]["temperature_c"] == 41 and by_id[1]["voltage_v"] == pytest.approx(11.8)
    joint = next(j for j, w in wiring.items() if w[0] == 4)
    assert by_id[4]["position_units"] == pytest.approx(robot.units(joint, robot.q[
        JOINT_NAMES.index(joint)]), abs=1)


def test_calibrate_finds_every_fault_of_a_miswired_robot(miswired, tmp_path):
    robot, bus, wiring, missing_id = miswired
    operator = HandsOperator(robot)
    result = bringup.calibrate(bus, operator, ids=range(1, 25), watch_timeout_s=1.0,
                               poll_s=0.01)
    kinds = result.kinds()
    missing = [j for j, w in wiring.items() if w[0] == missing_id]
    assert kinds["missing"] == missing
    assert sorted(kinds["swapped"]) == ["LM_ankle", "LM_knee"]
    right = [j for i, j in enumerate(JOINT_NAMES) if i // 3 in RIGHT_LEGS and j not in missing]
    assert sorted(kinds["direction"]) == sorted(right)
    offsets = [j for j, w in wiring.items() if abs(w[2]) >= 5 and j not in missing]
    assert sorted(kinds["offset"]) == sorted(offsets)
    assert "no_reach" not in kinds
    # what it found is the truth
    for joint, (sid, direction, offset) in wiring.items():
        if joint in missing:
            assert joint not in result.found
            continue
        got = result.found[joint]
        assert (got["id"], got["direction"]) == (sid, direction), joint
        assert got["offset_units"] == pytest.approx(offset, abs=1.0), joint
    assert not result.calibration.verified  # one joint missing: not a complete calibration
    # the file still holds everything that was found
    path = tmp_path / "partial.yaml"
    result.calibration.save(path)
    loaded = Calibration.load(path)
    for i, joint in enumerate(JOINT_NAMES):
        if joint in result.found:
            assert loaded.joints[i].id == result.found[joint]["id"]
            assert loaded.joints[i].direction == result.found[joint]["direction"]
    # the procedure asked before unloading; no powered moves with a joint missing
    assert len(operator.questions) == 1


def test_calibrate_complete_robot_writes_a_calibration_the_runtime_uses(tmp_path):
    wiring, _ = miswired_wiring(seed=5, missing=None)
    with ServoBusEmulator(n=18) as emu:
        robot = WiredRobot(emu, wiring)
        robot.place(np.zeros(18))
        with ServoBus(emu.port, timeout_s=0.01) as bus:
            operator = HandsOperator(robot)
            result = bringup.calibrate(bus, operator, ids=range(1, 19), watch_timeout_s=1.0,
                                       poll_s=0.01, move_time_ms=100)
    kinds = result.kinds()
    assert "missing" not in kinds and "no_reach" not in kinds, result.findings
    assert len(operator.questions) == 1 + 18  # unload, then one per powered move
    cal = result.calibration
    assert cal.verified
    path = tmp_path / "calibration.yaml"
    cal.save(path)
    loaded = Calibration.load(path)
    q = np.tile([0.2, -0.3, -1.0], 6)
    expected = [robot.units(j, q[i]) for i, j in enumerate(JOINT_NAMES)]
    np.testing.assert_allclose(loaded.to_units(q, clip=False), expected, atol=1.0)
    # the ankles' -2.4 rad limit lies beyond the servo's 0..1000 units: reported
    assert {j for j in kinds["limit"]} >= {"LF_ankle", "RR_ankle"}


def test_calibrate_cli_scripted(tmp_path):
    """--yes on the CLI: a scripted run against the emulator with a robot already standing
    still in the stance finds no joint motion and reports every joint missing, one line each."""
    from typer.testing import CliRunner

    from hexpipe.cli import app

    out = tmp_path / "cal.yaml"
    # in-process: the emulator holds the pty itself, and the port check skips its own process
    with ServoBusEmulator(n=18) as emu:
        res = CliRunner().invoke(app, ["robot", "calibrate", "--serial-port", emu.port,
                                       "--out", str(out), "--yes", "--watch-timeout-s", "0.05",
                                       "--ids", "1-18"])
    assert res.exit_code == 1, res.output
    assert res.output.count("missing:") == 18 and res.exception is None or \
        isinstance(res.exception, SystemExit)
    assert out.is_file()


def test_check_imu_at_rest_gravity_and_gyro_bias():
    fake = FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05, seed=2)
    fake.gyro_bias_dps = np.array([0.5, -0.2, 4.0])
    imu = MPU6050(fake)
    imu.open()
    report = bringup.imu_at_rest(imu, samples=100, period_s=0.0)
    assert report["gravity_mps2"] == pytest.approx(9.81, abs=0.05)
    assert report["tilt_deg"] < 1.0
    np.testing.assert_allclose(np.degrees(report["gyro_bias_radps"]), [0.5, -0.2, 4.0],
                               atol=0.1)
    assert any("gyro bias" in p for p in report["problems"])
    fake.accel_g = np.array([0.0, 0.5, 0.866])  # tilted 30 deg
    tilted = bringup.imu_at_rest(imu, samples=50, period_s=0.0)
    assert tilted["tilt_deg"] == pytest.approx(30.0, abs=1.0)
    assert any("tilted" in p for p in tilted["problems"])


def test_check_bus_timing_against_the_wire_model():
    with ServoBusEmulator(n=18) as emu, ServoBus(emu.port) as bus:
        report = bringup.bus_timing(bus, list(range(1, 19)), rounds=2, write=True)
    assert report["reads"] == 36 and report["failures"] == 0
    assert report["read_ms_p50"] >= report["read_wire_model_ms"] * 0.9
    assert report["write_bytes"] == 18 * 10 and report["write_wire_ms"] > 15


def test_check_names_the_process_holding_the_port(tmp_path):
    with ServoBusEmulator(n=18) as emu:
        holder = subprocess.Popen([sys.executable, "-c",
                                   "import sys, time; f = open(sys.argv[1], 'rb'); "
                                   "time.sleep(60)", emu.port, "jethexa_servo_driver"])
        try:
            deadline = time.monotonic() + 10
            holders = []
            while time.monotonic() < deadline and not holders:
                holders = bringup.port_holders(emu.port)
                time.sleep(0.05)
            assert [h.pid for h in holders] == [holder.pid]
            assert "jethexa_servo_driver" in holders[0].command
            from typer.testing import CliRunner

            from hexpipe.cli import app

            res = CliRunner().invoke(app, ["robot", "check", "--serial-port", emu.port,
                                           "--no-imu"])
            run_res = CliRunner().invoke(app, ["run", "--backend", "hiwonder", "--open-loop",
                                               "--serial-port", emu.port, "--duration", "1"])
        finally:
            holder.kill()
            holder.wait()
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and f"pid {holder.pid}" in lines[0] and "kill" in lines[0], lines
    assert run_res.exit_code == 2 and f"pid {holder.pid}" in run_res.output  # run refuses too


def test_an_emulator_in_another_process_is_not_a_rival():
    code = ("import sys, time\n"
            "from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator\n"
            "with ServoBusEmulator(n=2) as emu:\n"
            "    print(emu.port, flush=True)\n"
            "    time.sleep(30)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            cwd=REPO)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/pts/")
        assert bringup.port_holders(port) == []
    finally:
        proc.kill()
        proc.wait()


def test_calibrate_missing_servo_swapped_with_a_present_one_still_saves(tmp_path):
    wiring, missing_id = miswired_wiring(seed=4, swap=("RR_knee", "RR_ankle"),
                                         missing="RR_ankle")
    ids = [i for i in range(1, 19) if i != missing_id]
    with ServoBusEmulator(ids=ids) as emu:
        robot = WiredRobot(emu, wiring)
        robot.place(np.zeros(18))
        with ServoBus(emu.port, timeout_s=0.01) as bus:
            result = bringup.calibrate(bus, HandsOperator(robot), ids=range(1, 19),
                                       watch_timeout_s=0.5, poll_s=0.01)
    assert result.kinds()["missing"] == ["RR_ankle"]
    assert result.found["RR_knee"]["id"] == 18  # took the missing joint's expected id
    result.calibration.save(tmp_path / "c.yaml")
    loaded = Calibration.load(tmp_path / "c.yaml")
    assert loaded.joints[JOINT_NAMES.index("RR_knee")].id == 18
    found_ids = {e["id"] for e in result.found.values()}
    assert loaded.joints[JOINT_NAMES.index("RR_ankle")].id not in found_ids  # a free id
    assert not loaded.verified
