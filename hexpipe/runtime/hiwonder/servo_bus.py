"""The bus-servo driver: LX-16A family frames over a pyserial port (a UART or a pty).

Bus time budget (why the backend reads round-robin). At 115200 baud 8N1 a byte is 10 bits on
the wire, 86.8 us. A MOVE_TIME_WRITE frame is 10 bytes (0.87 ms) and needs no reply; a POS_READ
is a 6-byte request plus an 8-byte reply, 14 bytes (1.22 ms) plus the servo's turnaround. So:

    write 18 targets            180 bytes   15.6 ms
    read 18 positions           252 bytes   21.9 ms + 18 turnarounds
    write 18 + read k           (180 + 14 k) bytes

A 50 Hz tick (20 ms) holds the 18 writes and about 3 reads; a full readback every tick does not
fit at all. `tick_bus_time_s` gives the figure for any mix, and benchmarks/bench_servo_bus.py
measures it against the emulator. Each reading carries its own timestamp so the caller can
judge how stale each joint is.

Errors: a read that gets no valid reply raises `ServoTimeout` (nothing usable arrived) or
`ServoChecksumError` (frames arrived but all were corrupted), after `retries` extra attempts.
`try_*` and `read_positions` return None / an error string instead, so one missing servo
cannot stall the control loop for more than `timeout_s * (1 + retries)`. The timeout counts
from when the reply can first be complete: the driver tracks the wire time of everything it
has written (writes return before the UART has sent them), so a read queued behind 18 writes
waits for them instead of timing out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import serial

from hexpipe.control.bus_model import (  # noqa: F401 - re-exported for the backend and tests
    BITS_PER_BYTE,
    MOVE_FRAME_BYTES,
    POS_REPLY_BYTES,
    READ_REQUEST_BYTES,
    tick_bus_time_s,
    wire_time_s,
)
from hexpipe.runtime.hiwonder import protocol as proto

if TYPE_CHECKING:
    from typing_extensions import Self

# The wire arithmetic is the bus model's (shared with the simulation); the frame sizes must
# agree with this protocol module's encoder.
assert MOVE_FRAME_BYTES == proto.frame_length(4)
assert READ_REQUEST_BYTES == proto.frame_length(0)
assert POS_REPLY_BYTES == proto.frame_length(2)


class ServoBusError(Exception):
    """A bus transaction failed (the control loop decides what that means)."""

    def __init__(self, message: str, servo_id: int, cmd: int) -> None:
        super().__init__(message)
        self.servo_id = servo_id
        self.cmd = cmd


class ServoTimeout(ServoBusError):
    """No valid reply arrived in time: a missing, unpowered or busy servo."""


class ServoChecksumError(ServoBusError):
    """Replies arrived but every one failed its checksum (noise on the line)."""


@dataclass
class BusStats:
    """Counters since the bus was opened."""

    requests: int = 0  # read requests sent, retries included
    replies: int = 0  # valid replies received
    retries: int = 0
    timeouts: int = 0  # reads that failed for good with ServoTimeout
    checksum_failures: int = 0  # reads that failed for good with ServoChecksumError
    bad_checksums: int = 0  # corrupted frames seen (each may have been retried)
    bytes_written: int = 0
    writes: int = 0  # write-only frames sent


@dataclass(frozen=True)
class PositionReading:
    """One servo's position read: `units` is None when the read failed (`error` says why)."""

    servo_id: int
    units: int | None
    stamp_s: float  # clock time the reply was decoded (or the read gave up)
    error: str | None = None


