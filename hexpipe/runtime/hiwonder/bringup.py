"""Bring-up of a JetHexa: which servos answer, how each joint is wired, and a health check.

`hexpipe robot scan | calibrate | check` call these; tests run them against the pty servo-bus
emulator and the fake MPU6050 wired as a faulty robot.

scan       every id that answers a POS_READ, with its supply voltage, temperature, position.
calibrate  a guided procedure (servos unloaded, robot on a stand or on its belly):
  1. for each joint in turn the operator moves it by hand in its + direction (hip: foot
     forward, knee: femur up, ankle: tibia up/out); the tool reads every servo back and takes
     the one that moved most: that is the joint's id (a swapped pair shows up as each joint
     moving the other's expected id), the sign of the motion its direction (mirrored right
     side servos read -1); a joint that moves no servo is reported missing.
     (A servo's own readback cannot tell which way a joint turns in the body frame, so the
     direction has to come from a motion whose direction is known: the operator's.)
  2. the zero stance (ZERO_STANCE_RAD, documented in docs/robot.md) gives each offset;
  3. limits: each joint's range (hexpipe.robot.spec) must map into the servo's 0..1000 units;
  4. a small powered move of each joint (+move_rad, the tool asks before each one unless
     `--yes`) with readback checks that the new calibration drives the servo where it says.
  The result is a calibration YAML (hexpipe.runtime.hiwonder.calibration) and a list of
  findings: missing, swapped, direction, offset, limit, no_reach.
check      another process holding the serial port (the JetHexa's own ROS servo driver) is
           named with how to stop it; IMU at rest (gravity magnitude, tilt, gyro bias and
           noise); bus read timing (and write timing when allowed) against the wire model.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexpipe.robot.names import JOINT_NAMES
from hexpipe.runtime.hiwonder.calibration import (
    CENTER_UNITS,
    SERVO_RANGE_UNITS,
    UNITS_PER_RAD,
    Calibration,
    JointCalibration,
)
from hexpipe.runtime.hiwonder.servo_bus import ServoBus, ServoBusError, wire_time_s

# The documented zero stance (docs/robot.md): robot on its belly on a box so the feet hang
# free; every hip at 0 (femur square to its mount), every knee at 0 (femur horizontal), every
# ankle at -90 deg (tibia straight down).
ZERO_STANCE_LEG_RAD = (0.0, 0.0, -math.pi / 2)
ZERO_STANCE_RAD = np.tile(np.asarray(ZERO_STANCE_LEG_RAD), 6)
PLUS_HINT = {"hip": "swing the foot forward", "knee": "lift the femur",
             "ankle": "swing the tibia up/outwards"}
GRAVITY = 9.80665


# ---- scan ----------------------------------------------------------------------------------

def scan(bus: ServoBus, ids: Iterable[int] = range(1, 31)) -> list[dict]:
    """Every answering id: position [units], supply [V], temperature [C] (None if unread)."""
    out = []
    for reading in bus.read_positions(ids):
        if reading.units is None:
            continue
        row = {"id": reading.servo_id, "position_units": int(reading.units),
               "voltage_v": None, "temperature_c": None}
        try:
            row["voltage_v"] = bus.vin_read(reading.servo_id) / 1000.0
            row["temperature_c"] = bus.temp_read(reading.servo_id)
        except ServoBusError:
            pass
        out.append(row)
    return out


def parse_ids(text: str) -> list[int]:
    """'1-18', '1,2,5-7' -> ids."""
    ids: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        lo, _, hi = part.partition("-")
        a, b = int(lo), int(hi or lo)
        if not (0 <= a <= b <= 253):
            raise ValueError(f"servo ids {part!r} are not within 0..253")
        ids.extend(range(a, b + 1))
    return ids


# ---- who holds the port --------------------------------------------------------------------

@dataclass
class PortHolder:
    pid: int
    command: str
    unit: str | None  # the systemd unit that runs it, if any

    def how_to_stop(self) -> str:
        if self.unit:
            return f"sudo systemctl stop {self.unit}   (and `sudo systemctl disable {self.unit}`"\
                   " to keep it from starting at boot)"
        return f"kill {self.pid}   (or stop the launch file / container that started it)"

    def describe(self) -> str:
        where = f", systemd unit {self.unit}" if self.unit else ""
        return f"pid {self.pid} ({self.command}{where})"


def port_holders(port: str, proc: Path = Path("/proc")) -> list[PortHolder]:
    """Other processes with `port` open (Linux /proc); the caller's own process excluded."""
    try:
        target = os.path.realpath(port)
    except OSError:
        return []
    holders = []
    me = os.getpid()
    for entry in proc.iterdir() if proc.is_dir() else []:
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            fds = list((entry / "fd").iterdir())
        except OSError:
            continue
        links = []
        for fd in fds:
            try:
                links.append(os.path.realpath(fd))
            except OSError:
                continue
        if target not in links:
            continue
        if target.startswith("/dev/pts/") and "/dev/ptmx" in links:
            continue  # it holds a pty master too: the emulator serving this port, not a rival
        try:
            raw = (entry / "cmdline").read_bytes().replace(b"\0", b" ").strip().decode()
        except OSError:
            raw = "?"
        unit = None
        try:
            for line in (entry / "cgroup").read_text().splitlines():
                for piece in line.split("/"):
                    if piece.endswith(".service"):
                        unit = piece
        except OSError:
            pass
        holders.append(PortHolder(int(entry.name), raw[:300] or "?", unit))
    return holders


