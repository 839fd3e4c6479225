"""The hiwonder backend against its emulators: protocol bytes, bus faults, calibration, IMU."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from hexpipe.control.attitude import AttitudeFilter as ComplementaryFilter
from hexpipe.control.attitude import body_up
from hexpipe.control.quaternion import quat_mul as quat_multiply
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES
from hexpipe.runtime.emulators.fake_mpu6050 import FakeMPU6050
from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
from hexpipe.runtime.hiwonder import protocol as proto
from hexpipe.runtime.hiwonder.backend import HiwonderBackend, open_hiwonder
from hexpipe.runtime.hiwonder.calibration import (
    UNITS_PER_RAD,
    Calibration,
    JointCalibration,
)
from hexpipe.runtime.hiwonder.mpu6050 import MPU6050, ImuError, axis_map_matrix
from hexpipe.runtime.hiwonder.servo_bus import (
    ServoBus,
    ServoChecksumError,
    ServoTimeout,
    tick_bus_time_s,
    wire_time_s,
)

# The machine running the tests is shared and slow: replies get a generous timeout.
TIMEOUT_S = 0.05


def hexbytes(text: str) -> bytes:
    return bytes.fromhex(text)


# ---- protocol: hand-computed frames ---------------------------------------------------------
# CHK = ~(ID + LEN + CMD + sum(params)) & 0xFF, worked by hand:
#   move id 1 to 500 (01F4) in 1000 ms (03E8): 1+7+1+0xF4+0x01+0xE8+0x03 = 0x1E9 -> ~0xE9 = 0x16
#   POS_READ id 1: 1+3+28 = 0x20 -> 0xDF
#   POS reply id 1, 500: 1+5+28+0xF4+0x01 = 0x117 -> ~0x17 = 0xE8
#   VIN reply id 3, 11100 mV (2B5C): 3+5+27+0x5C+0x2B = 0xAA -> 0x55 (a checksum equal to the
#   header byte: the parser must not trip on it)
#   TEMP reply id 2, 35 C: 2+4+26+35 = 0x43 -> 0xBC
#   POS reply id 4, -10 (FFF6): 4+5+28+0xF6+0xFF = 0x21A -> ~0x1A = 0xE5
HAND_FRAMES = {
    "move": (hexbytes("55 55 01 07 01 F4 01 E8 03 16"), 1, proto.SERVO_MOVE_TIME_WRITE),
    "pos_req": (hexbytes("55 55 01 03 1C DF"), 1, proto.SERVO_POS_READ),
    "pos_reply": (hexbytes("55 55 01 05 1C F4 01 E8"), 1, proto.SERVO_POS_READ),
    "vin_reply": (hexbytes("55 55 03 05 1B 5C 2B 55"), 3, proto.SERVO_VIN_READ),
    "temp_reply": (hexbytes("55 55 02 04 1A 23 BC"), 2, proto.SERVO_TEMP_READ),
    "neg_pos_reply": (hexbytes("55 55 04 05 1C F6 FF E5"), 4, proto.SERVO_POS_READ),
}


def test_encoder_matches_hand_computed_bytes():
    assert proto.encode_move_time(1, 500, 1000) == HAND_FRAMES["move"][0]
    assert proto.encode_read(1, proto.SERVO_POS_READ) == HAND_FRAMES["pos_req"][0]
    assert proto.encode(1, proto.SERVO_POS_READ, b"\xf4\x01") == HAND_FRAMES["pos_reply"][0]
    assert proto.encode_load(proto.BROADCAST_ID, False) == hexbytes("55 55 FE 04 1F 00 DE")
    # Out-of-range targets are clamped to what the servo accepts.
    assert proto.encode_move_time(1, 1200, 40000)[5:9] == hexbytes("E8 03 30 75")


@pytest.mark.parametrize("name", sorted(HAND_FRAMES))
def test_parser_decodes_hand_computed_frames(name):
    raw, sid, cmd = HAND_FRAMES[name]
    frames = proto.FrameParser().feed(raw)
    assert len(frames) == 1 and frames[0].servo_id == sid and frames[0].cmd == cmd
    expected = {"pos_reply": 500, "vin_reply": 11100, "temp_reply": 35, "neg_pos_reply": -10}
    if name in expected:
        assert frames[0].value() == expected[name]


def test_parser_resyncs_rejects_bad_checksums_and_survives_byte_by_byte_feeding():
    good = HAND_FRAMES["vin_reply"][0]
    bad = bytearray(HAND_FRAMES["pos_reply"][0])
    bad[-1] ^= 0x01
    stream = b"\x00\x55\x13\x55" + bytes(bad) + b"\x55\x55\x01\xff" + good + b"\x55"
    parser = proto.FrameParser()
    frames = [f for b in stream for f in parser.feed(bytes([b]))]
    assert [f.value() for f in frames] == [11100]
    assert parser.checksum_errors == 1
    assert parser.buffered == 1  # the trailing 0x55 may start the next header
    # Whole stream at once gives the same answer.
    assert [f.value() for f in proto.FrameParser().feed(stream)] == [11100]


def test_bus_budget_arithmetic():
    assert wire_time_s(1) == pytest.approx(10 / 115200)
    assert tick_bus_time_s(0, 18) == pytest.approx(18 * 14 * 10 / 115200)  # 21.9 ms
    assert tick_bus_time_s(18, 0) == pytest.approx(180 * 10 / 115200)  # 15.6 ms
    assert tick_bus_time_s(18, 3) < 0.020 < tick_bus_time_s(18, 4)


# ---- driver against the emulator ------------------------------------------------------------
@pytest.fixture
def emu():
    with ServoBusEmulator(n=18) as emulator:
        yield emulator


@pytest.fixture
def bus(emu):
    with ServoBus(emu.port, timeout_s=TIMEOUT_S, retries=1) as b:
        yield b


def test_move_then_read_back_converges(emu, bus):
    bus.move_time_write(3, 800, 200)
    time.sleep(0.08)
    mid = bus.pos_read(3)
    assert 520 < mid < 790  # ramping, not jumped
    time.sleep(0.2)
    assert bus.pos_read(3) == 800 == round(emu.position(3))
    bus.move_many({1: 300, 2: 650}, 0)
    time.sleep(0.3)  # no-load speed limit: 200 units need 0.144 s
    assert [r.units for r in bus.read_positions([1, 2, 4])] == [300, 650, 500]


def test_vin_temp_load_and_unload(emu, bus):
    emu.set_vin_mv(11870, servo_id=5)
    emu.set_temp_c(47, servo_id=6)
    assert bus.vin_read(5) == 11870 and bus.vin_read(4) == 11100
    assert bus.temp_read(6) == 47
    assert bus.load_read(7) is True
    bus.unload_all()
    time.sleep(0.02)
    assert not any(emu.is_loaded(i) for i in range(1, 19))
    assert bus.load_read(7) is False
    bus.load(7, True)
    assert bus.load_read(7) is True


def test_synchronized_moves_wait_for_move_start(emu, bus):
    bus._write(proto.encode_move_time(2, 900, 0, wait=True))  # stored, not started
    time.sleep(0.05)
    assert bus.pos_read(2) == 500
    bus.move_many({1: 100, 2: 900}, 0, synchronized=True)
    time.sleep(0.4)
    assert [bus.pos_read(1), bus.pos_read(2)] == [100, 900]


def test_checksum_error_is_detected_and_retried(emu, bus):
    emu.inject_checksum_errors(1, servo_id=4)
    assert bus.pos_read(4) == 500
    assert bus.stats.retries == 1 and bus.stats.bad_checksums == 1
    emu.inject_checksum_errors(2, servo_id=4)  # more than one retry can fix
    with pytest.raises(ServoChecksumError):
        bus.pos_read(4)
    assert bus.pos_read(4) == 500


def test_timeout_is_reported_in_bounded_time(emu, bus):
    emu.inject_timeouts(2, servo_id=9)
    t0 = time.monotonic()
    with pytest.raises(ServoTimeout) as info:
        bus.pos_read(9)
    elapsed = time.monotonic() - t0
    assert info.value.servo_id == 9
    assert 2 * TIMEOUT_S <= elapsed < 4 * TIMEOUT_S  # (1 + retries) timeouts, no hang
    emu.inject_timeouts(1, servo_id=9)
    assert bus.pos_read(9) == 500  # one timeout, fixed by the retry
    # Timeouts run on the monotonic clock even when readings are stamped by a frozen one.
    with ServoBus(emu.port, timeout_s=TIMEOUT_S, clock=lambda: 123.0) as frozen:
        emu.missing_ids.add(9)
        reading = frozen.try_pos_read(9)
        assert reading.units is None and reading.stamp_s == 123.0
        assert frozen.try_pos_read(8).stamp_s == 123.0


def test_missing_servo_is_reported_without_stalling_the_others(emu, bus):
    emu.missing_ids.add(7)
    readings = bus.read_positions(range(1, 19))
    assert [r.servo_id for r in readings if r.units is None] == [7]
    assert "servo 7" in readings[6].error
    assert all(r.units == 500 for r in readings if r.servo_id != 7)
    assert bus.scan(range(5, 10)) == [5, 6, 8, 9]


def test_noise_bytes_and_bad_host_frames(emu, bus):
    emu.inject_noise(b"\x55\x55\x55\x07\x55")
    assert bus.pos_read(1) == 500
    emu.inject_noise(40)
    assert bus.pos_read(2) == 500
    bad = bytearray(proto.encode_move_time(3, 900, 0))
    bad[-1] ^= 0xFF
    bus._write(bytes(bad))  # a servo ignores a frame with a bad checksum
    time.sleep(0.05)
    assert bus.pos_read(3) == 500 and emu.counts["bad_checksum"] == 1


def test_half_duplex_echo():
    with ServoBusEmulator(n=3, echo=True) as emu:
        with ServoBus(emu.port, timeout_s=TIMEOUT_S, echo=True) as bus:
            bus.move_time_write(2, 600, 0)
            time.sleep(0.15)
            assert bus.pos_read(2) == 600 and bus.vin_read(1) == 11100
        # Without echo handling configured, reads still skip the echoed request frame.
        with ServoBus(emu.port, timeout_s=TIMEOUT_S, echo=False) as bus:
            assert bus.pos_read(2) == 600


def test_emulator_simulates_wire_time(emu, bus):
    t0 = time.monotonic()
    readings = bus.read_positions(range(1, 19))
    full_s = time.monotonic() - t0
    assert all(r.units is not None for r in readings)
    assert full_s >= tick_bus_time_s(0, 18)  # 21.9 ms at least
    stamps = [r.stamp_s for r in readings]
    assert all(b - a >= wire_time_s(14) * 0.99 for a, b in itertools.pairwise(stamps))
    # A read queued behind 18 writes waits for them on the wire.
    t0 = time.monotonic()
    bus.move_many({i: 500 for i in range(1, 19)}, 100)
    bus.pos_read(1)
    assert time.monotonic() - t0 >= tick_bus_time_s(18, 1)


def test_read_behind_a_write_burst_does_not_time_out(emu):
    # 18 writes hold the wire 15.6 ms; the timeout (10 ms) counts from when the reply can be in.
    with ServoBus(emu.port, timeout_s=0.01, retries=0) as bus:
        bus.move_many({i: 510 for i in range(1, 19)}, 0)
        assert bus.wire_idle_at() - time.monotonic() > 0.012
        assert bus.pos_read(18) in range(500, 511)
        assert bus.stats.timeouts == 0


# ---- calibration ----------------------------------------------------------------------------
def _calibration(**overrides) -> Calibration:
    joints = [JointCalibration(id=i + 1) for i in range(18)]
    for j, kwargs in overrides.items():
        joints[JOINT_NAMES.index(j)] = JointCalibration(**{"id": JOINT_NAMES.index(j) + 1,
                                                           **kwargs})
    return Calibration(tuple(joints))


def test_default_calibration_ids_and_limits():
    cal = Calibration.load()
    assert list(cal.ids) == list(range(1, 19)) and cal.verified is False
    assert cal.joint_of_id(4) == "RF_hip"
    lo, hi = cal.limits_rad()
    assert np.all(hi - lo > 1.0) and np.all(hi <= math.radians(120) + 1e-9)


def test_units_radians_round_trip_direction_offset_zero():
    cal = _calibration(LF_knee={"direction": -1}, LF_ankle={"offset_units": 12},
                       RF_ankle={"zero_rad": -1.0, "direction": -1})
    zeros = np.zeros(18)
    units = cal.to_units(zeros)
    assert units[0] == 500 and units[1] == 500 and units[2] == 512
    assert units[5] == round(500 - 1.0 * UNITS_PER_RAD)  # zero_rad -1 with direction -1
    q = np.full(18, 0.3)
    u = cal.to_units(q)
    assert u[0] == round(500 + 0.3 * UNITS_PER_RAD) and u[1] == round(500 - 0.3 * UNITS_PER_RAD)
    np.testing.assert_allclose(cal.to_rad(u), q, atol=0.5 / UNITS_PER_RAD)
    assert abs(0.24 - math.degrees(1 / UNITS_PER_RAD)) < 1e-12  # 0.24 deg a unit


def test_commands_are_clipped_to_joint_and_servo_limits():
    cal = _calibration(LF_hip={"min_rad": -0.5, "max_rad": 0.5})
    u = cal.to_units(np.full(18, 10.0))
    assert u[0] == round(500 + 0.5 * UNITS_PER_RAD) and u[1] == 1000
    assert cal.to_units(np.full(18, -10.0))[1] == 0


def test_calibration_yaml_round_trip_and_errors(tmp_path: Path):
    cal = _calibration(RM_knee={"direction": -1, "offset_units": -7.0})
    path = tmp_path / "cal.yaml"
    cal.save(path)
    again = Calibration.load(path)
    assert again.joints == cal.joints
    text = path.read_text()
    with pytest.raises(HexpipeError, match="more than one joint"):
        (tmp_path / "dup.yaml").write_text(text.replace("id: 2\n", "id: 1\n"))
        Calibration.load(tmp_path / "dup.yaml")
    with pytest.raises(HexpipeError, match="missing"):
        (tmp_path / "miss.yaml").write_text(text.replace("RR_ankle", "RR_foot"))
        Calibration.load(tmp_path / "miss.yaml")
    with pytest.raises(HexpipeError, match="direction"):
        (tmp_path / "dir.yaml").write_text(text.replace("direction: -1", "direction: 2"))
        Calibration.load(tmp_path / "dir.yaml")
    with pytest.raises(HexpipeError, match="does not exist"):
        Calibration.load(tmp_path / "nope.yaml")


# ---- MPU6050 --------------------------------------------------------------------------------
def test_imu_scaling_from_known_register_values():
    imu = MPU6050(FakeMPU6050(), gyro_range_dps=500, accel_range_g=4)
    raw = np.array([8192, -4096, 16384, -521, 655, -1310, 32767])
    accel, gyro, temp = imu.scale(raw)
    np.testing.assert_allclose(accel, [9.80665, -4.903325, 19.6133])
    np.testing.assert_allclose(np.rad2deg(gyro), [10.0, -20.0, 32767 / 65.5])
    assert temp == pytest.approx(-521 / 340 + 36.53)


@pytest.mark.parametrize("gyro_dps,accel_g,gyro_reg,accel_reg",
                         [(250, 2, 0x00, 0x00), (2000, 16, 0x18, 0x18), (1000, 8, 0x10, 0x10)])
def test_imu_configures_ranges_and_reads_the_fake(gyro_dps, accel_g, gyro_reg, accel_reg):
    dev = FakeMPU6050()
    assert dev.asleep
    imu = MPU6050(dev, gyro_range_dps=gyro_dps, accel_range_g=accel_g)
    imu.open()
    assert not dev.asleep
    assert dev._regs[0x1B] == gyro_reg and dev._regs[0x1C] == accel_reg
    dev.accel_g = np.array([0.25, -0.5, 0.8])
    dev.rate_dps = np.array([100.0, -50.0, 5.0])
    s = imu.read()
    np.testing.assert_allclose(s.accel_mps2 / 9.80665, dev.accel_g, atol=1 / 2048)
    np.testing.assert_allclose(np.rad2deg(s.gyro_radps), dev.rate_dps, atol=1 / 16.4)
    assert s.temp_c == pytest.approx(30.0, abs=0.01)


def test_imu_faults_who_am_i_nack_stuck():
    with pytest.raises(HexpipeError, match="WHO_AM_I 0x70"):
        MPU6050(FakeMPU6050(who_am_i=0x70)).open()
    MPU6050(FakeMPU6050(who_am_i=0x70), accepted_who_am_i=(0x68, 0x70)).open()
    with pytest.raises(HexpipeError, match="no MPU6050 answers at I2C address 0x69"):
        MPU6050(FakeMPU6050(), address=0x69).open()
    dev = FakeMPU6050(accel_noise_g=0.002, seed=1)
    imu = MPU6050(dev, stuck_after=5)
    imu.open()
    imu.read()
    dev.nack = True
    with pytest.raises(ImuError, match="Remote I/O"):
        imu.read()
    dev.nack = False
    dev.stuck = True
    imu.read()  # first frozen repeat is not yet suspicious
    with pytest.raises(ImuError, match="stuck"):
        for _ in range(5):
            imu.read()


def test_axis_remap_and_gyro_bias_calibration():
    m = axis_map_matrix(("-y", "x", "z"))
    np.testing.assert_array_equal(m @ [1.0, 2.0, 3.0], [-2.0, 1.0, 3.0])
    with pytest.raises(HexpipeError, match="not a rotation"):
        axis_map_matrix(("-x", "y", "z"))
    with pytest.raises(HexpipeError, match="not a rotation"):
        axis_map_matrix(("x", "x", "z"))
    dev = FakeMPU6050(gyro_noise_dps=0.05, seed=3)
    dev.gyro_bias_dps = np.array([1.0, -2.0, 0.5])
    imu = MPU6050(dev, axis_map=("-y", "x", "z"))
    imu.open()
    bias = imu.calibrate_gyro_bias(400, interval_s=0.0)
    np.testing.assert_allclose(np.rad2deg(bias), [2.0, 1.0, 0.5], atol=0.02)  # body frame
    dev.rate_dps = np.array([10.0, 0.0, 0.0])  # sensor x = body y
    np.testing.assert_allclose(np.rad2deg(imu.read().gyro_radps), [0.0, 10.0, 0.0], atol=0.3)
    dev.gyro_noise_dps = 5.0
    with pytest.raises(HexpipeError, match="keep it still"):
        imu.calibrate_gyro_bias(50, interval_s=0.0)


# ---- complementary filter -------------------------------------------------------------------
def _quat_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    qy = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    return quat_multiply(quat_multiply(qz, qy), qx)


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    return 2 * math.acos(min(1.0, abs(float(np.dot(q1, q2)))))


def _tilt_error(q1: np.ndarray, q2: np.ndarray) -> float:
    """Angle between the gravity directions two orientations predict (yaw is unobservable)."""
    return math.acos(min(1.0, float(np.dot(body_up(q1), body_up(q2)))))


def test_complementary_filter_converges_to_a_known_tilt():
    q_true = _quat_rpy(math.radians(10), math.radians(-15), 0.0)
    dev = FakeMPU6050(accel_noise_g=0.01, gyro_noise_dps=0.1, seed=7)
    dev.set_orientation(q_true)
    t = [0.0]
    imu = MPU6050(dev, clock=lambda: t[0])
    imu.open()
    filt = ComplementaryFilter(tau_s=0.5)
    filt.reset()  # start level: wrong by 18 deg
    assert math.degrees(_tilt_error(filt.q, q_true)) > 15
    dt = 0.005
    for _ in range(int(3.0 / dt)):  # 6 time constants
        t[0] += dt
        s = imu.read()
        filt.update(s.gyro_radps, s.accel_mps2, dt)
    assert math.degrees(_tilt_error(filt.q, q_true)) < 0.5
    # And starting from the accelerometer is right at once.
    filt.reset(imu.read().accel_mps2)
    assert math.degrees(_angle_between(filt.q, q_true)) < 1.0


def test_complementary_filter_integrates_the_gyro():
    filt = ComplementaryFilter(tau_s=1.0)
    filt.reset(np.array([0.0, 0.0, 9.80665]))
    for _ in range(200):  # 90 deg/s about z for 1 s, level
        filt.update(np.array([0.0, 0.0, math.radians(90)]), np.array([0.0, 0.0, 9.80665]),
                    0.005)
    assert math.degrees(_angle_between(filt.q, _quat_rpy(0, 0, math.radians(90)))) < 0.1
    # A hard acceleration (2 g) is not taken for gravity.
    before = filt.q.copy()
    filt.update(np.zeros(3), np.array([19.6, 0.0, 0.0]), 0.005)
    np.testing.assert_allclose(filt.q, before)


# ---- the backend ----------------------------------------------------------------------------
def _backend(emu, dev=None, **kwargs) -> HiwonderBackend:
    kwargs.setdefault("gyro_calibration_samples", 20)
    return open_hiwonder(emu.port, dev if dev is not None else FakeMPU6050(
        accel_noise_g=0.002, gyro_noise_dps=0.05), None, timeout_s=TIMEOUT_S, **kwargs)


def test_backend_synchronous_round_robin(emu):
    dev = FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05)
    dev.set_orientation(_quat_rpy(math.radians(5), 0.0, 0.0))
    backend = _backend(emu, dev, threaded=False, reads_per_tick=4, housekeeping_every=8)
    try:
        frame = backend.start()
        np.testing.assert_allclose(frame.joint_pos_rad, 0.0, atol=1e-12)  # all at 500 units
        assert np.isfinite(frame.joint_pos_stamp_s) and frame.extra["vin_mv"] == 11100
        assert math.degrees(_tilt_error(frame.quat_wxyz, _quat_rpy(math.radians(5), 0, 0))) < 1
        targets = np.linspace(-0.5, 0.5, 18)
        backend.command(targets, 0.05)
        time.sleep(0.25)
        stamps_before = frame.extra["joint_pos_stamps_s"]
        frame = backend.read()
        updated = frame.extra["joint_pos_stamps_s"] > stamps_before
        assert updated.sum() == 4 and updated[:4].all()  # only k joints read a tick
        assert frame.joint_pos_stamp_s == stamps_before[4:].min()  # the oldest stamp counts
        for _ in range(5):  # the third tick gives one slot to housekeeping
            frame = backend.read()
        np.testing.assert_allclose(frame.joint_pos_rad, targets, atol=0.5 / UNITS_PER_RAD)
        assert np.all(frame.extra["joint_pos_stamps_s"] > stamps_before)
        assert np.isfinite(frame.extra["temp_c"]).sum() == 1  # one housekeeping read so far
        assert frame.extra["imu_ok"] and frame.imu_stamp_s > 0
        assert backend.estimated_tick_bus_time_s() == tick_bus_time_s(18, 4)
        assert backend.expected_joint_age_s(0.02) == pytest.approx(0.12)
    finally:
        backend.close()


def test_backend_threaded_overlaps_bus_and_loop(emu):
    backend = _backend(emu)  # threaded is the default
    try:
        frame = backend.start()
        targets = np.linspace(0.4, -0.4, 18)
        call_s = []
        for _ in range(20):  # a 50 Hz loop: the bus worker writes and reads meanwhile
            t0 = time.monotonic()
            backend.command(targets, 0.02)
            frame = backend.read()
            call_s.append(time.monotonic() - t0)
            time.sleep(0.02)
        time.sleep(0.1)
        frame = backend.read()
        np.testing.assert_allclose(frame.joint_pos_rad, targets, atol=0.5 / UNITS_PER_RAD)
        assert frame.stamp_s - frame.joint_pos_stamp_s < 0.2  # every joint read recently
        assert np.median(call_s) < 0.005  # the loop never waits for the wire
        # Identical targets go out once (plus no refresh yet: 20 < refresh_every), so the bus
        # spends the rest on reads.
        assert backend.worker.writes == 1 and frame.extra["position_reads"] > 18 + 40
        np.testing.assert_allclose(frame.extra["joint_vel_radps"], 0.0, atol=1e-9)
        # At 50 Hz the writes (15.6 ms) leave room for 3.6 reads a tick (wire time only).
        assert backend.reads_per_period(0.02) == pytest.approx((0.02 - 0.015625) / (140 / 115200))
        assert backend.expected_joint_age_s(0.02) == pytest.approx(0.12)
    finally:
        backend.close()


def test_backend_skips_unchanged_targets_but_refreshes(emu):
    backend = _backend(emu, threaded=False, refresh_every=3)
    try:
        backend.start()
        q = np.zeros(18)
        sent = []
        for k in range(6):
            q[0] = 0.1 * (k >= 1)  # only LF_hip changes, once
            before = backend.bus.stats.writes
            backend.command(q, 0.02)
            sent.append(backend.bus.stats.writes - before)
        assert sent == [18, 1, 0, 18, 0, 0]  # full, the change, nothing, refresh, ...
    finally:
        backend.close()


def test_backend_per_joint_velocity(emu):
    backend = _backend(emu, threaded=False, reads_per_tick=18, gyro_calibration_samples=0)
    try:
        backend.start()
        emu.max_speed = 1e6  # let the ramp follow the move time exactly
        backend.command(np.full(18, 0.5), 0.5)  # 119 units over 0.5 s
        time.sleep(0.1)
        backend.read()
        time.sleep(0.1)
        vel = backend.read().extra["joint_vel_radps"]
        np.testing.assert_allclose(vel, 1.0, rtol=0.15)  # 0.5 rad in 0.5 s
    finally:
        backend.close()


def test_backend_reports_a_dead_bus(emu):
    backend = _backend(emu, gyro_calibration_samples=0)
    backend.start()
    emu.stop()  # the port goes away under the worker
    time.sleep(0.3)
    with pytest.raises(HexpipeError, match="servo bus failed"):
        backend.read()
    backend.close()


def test_backend_start_refuses_missing_servo_and_low_battery(emu):
    emu.missing_ids.add(11)
    with pytest.raises(HexpipeError, match="RM_knee \\(id 11\\)"):
        backend = _backend(emu)
        try:
            backend.start()
        finally:
            backend.close()
    emu.missing_ids.clear()
    emu.set_vin_mv(9400)
    backend = _backend(emu)
    with pytest.raises(HexpipeError, match="9.40 V"):
        backend.start()
    backend.close()


def test_backend_loop_survives_a_missing_servo(emu):
    emu.missing_ids.add(2)  # LF_knee
    backend = _backend(emu, threaded=False, reads_per_tick=6, allow_missing=True,
                       skip_failing_after=2, probe_every=3)
    try:
        frame = backend.start()
        assert math.isnan(frame.joint_pos_rad[1]) and frame.joint_pos_stamp_s == -math.inf
        durations = []
        for _ in range(9):  # 3 full cycles
            t0 = time.monotonic()
            frame = backend.read()
            durations.append(time.monotonic() - t0)
        assert frame.extra["failing_joints"] == ["LF_knee"]
        assert frame.extra["joint_read_failures"][1] >= 2
        assert np.isfinite(np.delete(frame.joint_pos_rad, 1)).all()
        # Once failing, the dead servo is skipped between probes: those ticks pay no timeout.
        assert min(durations) < TIMEOUT_S
        assert max(durations) < 6 * TIMEOUT_S
    finally:
        backend.close()


def test_backend_imu_failure_keeps_last_sample_and_close_unloads(emu):
    dev = FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05)
    backend = _backend(emu, dev, unload_on_close=True)
    backend.start()
    good = backend.read()
    dev.nack = True
    frame = backend.read()
    assert not frame.extra["imu_ok"] and "Remote I/O" in frame.extra["imu_error"]
    assert frame.imu_stamp_s == good.imu_stamp_s  # stale, visibly
    backend.close()
    backend.close()  # idempotent
    time.sleep(0.02)
    assert not any(emu.is_loaded(i) for i in range(1, 19))


def test_open_hiwonder_reports_a_bad_port():
    with pytest.raises(HexpipeError, match="cannot open serial port /dev/does-not-exist"):
        open_hiwonder("/dev/does-not-exist", None)


# ---- import rule ----------------------------------------------------------------------------
def test_runtime_modules_import_only_the_robot_extra():
    """With torch, mujoco, scipy, SB3 and gymnasium unimportable (the robot's install), every
    module here imports, and nothing outside the robot extra and the stdlib gets loaded."""
    code = textwrap.dedent("""
        import importlib.abc, sys
        BLOCKED = {"torch", "mujoco", "scipy", "stable_baselines3", "gymnasium", "onnx"}
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCKED:
                    raise ImportError(f"blocked: {name}")
        sys.meta_path.insert(0, Block())
        import hexpipe.runtime.hiwonder.backend, hexpipe.runtime.hiwonder.servo_bus
        import hexpipe.runtime.hiwonder.mpu6050, hexpipe.runtime.hiwonder.calibration
        import hexpipe.runtime.emulators.servo_bus_emulator
        import hexpipe.runtime.emulators.fake_mpu6050
        allowed = {"numpy", "serial", "smbus2", "yaml", "hexpipe", "onnxruntime", "mcap"}
        loaded = {m.split(".")[0] for m in sys.modules} - set(sys.stdlib_module_names)
        extra = {m for m in loaded - allowed if not m.startswith("_") and m != "cython_runtime"}
        print(sorted(extra))
        assert not extra, extra
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, check=False)
    assert result.returncode == 0, result.stderr + result.stdout