class ServoBus:
    """An LX-16A family servo bus on a serial port.

    Args:
        port: a device path (``/dev/ttyTHS1``, a pty slave path from the emulator) or an open
            pyserial-like object (read/write/reset_input_buffer/timeout/close).
        baudrate: 115200 for the HX-35H.
        timeout_s: how long to wait for one reply [s].
        retries: extra attempts after a timeout or bad checksum.
        echo: the port hears its own transmissions (single-wire half duplex without a
            direction pin): echoed request frames are skipped and write echoes drained.
        clock: time source for reading stamps [s]; monotonic by default. Timeouts and wire
            time always run on time.monotonic, whatever clock stamps the readings.
    """

    def __init__(
        self,
        port: str | serial.SerialBase,
        baudrate: int = 115200,
        timeout_s: float = 0.01,
        retries: int = 1,
        echo: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if timeout_s <= 0:
            raise ValueError("timeout_s must be positive")
        self.baudrate = baudrate
        self.timeout_s = timeout_s
        self.retries = retries
        self.echo = echo
        self.clock = clock
        # pyserial returns from read(n) as soon as n bytes are in, so this poll interval only
        # bounds how late a timeout is noticed (at most a quarter of timeout_s).
        poll_s = timeout_s / 4
        if isinstance(port, str):
            self._ser = serial.Serial(port, baudrate=baudrate, timeout=poll_s)
        else:
            self._ser = port
            self._ser.timeout = poll_s
        self._parser = proto.FrameParser()
        self.stats = BusStats()
        # When the bytes already handed to the UART will have left it: writes return at once,
        # so a read right after a burst of writes gets its reply only after they drain.
        self._wire_busy_until = 0.0

    # ---- lifecycle ---------------------------------------------------------------------------
    def close(self) -> None:
        if self._ser is not None and self._ser.is_open:
            self._ser.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- writes (no reply) -------------------------------------------------------------------
    def _queue_on_wire(self, n_bytes: int) -> float:
        """Account `n_bytes` just written; return when they will have left the UART [s]."""
        start = max(time.monotonic(), self._wire_busy_until)
        self._wire_busy_until = start + wire_time_s(n_bytes, self.baudrate)
        return self._wire_busy_until

    def wire_idle_at(self) -> float:
        """time.monotonic() [s] at which everything written so far has left the UART."""
        return self._wire_busy_until

    def _write(self, data: bytes) -> None:
        self._ser.write(data)
        self._queue_on_wire(len(data))
        self.stats.bytes_written += len(data)
        if self.echo:
            self._drain_echo(len(data))

    def _drain_echo(self, n_bytes: int) -> None:
        """Read back our own `n_bytes` so they do not pile up in the input buffer."""
        deadline = time.monotonic() + wire_time_s(n_bytes, self.baudrate) + self.timeout_s
        got = 0
        while got < n_bytes and time.monotonic() < deadline:
            got += len(self._ser.read(n_bytes - got))

    def move_time_write(self, servo_id: int, position_units: int, time_ms: int) -> None:
        """Move one servo to `position_units` (0..1000) in `time_ms`."""
        self._write(proto.encode_move_time(servo_id, position_units, time_ms))
        self.stats.writes += 1

    def move_many(
        self, targets: Mapping[int, int], time_ms: int, synchronized: bool = False
    ) -> int:
        """Move several servos with one serial write; returns the bytes sent.

        `synchronized=True` sends MOVE_TIME_WAIT_WRITE frames and one broadcast MOVE_START, so
        every servo starts together instead of 0.87 ms apart (6 bytes more on the wire).
        """
        frames = [
            proto.encode_move_time(sid, units, time_ms, wait=synchronized)
            for sid, units in targets.items()
        ]
        if synchronized:
            frames.append(proto.encode(proto.BROADCAST_ID, proto.SERVO_MOVE_START))
        data = b"".join(frames)
        self._write(data)
        self.stats.writes += len(frames)
        return len(data)

    def load(self, servo_id: int, on: bool) -> None:
        """Motor on (holds position) or off (limp). `servo_id` may be BROADCAST_ID."""
        self._write(proto.encode_load(servo_id, on))
        self.stats.writes += 1

    def unload_all(self) -> None:
        """Every servo limp (broadcast; nothing answers)."""
        self.load(proto.BROADCAST_ID, False)

    # ---- reads -------------------------------------------------------------------------------
    def _read(self, servo_id: int, cmd: int) -> proto.Frame:
        """Request, wait for the matching reply, retry on timeout or bad checksum."""
        if not 0 <= servo_id <= proto.MAX_ID:
            raise ValueError(f"cannot read from servo id {servo_id}: not 0..{proto.MAX_ID}")
        request = proto.encode_read(servo_id, cmd)
        n_params = proto.REPLY_PARAM_BYTES[cmd]
        bad_checksum = False
        for attempt in range(1 + self.retries):
            if attempt:
                self.stats.retries += 1
            # Drop anything left from an earlier transaction (a late reply, echoes, noise).
            self._ser.reset_input_buffer()
            self._parser.reset()
            errors_before = self._parser.checksum_errors
            self._ser.write(request)
            sent_at = self._queue_on_wire(len(request))
            self.stats.requests += 1
            self.stats.bytes_written += len(request)
            # The timeout runs from when the reply can first be whole on the wire.
            deadline = sent_at + wire_time_s(proto.frame_length(n_params), self.baudrate) \
                + self.timeout_s
            frame = self._await_reply(servo_id, cmd, n_params, deadline)
            self._wire_busy_until = max(self._wire_busy_until, time.monotonic())
            seen = self._parser.checksum_errors - errors_before
            self.stats.bad_checksums += seen
            bad_checksum = bad_checksum or seen > 0
            if frame is not None:
                self.stats.replies += 1
                return frame
        what = f"servo {servo_id}: no valid reply to command {cmd}"
        if bad_checksum:
            self.stats.checksum_failures += 1
            raise ServoChecksumError(f"{what} (corrupted replies)", servo_id, cmd)
        self.stats.timeouts += 1
        raise ServoTimeout(f"{what} within {self.timeout_s * 1e3:.1f} ms", servo_id, cmd)

    def _await_reply(self, servo_id: int, cmd: int, n_params: int,
                     deadline: float) -> proto.Frame | None:
        # The request's echo (same id and cmd, no params) and stray frames do not match.
        want = proto.frame_length(n_params)
        while time.monotonic() < deadline:
            chunk = self._ser.read(max(1, want - self._parser.buffered))
            if not chunk:
                continue
            for frame in self._parser.feed(chunk):
                if (frame.servo_id == servo_id and frame.cmd == cmd
                        and len(frame.params) == n_params):
                    return frame
        return None

    def pos_read(self, servo_id: int) -> int:
        """Position [units, 0..1000 nominal; signed]. Raises ServoBusError."""
        return self._read(servo_id, proto.SERVO_POS_READ).value()

    def vin_read(self, servo_id: int) -> int:
        """Supply voltage at the servo [mV]. Raises ServoBusError."""
        return self._read(servo_id, proto.SERVO_VIN_READ).value()

    def temp_read(self, servo_id: int) -> int:
        """Internal temperature [deg C]. Raises ServoBusError."""
        return self._read(servo_id, proto.SERVO_TEMP_READ).value()

    def load_read(self, servo_id: int) -> bool:
        """True when the motor is loaded (holding). Raises ServoBusError."""
        return bool(self._read(servo_id, proto.SERVO_LOAD_OR_UNLOAD_READ).value())

    def try_pos_read(self, servo_id: int) -> PositionReading:
        """`pos_read` that never raises: a failed read gives units None and the error."""
        try:
            units = self.pos_read(servo_id)
        except ServoBusError as exc:
            return PositionReading(servo_id, None, self.clock(), str(exc))
        return PositionReading(servo_id, units, self.clock())

    def read_positions(self, servo_ids: Iterable[int]) -> list[PositionReading]:
        """Read several servos one after the other; failures are reported, not raised."""
        return [self.try_pos_read(sid) for sid in servo_ids]

    def scan(self, servo_ids: Iterable[int] = range(1, 19)) -> list[int]:
        """The ids among `servo_ids` that answer a POS_READ (bring-up helper)."""
        return [r.servo_id for r in self.read_positions(servo_ids) if r.units is not None]
