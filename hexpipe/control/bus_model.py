"""The servo bus in numbers: which joints are read each control tick, and when (numpy only).

The JetHexa's 18 HX-35H servos share one half-duplex UART (LX bus protocol, 115200 8N1, see
docs/hardware.md). A frame is `0x55 0x55 ID LEN CMD PARAMS... CHK`: 6 bytes + its params, 10
bits a byte on the wire. Each control tick the runtime writes all 18 targets
(SERVO_MOVE_TIME_WRITE, 4 params: 10 bytes, no reply) and spends the rest of the period on
position reads (SERVO_POS_READ: a 6-byte request and an 8-byte reply), round-robin over the
joints. At 50 Hz: writes 18 x 10 x 10 / 115200 = 15.6 ms, a read 14 x 10 / 115200 = 1.22 ms,
so 3.6 reads fit in a 20 ms tick on average and a joint is read every 5 ticks (100 ms; the
oldest reading is up to 120 ms old; benchmarks/bench_servo_bus.py measured 2-3 reads a tick on
the pty emulator of a loaded machine).

`BusModel` turns that into a schedule that the `hiwonder` backend (`ServoReadback` takes its
next joint from `RoundRobinSchedule`) and the simulation (`hexpipe.sim.robot`) both follow:
- `reads_per_period`: position reads the bus has room for in one period, on average (3.6);
- `tick()`: the reads of the next tick, each with the time its reply arrives after the
  tick's start (`HOUSEKEEPING` marks a slot spent on a temperature / voltage read, every
  `housekeeping_every` position reads, as on the robot). This is the hiwonder backend's
  threaded bus worker: writes first, reads in all the time left, a read that does not fit
  finishing early in the next tick (3 or 4 replies a tick).

`kind="ideal"` is the old behaviour: every joint read at the end of every tick.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from hexpipe.control.periods import DEFAULT_POLICY_DT_S

BusKind = Literal["ideal", "lx115200"]
BUS_KINDS: tuple[str, ...] = ("ideal", "lx115200")

BITS_PER_BYTE = 10  # 8N1: start bit, 8 data bits, stop bit
FRAME_OVERHEAD_BYTES = 6  # 0x55 0x55 ID LEN CMD ... CHK


def frame_bytes(n_params: int) -> int:
    """Bytes of one LX-protocol frame with `n_params` parameter bytes."""
    return FRAME_OVERHEAD_BYTES + n_params


MOVE_FRAME_BYTES = frame_bytes(4)  # SERVO_MOVE_TIME_WRITE: pos lo/hi, time lo/hi -> 10
READ_REQUEST_BYTES = frame_bytes(0)  # SERVO_POS_READ request -> 6
POS_REPLY_BYTES = frame_bytes(2)  # its reply: signed 16-bit position -> 8
MOVE_START_FRAMES = 0.6  # broadcast MOVE_START (6 bytes) in units of a move frame
HOUSEKEEPING = -1  # a slot spent on a temperature / voltage read, not a position
LX_BAUDRATE = 115200


def wire_time_s(n_bytes: float, baudrate: int = LX_BAUDRATE) -> float:
    """Time [s] `n_bytes` occupy the wire at `baudrate`, 8N1."""
    return n_bytes * BITS_PER_BYTE / baudrate


def tick_bus_time_s(n_writes: float, n_reads: int, baudrate: int = LX_BAUDRATE,
                    reply_latency_s: float = 0.0) -> float:
    """Bus time [s] of one control tick: `n_writes` MOVE_TIME_WRITEs and `n_reads` POS_READs."""
    n_bytes = n_writes * MOVE_FRAME_BYTES + n_reads * (READ_REQUEST_BYTES + POS_REPLY_BYTES)
    return wire_time_s(n_bytes, baudrate) + n_reads * reply_latency_s


class RoundRobinSchedule:
    """Which joint to read next: a cycle over `n` joints, housekeeping every so often, and
    joints that keep failing skipped except on every `probe_every`-th cycle."""

    def __init__(self, n: int = 18, housekeeping_every: int = 50, probe_every: int = 10) -> None:
        self.n, self.housekeeping_every, self.probe_every = n, housekeeping_every, probe_every
        self.reset()

    def reset(self) -> None:
        self.cursor = 0
        self.rounds = 0
        self.since_housekeeping = 0

    def next_slot(self, failing: np.ndarray | None = None) -> int | None:
        """The joint to read (or HOUSEKEEPING); None when every joint is failing, none due."""
        if self.housekeeping_every and self.since_housekeeping >= self.housekeeping_every:
            self.since_housekeeping = 0
            return HOUSEKEEPING
        for _ in range(self.n):
            j = self.cursor
            self.cursor = (self.cursor + 1) % self.n
            if self.cursor == 0:
                self.rounds += 1
            if failing is None or not failing[j] or self.rounds % self.probe_every == 0:
                self.since_housekeeping += 1
                return j
        return None


class BusModel:
    """The read schedule of the JetHexa's servo bus at one control period (module docstring).

    Args:
        kind: "lx115200" (the robot's bus) or "ideal" (all joints every tick, at its end).
        period_s: control period [s] (the policy period; a tick writes all 18 targets once).
        n_joints: servos on the bus.
        baudrate: UART rate [bit/s].
        reply_latency_s: servo turnaround before its reply [s] (0: wire time only).
        housekeeping_every: position reads between two housekeeping reads (0: none).
        synchronized_moves: MOVE_TIME_WAIT_WRITE + MOVE_START (a little more write time).
    """

    def __init__(self, kind: str = "lx115200", period_s: float = DEFAULT_POLICY_DT_S,
                 n_joints: int = 18,
                 baudrate: int = LX_BAUDRATE, reply_latency_s: float = 0.0,
                 housekeeping_every: int = 50, synchronized_moves: bool = False) -> None:
        if kind not in BUS_KINDS:
            raise ValueError(f"bus kind {kind!r} is not one of {BUS_KINDS}")
        if not period_s > 0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.kind, self.period_s, self.n_joints = kind, float(period_s), int(n_joints)
        self.baudrate, self.reply_latency_s = int(baudrate), float(reply_latency_s)
        self.housekeeping_every = int(housekeeping_every) if kind != "ideal" else 0
        writes = n_joints + (MOVE_START_FRAMES if synchronized_moves else 0.0)
        self.write_time_s = tick_bus_time_s(writes, 0, baudrate)
        self.read_time_s = wire_time_s(READ_REQUEST_BYTES + POS_REPLY_BYTES, baudrate) \
            + reply_latency_s
        if kind == "ideal":
            self.reads_per_period = float(n_joints)
        else:  # all the time the writes leave, on average (a read may straddle two ticks)
            self.reads_per_period = max(self.period_s - self.write_time_s, 0.0) / self.read_time_s
        self.schedule = RoundRobinSchedule(n_joints, self.housekeeping_every)
        self.reset()

    def reset(self) -> None:
        self.schedule.reset()
        self._pending: int | None = None  # the read on the wire when the last tick ended
        self._carry_s = 0.0  # when, into the next tick, its reply arrives

    def tick(self) -> list[tuple[int, float]]:
        """The reads whose replies arrive in the next tick, in bus order: (slot, offset_s)
        with slot a joint index or HOUSEKEEPING and offset_s in (0, period_s] the arrival
        time after the tick's start. A tick: the read still on the wire completes, the 18
        writes go out (as soon as `command` hands them over, at the tick's start), then reads
        back to back; the one that does not fit completes early in the next tick."""
        if self.kind == "ideal":
            return [(j, self.period_s) for j in range(self.n_joints)]
        out: list[tuple[int, float]] = []
        t = 0.0
        if self._pending is not None:
            out.append((self._pending, self._carry_s))
            t, self._pending = self._carry_s, None
        t += self.write_time_s
        if self.read_time_s <= 0:
            return out
        while t < self.period_s:
            slot = self.schedule.next_slot()
            slot = HOUSEKEEPING if slot is None else slot
            done = t + self.read_time_s
            if done <= self.period_s:
                out.append((slot, done))
                t = done
            else:
                self._pending, self._carry_s = slot, done - self.period_s
                break
        return out

    def joint_period_s(self) -> float:
        """How often one joint is read [s] (housekeeping aside)."""
        if self.reads_per_period <= 0:
            return math.inf
        return math.ceil(self.n_joints / self.reads_per_period) * self.period_s

    def expected_joint_age_s(self) -> float:
        """Worst age [s] of the oldest joint reading, as a staleness limit must allow:
        one joint cycle, plus a period for housekeeping slots and the tick's own phase."""
        if self.kind == "ideal":
            return self.period_s
        return self.joint_period_s() + self.period_s

    def describe(self) -> dict:
        return {"kind": self.kind, "period_s": self.period_s, "baudrate": self.baudrate,
                "reads_per_period": self.reads_per_period,
                "write_time_s": self.write_time_s, "read_time_s": self.read_time_s,
                "housekeeping_every": self.housekeeping_every}