def port_busy_message(port: str, holders: Sequence[PortHolder]) -> str:
    names = "; ".join(h.describe() for h in holders)
    stops = "; ".join(h.how_to_stop() for h in holders)
    return (f"{port} is held by {names} -- probably the JetHexa's own ROS servo driver; two "
            f"programs on one servo bus corrupt each other's frames. Stop it first: {stops}")


# ---- calibrate ------------------------------------------------------------------------------

class Operator:
    """How the procedure talks to the person at the robot (the CLI prints and asks)."""

    def say(self, text: str) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def request(self, step: str, joint: str | None, text: str) -> None:
        """Ask for a physical action: step 'push' (move `joint` + by hand), 'release' (put it
        back), 'stance' (place the robot in the zero stance). Returns when asked to proceed
        (the procedure itself watches the servos for the motion)."""
        raise NotImplementedError  # pragma: no cover - interface

    def confirm(self, text: str) -> bool:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class Finding:
    kind: str  # missing | swapped | direction | offset | limit | no_reach | extra
    joint: str | None
    message: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "joint": self.joint, "message": self.message}


@dataclass
class CalibrationResult:
    calibration: Calibration
    findings: list[Finding] = field(default_factory=list)
    found: dict = field(default_factory=dict)  # joint -> {id, direction, offset_units}

    def kinds(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for f in self.findings:
            out.setdefault(f.kind, []).append(f.joint or "")
        return out


def _read(bus: ServoBus, ids: Sequence[int]) -> dict[int, int]:
    return {r.servo_id: int(r.units) for r in bus.read_positions(ids) if r.units is not None}


def _watch(bus: ServoBus, ids: Sequence[int], baseline: dict[int, int], threshold: float,
           timeout_s: float, poll_s: float) -> tuple[int, float] | None:
    """Wait for a servo to move `threshold` units from `baseline`; (id, signed motion)."""
    t_end = time.monotonic() + timeout_s
    while True:
        now = _read(bus, ids)
        moved = {i: now[i] - baseline[i] for i in now if i in baseline}
        if moved:
            best = max(moved, key=lambda i: abs(moved[i]))
            if abs(moved[best]) >= threshold:
                time.sleep(poll_s)  # let the push finish, then take the larger reading
                again = _read(bus, [best])
                delta = again.get(best, now[best]) - baseline[best]
                return best, float(delta if abs(delta) >= abs(moved[best]) else moved[best])
        if time.monotonic() >= t_end:
            return None
        time.sleep(poll_s)


def calibrate(
    bus: ServoBus,
    operator: Operator,
    expected: Calibration | None = None,
    ids: Iterable[int] = range(1, 31),
    stance_rad: np.ndarray = ZERO_STANCE_RAD,
    move_rad: float = 0.1,
    yes: bool = False,
    threshold_units: float = 25.0,
    watch_timeout_s: float = 20.0,
    poll_s: float = 0.05,
    reach_tolerance_units: float = 8.0,
    move_time_ms: int = 300,
) -> CalibrationResult:
    """The guided procedure of the module docstring; returns the new calibration + findings."""
    expected = expected or Calibration.load(None)
    present = bus.scan(ids)
    operator.say(f"servos answering: {present or 'none'}")
    if not present:
        from hexpipe.errors import HexpipeError

        raise HexpipeError("no servo answers on the bus: check power (the servo board's "
                           "switch), the cable and --serial-port")
    if not yes and not operator.confirm("The servos will be unloaded and the legs go limp. "
                                        "Is the robot on a stand or on its belly?"):
        raise KeyboardInterrupt
    bus.unload_all()
    findings: list[Finding] = []
    found: dict[str, dict] = {}
    baseline = _read(bus, present)
    for name, exp in zip(JOINT_NAMES, expected.joints):
        kind = name.split("_")[1]
        operator.request("push", name, f"move {name} by hand in its + direction "
                         f"({PLUS_HINT[kind]}) by about 20 deg and hold it")
        hit = _watch(bus, present, baseline, threshold_units, watch_timeout_s, poll_s)
        if hit is None:
            answers = "answers" if exp.id in present else "does not answer"
            findings.append(Finding("missing", name, f"{name}: no servo moved; expected id "
                                    f"{exp.id} ({answers} on the bus): missing, unpowered or "
                                    "its cable is loose"))
            continue
        sid, delta = hit
        direction = 1 if delta > 0 else -1
        found[name] = {"id": sid, "direction": direction}
        operator.say(f"{name}: servo {sid}, direction {direction:+d}")
        operator.request("release", name, f"put {name} back where it was")
        _watch_settle(bus, sid, baseline.get(sid), threshold_units, watch_timeout_s, poll_s)
        baseline = _read(bus, present)
    _compare_wiring(expected, found, findings)

    operator.request("stance", None, "place the robot in the zero stance (docs/robot.md: on "
                     "its belly, feet free; hips square to their mounts, femurs horizontal, "
                     "tibias straight down)")
    stance_units = _read(bus, present)
    joints = []
    for i, (name, exp) in enumerate(zip(JOINT_NAMES, expected.joints)):
        entry = found.get(name)
        if entry is None or entry["id"] not in stance_units:
            joints.append(exp)
            continue
        offset = (stance_units[entry["id"]] - CENTER_UNITS
                  - entry["direction"] * (stance_rad[i] - exp.zero_rad) * UNITS_PER_RAD)
        offset = float(round(offset))
        entry["offset_units"] = offset
        if abs(offset - exp.offset_units) >= 5:
            findings.append(Finding("offset", name, f"{name}: offset {offset:+.0f} units "
                                    f"({math.degrees(offset / UNITS_PER_RAD):+.1f} deg), "
                                    f"expected {exp.offset_units:+.0f}"))
        joints.append(JointCalibration(id=entry["id"], offset_units=offset,
                                       direction=entry["direction"], zero_rad=exp.zero_rad,
                                       min_rad=exp.min_rad, max_rad=exp.max_rad))
    complete = len(found) == len(JOINT_NAMES) and len({e["id"] for e in found.values()}) == 18
    # A joint that was not found keeps its expected entry; if a found joint took that id (a
    # swap with the missing one), it gets an unused id so the file stays loadable (it is
    # `verified: false` anyway and the finding says why).
    taken = {j.id for n, j in zip(JOINT_NAMES, joints) if n in found}
    spare = (i for i in range(1, 254) if i not in taken and i not in present)
    joints = [j if name in found or j.id not in taken else
              JointCalibration(id=next(spare), offset_units=j.offset_units,
                               direction=j.direction, zero_rad=j.zero_rad, min_rad=j.min_rad,
                               max_rad=j.max_rad)
              for name, j in zip(JOINT_NAMES, joints)]
    try:
        calibration = Calibration(tuple(joints), imu_address=expected.imu_address,
                                  imu_axis_map=expected.imu_axis_map, verified=complete,
                                  source="hexpipe robot calibrate")
    except Exception:  # one servo moved for two joints: nothing consistent to write
        calibration = expected
    _check_limits(calibration, found, findings)
    if complete:
        _small_moves(bus, operator, calibration, stance_units, stance_rad, move_rad, yes,
                     reach_tolerance_units, move_time_ms, findings)
    bus.unload_all()
    return CalibrationResult(calibration, findings, found)


def _watch_settle(bus, sid, base, threshold, timeout_s, poll_s) -> None:
    if base is None:
        return
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        now = _read(bus, [sid]).get(sid)
        if now is None or abs(now - base) < threshold / 2:
            return
        time.sleep(poll_s)


def _compare_wiring(expected: Calibration, found: dict, findings: list[Finding]) -> None:
    exp_id = dict(zip(JOINT_NAMES, (j.id for j in expected.joints)))
    exp_dir = dict(zip(JOINT_NAMES, (j.direction for j in expected.joints)))
    joint_of_expected_id = {v: k for k, v in exp_id.items()}
    seen_pairs = set()
    for name, entry in found.items():
        if entry["id"] != exp_id[name]:
            other = joint_of_expected_id.get(entry["id"])
            if other and found.get(other, {}).get("id") == exp_id[name]:
                pair = tuple(sorted((name, other)))
                if pair not in seen_pairs:
                    seen_pairs.add(pair)
                    for j in pair:
                        findings.append(Finding("swapped", j, f"{pair[0]} and {pair[1]} have "
                                                f"swapped ids ({exp_id[pair[0]]} <-> "
                                                f"{exp_id[pair[1]]})"))
            else:
                findings.append(Finding("id", name, f"{name} is servo {entry['id']}, expected "
                                        f"{exp_id[name]}"))
        if entry["direction"] != exp_dir[name]:
            findings.append(Finding("direction", name, f"{name}: direction "
                                    f"{entry['direction']:+d} (expected {exp_dir[name]:+d}): "
                                    "the servo is mounted mirrored"))
    ids = [e["id"] for e in found.values()]
    for sid in sorted({i for i in ids if ids.count(i) > 1}):
        joints = [n for n, e in found.items() if e["id"] == sid]
        findings.append(Finding("id", joints[0], f"servo {sid} moved for {', '.join(joints)}"))


def _check_limits(cal: Calibration, found: dict, findings: list[Finding]) -> None:
    for i, (name, j) in enumerate(zip(JOINT_NAMES, cal.joints)):
        if name not in found:
            continue
        for bound in (j.min_rad, j.max_rad):
            units = CENTER_UNITS + j.offset_units + j.direction * (bound - j.zero_rad) * \
                UNITS_PER_RAD
            if not 0 <= units <= SERVO_RANGE_UNITS:
                lo, hi = cal.limits_rad()
                findings.append(Finding("limit", name, f"{name}: the joint limit {bound:+.2f} "
                                        f"rad needs servo position {units:.0f}, outside "
                                        f"0..{SERVO_RANGE_UNITS}; the runtime clips it to "
                                        f"{lo[i]:+.2f}..{hi[i]:+.2f} rad"))
                break


def _small_moves(bus, operator, cal, stance_units, stance_rad, move_rad, yes, tol, move_ms,
                 findings) -> None:
    for i, (name, j) in enumerate(zip(JOINT_NAMES, cal.joints)):
        if not yes and not operator.confirm(f"move {name} (servo {j.id}) by {move_rad:+.2f} "
                                            "rad and back?"):
            operator.say(f"{name}: skipped")
            continue
        q = stance_rad.copy()
        q[i] += move_rad
        target = int(cal.to_units(q, clip=False)[i])
        bus.move_time_write(j.id, target, move_ms)
        time.sleep(move_ms / 1000.0 + 0.15)
        got = _read(bus, [j.id]).get(j.id)
        back = stance_units.get(j.id)
        if back is not None:
            bus.move_time_write(j.id, back, move_ms)
        if got is None or abs(got - target) > tol:
            findings.append(Finding("no_reach", name, f"{name}: commanded servo {j.id} to "
                                    f"{target}, read back {got}"))
        else:
            operator.say(f"{name}: +{move_rad:.2f} rad -> servo {j.id} at {got} "
                         f"(target {target}) ok")
    time.sleep(move_ms / 1000.0)


# ---- check ----------------------------------------------------------------------------------

def imu_at_rest(imu, samples: int = 200, period_s: float = 0.005) -> dict:
    """Gravity magnitude, tilt and gyro bias/noise from `samples` readings of a resting IMU."""
    acc, gyro = [], []
    for _ in range(samples):
        s = imu.read()
        acc.append(s.accel_mps2)
        gyro.append(s.gyro_radps)
        time.sleep(period_s)
    acc, gyro = np.asarray(acc), np.asarray(gyro)
    g = acc.mean(axis=0)
    norm = float(np.linalg.norm(g))
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, g[2] / norm)))) if norm > 0 else None
    bias = gyro.mean(axis=0)
    out = {"samples": samples, "gravity_mps2": norm, "gravity_error_mps2": norm - GRAVITY,
           "tilt_deg": tilt, "gyro_bias_radps": bias.tolist(),
           "gyro_noise_radps": gyro.std(axis=0).tolist(),
           "accel_noise_mps2": acc.std(axis=0).tolist()}
    problems = []
    if abs(norm - GRAVITY) > 0.5:
        problems.append(f"gravity reads {norm:.2f} m/s^2, not 9.81: accel range or scale wrong")
    if tilt is not None and tilt > 10:
        problems.append(f"the IMU is tilted {tilt:.0f} deg at rest: robot not level, or the "
                        "calibration's imu.axis_map is wrong")
    if float(np.abs(bias).max()) > math.radians(3):
        problems.append(f"gyro bias {np.degrees(bias).round(2).tolist()} deg/s is large "
                        "(the runtime subtracts it at start, but check the robot was still)")
    out["problems"] = problems
    return out


