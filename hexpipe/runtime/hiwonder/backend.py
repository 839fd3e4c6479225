"""`HiwonderBackend`: the real JetHexa behind `hexpipe.runtime.backend.Backend`.

    backend = open_hiwonder("/dev/ttyTHS1", i2c_bus=1)   # or a pty path from the emulator
    frame = backend.start()          # IMU up + gyro bias, every servo read once, battery checked
    loop:
        backend.command(q_target_rad, move_time_s=policy_dt)   # 18 MOVE_TIME_WRITEs, no reply
        frame = backend.read()       # latest servo positions + one IMU sample
    backend.close()

Bus time by design. Writes need no reply, so all 18 targets go out every tick (180 bytes,
15.6 ms at 115200 baud); positions are read back round-robin (`readback.py`), each joint with
the time its own reading arrived: `frame.extra["joint_pos_stamps_s"]` (18,). The frame's
`joint_pos_stamp_s` is the *oldest* of them, so a staleness check on it is conservative; it
must allow `expected_joint_age_s(period_s)` (about 0.12 s at 50 Hz).

Two modes:
- threaded (default): a `BusWorker` thread owns the bus, sends each command as soon as it
  comes and fills all remaining bus time with reads; `read()` and `command()` do not touch
  the wire, so the loop's compute overlaps the 15.6 ms of writes.
- synchronous (`threaded=False`): `read()` itself makes `reads_per_tick` reads (they queue
  behind the previous command's writes). Deterministic; costs the loop the bus time.

Failures do not stop the loop: a servo that does not answer keeps its last reading and its
old stamp (staleness shows), and is skipped between probes once failing. A never-read joint
reads NaN with stamp -inf. An IMU error keeps the last IMU sample and its old stamp.
`start()` is strict instead: a missing servo, a low battery or a bad IMU is a HexpipeError.

Clock: `time.monotonic` unless given; every stamp in a frame is on that clock [s].
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from hexpipe.control.attitude import AttitudeFilter
from hexpipe.control.bus_model import BusModel
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES
from hexpipe.runtime.backend import SensorFrame
from hexpipe.runtime.hiwonder.bus_worker import BusWorker
from hexpipe.runtime.hiwonder.calibration import Calibration
from hexpipe.runtime.hiwonder.mpu6050 import MPU6050, ImuError, ImuSample, open_smbus
from hexpipe.runtime.hiwonder.readback import ServoReadback
from hexpipe.runtime.hiwonder.servo_bus import (
    MOVE_FRAME_BYTES,
    ServoBus,
    ServoBusError,
    tick_bus_time_s,
    wire_time_s,
)

N_JOINTS = len(JOINT_NAMES)


class HiwonderBackend:
    """JetHexa hardware: HX-35H bus servos + MPU6050, through a ServoBus and an MPU6050 driver.

    Args:
        bus: the servo bus.
        imu: the IMU driver, or None for servo-only bench work (gyro/accel NaN, no quaternion).
        calibration: joint <-> servo mapping.
        threaded: run the bus in a `BusWorker` thread (see the module docstring).
        reads_per_tick: synchronous mode: servo reads per `read()` (1..18). The default 2
            fits a 50 Hz tick: 18 writes + 2 reads = 18.5 ms of wire time.
        min_vin_mv: `start()` refuses a lower supply voltage [mV] (3S pack: 10.0 V is empty).
        housekeeping_every: position reads between two housekeeping reads (a servo's
            temperature, alternating with the supply voltage); 0 disables them.
        skip_failing_after, probe_every: see readback.py.
        allow_missing: let `start()` pass with servos that do not answer (bench work only).
        synchronized_moves: MOVE_TIME_WAIT_WRITE + broadcast MOVE_START (all servos start
            together; 6 bytes more a tick).
        skip_unchanged_writes: leave out servos whose target (in units) has not changed since
            it was last sent: standing still frees the bus for reads. Writes have no
            acknowledgement, so every `refresh_every`-th command sends all 18 anyway, in
            case a frame was lost on the wire.
        unload_on_close: make every servo limp in `close()` (the robot sinks to the floor).
        gyro_calibration_samples: samples averaged for the gyro bias in `start()` (0 skips).
        filter_tau_s: complementary filter time constant [s].
        clock: time source [s].
    """

    name = "hiwonder"

    def __init__(
        self,
        bus: ServoBus,
        imu: MPU6050 | None,
        calibration: Calibration,
        *,
        threaded: bool = True,
        reads_per_tick: int = 2,
        min_vin_mv: int = 10000,
        housekeeping_every: int = 50,
        skip_failing_after: int = 3,
        probe_every: int = 10,
        allow_missing: bool = False,
        synchronized_moves: bool = False,
        skip_unchanged_writes: bool = True,
        refresh_every: int = 25,
        unload_on_close: bool = False,
        gyro_calibration_samples: int = 200,
        filter_tau_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not 1 <= reads_per_tick <= N_JOINTS:
            raise HexpipeError(f"reads_per_tick {reads_per_tick} must be 1..{N_JOINTS}")
        self.bus = bus
        self.imu = imu
        self.calibration = calibration
        self.threaded = threaded
        self.reads_per_tick = reads_per_tick
        self.min_vin_mv = min_vin_mv
        self.allow_missing = allow_missing
        self.synchronized_moves = synchronized_moves
        self.skip_unchanged_writes = skip_unchanged_writes
        self.refresh_every = max(int(refresh_every), 1)
        self._last_sent_units: np.ndarray | None = None
        self._commands_since_refresh = 0
        self.unload_on_close = unload_on_close
        self.gyro_calibration_samples = gyro_calibration_samples
        self.filter = AttitudeFilter(tau_s=filter_tau_s)
        self.clock = clock
        self._ids = calibration.ids
        self.readback = ServoReadback(bus, self._ids, housekeeping_every=housekeeping_every,
                                      skip_failing_after=skip_failing_after,
                                      probe_every=probe_every)
        self.worker = BusWorker(bus, self.readback) if threaded else None
        self._imu_sample: ImuSample | None = None
        self._imu_error: str | None = None
        self._quat: np.ndarray | None = None
        self._last_command_rad: np.ndarray | None = None
        self._last_read_s = math.nan
        self._closed = False

    # ---- the bus budget ----------------------------------------------------------------------
    def estimated_tick_bus_time_s(self, reply_latency_s: float = 0.0) -> float:
        """Synchronous mode: wire time of one tick, 18 writes + `reads_per_tick` reads."""
        writes = N_JOINTS + (0.6 if self.synchronized_moves else 0.0)  # MOVE_START ~ 0.6 frame
        return tick_bus_time_s(writes, self.reads_per_tick, self.bus.baudrate, reply_latency_s)

    def bus_model(self, period_s: float, reply_latency_s: float = 0.0) -> BusModel:
        """The bus schedule at `period_s` (the simulation follows the same one)."""
        return BusModel("lx115200", period_s, N_JOINTS, self.bus.baudrate, reply_latency_s,
                        self.readback.housekeeping_every, self.synchronized_moves)

    def reads_per_period(self, period_s: float, reply_latency_s: float = 0.0) -> float:
        """Position reads the bus has room for in one control period (threaded mode: all the
        time the 18 writes leave, `BusModel.reads_per_period`; synchronous: `reads_per_tick`)."""
        if not self.threaded:
            return float(self.reads_per_tick)
        return self.bus_model(period_s, reply_latency_s).reads_per_period

    def expected_joint_age_s(self, period_s: float, reply_latency_s: float = 0.0) -> float:
        """Worst age [s] of the oldest joint reading at `period_s` a tick, faults aside: what
        a staleness limit on `frame.joint_pos_stamp_s` must allow. Housekeeping reads and
        the tick's own phase add up to one period more."""
        per_period = self.reads_per_period(period_s, reply_latency_s)
        if per_period <= 0:
            return math.inf
        return (math.ceil(N_JOINTS / per_period) + 1) * period_s

    def describe(self) -> dict:
        """What this backend is, for the run's metadata."""
        return {"backend": self.name, "calibration": self.calibration.source,
                "calibration_verified": self.calibration.verified,
                "baudrate": self.bus.baudrate, "threaded": self.threaded,
                "reads_per_tick": None if self.threaded else self.reads_per_tick,
                "housekeeping_every": self.readback.housekeeping_every,
                "write_wire_time_s": wire_time_s(N_JOINTS * MOVE_FRAME_BYTES,
                                                 self.bus.baudrate),
                "synchronized_moves": self.synchronized_moves, "imu": self.imu is not None}

    # ---- Backend -----------------------------------------------------------------------------
    def start(self) -> SensorFrame:
        """Bring the IMU up, read every servo once and check the supply; no motion."""
        if self.imu is not None:
            self.imu.open()
            if self.gyro_calibration_samples:
                self.imu.calibrate_gyro_bias(self.gyro_calibration_samples)
            self._read_imu(reset_filter=True)
        readings = self.readback.read_all()
        missing = [f"{JOINT_NAMES[j]} (id {r.servo_id})" for j, r in enumerate(readings)
                   if r.units is None]
        if missing and not self.allow_missing:
            raise HexpipeError(f"servo(s) {', '.join(missing)} do not answer on the bus; check "
                               "their cables and ids against the calibration file")
        answering = [j for j, r in enumerate(readings) if r.units is not None]
        if not answering:
            raise HexpipeError("no servo answers on the bus; check the port, the baud rate "
                               "(115200) and that the servo power switch is on")
        try:
            vin_mv = self.readback.read_vin(answering[0])
        except ServoBusError as exc:
            raise HexpipeError(f"could not read the supply voltage ({exc})") from exc
        if vin_mv < self.min_vin_mv:
            raise HexpipeError(f"the servo supply reads {vin_mv / 1000:.2f} V, below "
                               f"{self.min_vin_mv / 1000:.2f} V; charge the battery")
        if self.worker is not None:
            self.worker.start()
        return self._frame()

    def stationary_gyro(self, n: int, interval_s: float = 0.005,
                        max_std_dps: float = 0.5) -> np.ndarray:
        """`n` gyro readings (n, 3) [rad/s] of the robot standing still, before the walk (the
        policy's heading_relative attitude averages them into its gyro bias). Raises
        HexpipeError without an IMU or when the rate scatters (the robot moved)."""
        if self.imu is None:
            raise HexpipeError("no IMU: the policy's attitude input (heading_relative) needs one")
        rates = []
        for _ in range(int(n)):
            rates.append(self.imu.read().gyro_radps)
            if interval_s > 0:
                time.sleep(interval_s)
        rates = np.array(rates)
        if np.any(np.rad2deg(rates.std(axis=0)) > max_std_dps):
            raise HexpipeError("the gyro scattered while the robot should stand still before "
                               "the walk; keep it still and start again")
        return rates

    def read(self) -> SensorFrame:
        """The latest servo positions and one IMU sample (synchronous mode: after
        `reads_per_tick` reads)."""
        self._check_worker()
        if self.worker is None:
            t0 = self.clock()
            self.readback.step(self.reads_per_tick)
            self._last_read_s = self.clock() - t0
        if self.imu is not None:
            self._read_imu()
        return self._frame()

    def command(self, joint_targets_rad: np.ndarray, move_time_s: float) -> None:
        """All 18 targets, clipped to the calibrated limits, reached in `move_time_s`."""
        self._check_worker()
        targets = np.asarray(joint_targets_rad, dtype=float).reshape(N_JOINTS)
        if not np.all(np.isfinite(targets)):
            raise ValueError("joint targets contain NaN or inf")
        units = self.calibration.to_units(targets)
        time_ms = round(max(move_time_s, 0.0) * 1000)
        send = np.ones(N_JOINTS, dtype=bool)
        self._commands_since_refresh += 1
        if (self.skip_unchanged_writes and self._last_sent_units is not None
                and self._commands_since_refresh < self.refresh_every):
            send = units != self._last_sent_units
        else:
            self._commands_since_refresh = 0
        self._last_sent_units = units
        self._last_command_rad = self.calibration.to_rad(units)
        if not send.any():
            return
        job = {int(i): int(u) for i, u, s in zip(self._ids, units, send) if s}
        if self.worker is not None:
            self.worker.submit(job, time_ms, self.synchronized_moves)
        else:
            self.bus.move_many(job, time_ms, synchronized=self.synchronized_moves)

    def advance(self, dt_s: float) -> None:
        """Real time advances by itself."""

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self.worker is not None:
                self.worker.stop()
            if self.unload_on_close:
                self.bus.unload_all()
        finally:
            self.bus.close()
            bus = getattr(self.imu, "bus", None)
            if bus is not None and hasattr(bus, "close"):
                bus.close()

    # ---- internals ---------------------------------------------------------------------------
    def _check_worker(self) -> None:
        if self.worker is not None and (self.worker.error is not None or self.worker.died):
            raise HexpipeError(f"the servo bus failed ({self.worker.error or 'worker ended'}); "
                               "check the cable and the port, then start again")

    def _read_imu(self, reset_filter: bool = False) -> None:
        try:
            sample = self.imu.read()
        except ImuError as exc:
            self._imu_error = str(exc)
            return
        self._imu_error = None
        if reset_filter or self._imu_sample is None:
            self._quat = self.filter.reset(sample.accel_mps2)
        else:
            dt_s = sample.stamp_s - self._imu_sample.stamp_s
            self._quat = self.filter.update(sample.gyro_radps, sample.accel_mps2, dt_s)
        self._imu_sample = sample

    def _frame(self) -> SensorFrame:
        s = self._imu_sample
        rb = self.readback.snapshot()
        nan3 = np.full(3, np.nan)
        failing = [JOINT_NAMES[j] for j in range(N_JOINTS)
                   if rb.failures[j] >= self.readback.skip_failing_after]
        extra = {
            "joint_pos_stamps_s": rb.stamps_s,
            # Per-joint finite difference of that joint's two latest readings [rad/s], NaN
            # until a joint has two; as old as the readback cycle. Use it rather than
            # differencing whole frames, whose joints were read at different times.
            "joint_vel_radps": self.calibration.rate_to_radps(rb.vel_units_per_s),
            "joint_read_failures": rb.failures,
            "failing_joints": failing,
            "vin_mv": rb.vin_mv,
            "temp_c": rb.temp_c,
            "position_reads": rb.position_reads,
            "imu_ok": self.imu is not None and self._imu_error is None,
            "imu_error": self._imu_error,
            "imu_temp_c": s.temp_c if s is not None else math.nan,
            "bus_read_s": self._last_read_s,
            "bus_stats": vars(self.bus.stats).copy(),
            "last_command_rad": (self._last_command_rad.copy()
                                 if self._last_command_rad is not None else None),
        }
        return SensorFrame(
            stamp_s=self.clock(),
            joint_pos_rad=self.calibration.to_rad(rb.units),
            joint_pos_stamp_s=float(rb.stamps_s.min()),
            gyro_body_radps=s.gyro_radps.copy() if s is not None else nan3,
            accel_body_mps2=s.accel_mps2.copy() if s is not None else nan3.copy(),
            imu_stamp_s=s.stamp_s if s is not None else -math.inf,
            quat_wxyz=self._quat.copy() if self._quat is not None else None,
            extra=extra,
        )


