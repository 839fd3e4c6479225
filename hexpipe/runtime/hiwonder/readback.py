"""Round-robin servo readback: which servo to read next, and the latest reading of each.

The bus cannot read all 18 servos every control tick (21.9 ms of wire time at 115200 baud),
so readings are spread out: each `step(n)` spends n read slots, one POS_READ each, on the next
joints of the cycle, and every `housekeeping_every` position reads one slot goes to a
housekeeping read instead (a servo temperature, alternating with the supply voltage). Every
joint keeps the clock time its own reading arrived.

A servo that fails `skip_failing_after` reads in a row is only tried again every
`probe_every` cycles, so one dead servo cannot spend a timeout in every tick. A joint never
read holds NaN with stamp -inf.

Thread-safe: `step` and `read_all` (the bus side) and `snapshot` (the control side) may run in
different threads.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from hexpipe.control.bus_model import HOUSEKEEPING, RoundRobinSchedule
from hexpipe.runtime.hiwonder.servo_bus import PositionReading, ServoBus, ServoBusError


@dataclass(frozen=True)
class ReadbackSnapshot:
    """Copies of the readback state, JOINT order (the calibration's)."""

    units: np.ndarray  # (n,) last good position [servo units], NaN if never read
    stamps_s: np.ndarray  # (n,) when each arrived [s], -inf if never read
    failures: np.ndarray  # (n,) consecutive failed reads
    vel_units_per_s: np.ndarray  # (n,) between a joint's last two readings, NaN until two
    temp_c: np.ndarray  # (n,) last temperature read [deg C], NaN if none yet
    vin_mv: float  # last supply voltage read [mV]
    position_reads: int  # successful + failed position reads so far


class ServoReadback:
    """Round-robin schedule and cache of servo positions for servo `ids` (joint order)."""

    def __init__(self, bus: ServoBus, ids: Iterable[int], housekeeping_every: int = 50,
                 skip_failing_after: int = 3, probe_every: int = 10) -> None:
        self.bus = bus
        self.ids = [int(i) for i in ids]
        n = len(self.ids)
        self.housekeeping_every = housekeeping_every
        self.skip_failing_after = skip_failing_after
        self.probe_every = probe_every
        self._lock = threading.Lock()
        self._units = np.full(n, np.nan)
        self._stamps = np.full(n, -math.inf)
        self._vel = np.full(n, np.nan)
        self._failures = np.zeros(n, dtype=int)
        self._temp_c = np.full(n, np.nan)
        self._vin_mv = math.nan
        # The same schedule the simulation's bus model follows (hexpipe.control.bus_model).
        self.schedule = RoundRobinSchedule(n, housekeeping_every, probe_every)
        self.read_log: deque[int] = deque(maxlen=4096)  # joint of each recent position read
        self._position_reads = 0
        self._housekeeping_count = 0
        self._housekeeping_cursor = 0

    # ---- bus side ----------------------------------------------------------------------------
    def read_all(self) -> list[PositionReading]:
        """Read every servo once, in order (start-up)."""
        readings = self.bus.read_positions(self.ids)
        for j, r in enumerate(readings):
            self._store(j, r)
        return readings

    def read_vin(self, joint: int) -> float:
        """Supply voltage at one servo [mV]; raises ServoBusError."""
        mv = float(self.bus.vin_read(self.ids[joint]))
        with self._lock:
            self._vin_mv = mv
        return mv

    def step(self, n_slots: int) -> int:
        """Spend `n_slots` reads: the next positions of the cycle, or housekeeping when due.

        Returns the reads made (fewer when every servo is failing and none is due a probe)."""
        done = 0
        for _ in range(n_slots):
            slot = self.schedule.next_slot(self._failures >= self.skip_failing_after)
            if slot == HOUSEKEEPING:
                self._housekeeping()
                done += 1
                continue
            if slot is None:
                break
            self.read_log.append(slot)
            self._store(slot, self.bus.try_pos_read(self.ids[slot]))
            done += 1
        return done

    def _store(self, j: int, r: PositionReading) -> None:
        with self._lock:
            self._position_reads += 1
            if r.units is None:
                self._failures[j] += 1
            else:
                # Velocity from this joint's own two latest readings: with round-robin reads a
                # difference of whole frames would divide one joint's motion by the wrong dt.
                dt = r.stamp_s - self._stamps[j]
                if math.isfinite(dt) and dt > 0:
                    self._vel[j] = (r.units - self._units[j]) / dt
                self._units[j] = r.units
                self._stamps[j] = r.stamp_s
                self._failures[j] = 0

    def _housekeeping(self) -> None:
        j = self._housekeeping_cursor % len(self.ids)
        self._housekeeping_count += 1
        try:
            if self._housekeeping_count % 2:
                temp = self.bus.temp_read(self.ids[j])
                with self._lock:
                    self._temp_c[j] = temp
                self._housekeeping_cursor += 1
            else:
                self.read_vin(j)
        except ServoBusError:
            self._housekeeping_cursor += 1  # try the next servo next time

    # ---- control side ------------------------------------------------------------------------
    def snapshot(self) -> ReadbackSnapshot:
        with self._lock:
            return ReadbackSnapshot(self._units.copy(), self._stamps.copy(),
                                    self._failures.copy(), self._vel.copy(), self._temp_c.copy(), self._vin_mv,
                                    self._position_reads)