def bus_timing(bus: ServoBus, ids: Sequence[int], rounds: int = 5,
               write: bool = False) -> dict:
    """POS_READ round trips [ms] per read (p50/p99/max) over `rounds` passes over `ids`, and
    (with `write`) the time to hand a move of every servo to the UART plus its wire time."""
    times = []
    failures = 0
    for _ in range(rounds):
        for sid in ids:
            t0 = time.perf_counter()
            try:
                bus.pos_read(sid)
            except ServoBusError:
                failures += 1
                continue
            times.append((time.perf_counter() - t0) * 1000.0)
    arr = np.asarray(times) if times else np.zeros(1)
    out = {"reads": len(times), "failures": failures,
           "read_ms_p50": float(np.percentile(arr, 50)),
           "read_ms_p99": float(np.percentile(arr, 99)), "read_ms_max": float(arr.max()),
           "read_wire_model_ms": wire_time_s(6 + 8, bus.baudrate) * 1000.0,
           "full_readback_ms_p50": float(np.percentile(arr, 50)) * len(ids)}
    if write and ids:
        here = _read(bus, ids)
        t0 = time.perf_counter()
        n = bus.move_many({i: u for i, u in here.items()}, 0)
        out["write_call_ms"] = (time.perf_counter() - t0) * 1000.0
        out["write_bytes"] = n
        out["write_wire_ms"] = wire_time_s(n, bus.baudrate) * 1000.0
    return out