def open_hiwonder(
    serial_port: str = "/dev/ttyTHS1",
    i2c_bus: int | object | None = 1,
    calibration_path: str | None = None,
    *,
    baudrate: int = 115200,
    timeout_s: float = 0.01,
    retries: int = 1,
    echo: bool = False,
    imu_kwargs: dict | None = None,
    **backend_kwargs,
) -> HiwonderBackend:
    """Open the JetHexa's servo bus and IMU and return a (not yet started) HiwonderBackend.

    `serial_port` is a device path (a pty path from ServoBusEmulator works); `i2c_bus` an I2C
    bus number, an SMBus-like object (e.g. FakeMPU6050) or None for no IMU;
    `calibration_path` None means the packaged JetHexa default. `imu_kwargs` go to MPU6050,
    the rest to HiwonderBackend.
    """
    calibration = Calibration.load(calibration_path)
    # One clock for every stamp in a frame: the backend's, if given, goes to bus and IMU too.
    clock = backend_kwargs.get("clock", time.monotonic)
    try:
        bus = ServoBus(serial_port, baudrate=baudrate, timeout_s=timeout_s, retries=retries,
                       echo=echo, clock=clock)
    except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
        raise HexpipeError(f"cannot open serial port {serial_port} ({exc}); check the path "
                           "(/dev/ttyTHS1 on the Nano) and that your user is in the dialout "
                           "group") from exc
    imu = None
    if i2c_bus is not None:
        smbus = open_smbus(i2c_bus) if isinstance(i2c_bus, int) else i2c_bus
        kwargs = {"address": calibration.imu_address, "axis_map": calibration.imu_axis_map,
                  "clock": clock, **(imu_kwargs or {})}
        try:
            imu = MPU6050(smbus, **kwargs)
        except HexpipeError:
            bus.close()
            raise
    return HiwonderBackend(bus, imu, calibration, **backend_kwargs)
