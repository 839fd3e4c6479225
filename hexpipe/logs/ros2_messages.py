"""ROS 2 message definitions and CDR encoders for the two standard types hexpipe records.

Why hand-written encoders: the robot installs only the small `robot` extra (numpy + mcap), so the
recorder cannot depend on `mcap-ros2-support` or `rosbags`. JointState and Imu have a fixed,
simple CDR layout; the tests check these bytes against both rosbags' and mcap-ros2's decoders.

The schema texts are the full concatenated `.msg` definitions (dependencies after `====` lines,
`MSG: pkg/Type` headers), as rosbag2's MCAP storage writes them, so rosbags, Foxglove,
PlotJuggler and `ros2 bag` can build the types from the file alone.

CDR notes (XCDR1, little endian, what ROS 2 uses): a 4-byte encapsulation header
`00 01 00 00`, then fields; every primitive is aligned to its own size counted from the end of
the encapsulation header; strings are uint32 length (including the NUL) + bytes + NUL;
sequences are a uint32 count followed by the elements.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
IMU_TYPE = "sensor_msgs/msg/Imu"

_SEPARATOR = "=" * 80 + "\n"

_TIME_MSG = "int32 sec\nuint32 nanosec\n"
_HEADER_MSG = "builtin_interfaces/Time stamp\nstring frame_id\n"
_QUATERNION_MSG = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_VECTOR3_MSG = "float64 x\nfloat64 y\nfloat64 z\n"


def _concat(main: str, deps: Sequence[tuple[str, str]]) -> str:
    return main + "".join(f"{_SEPARATOR}MSG: {name}\n{text}" for name, text in deps)


JOINT_STATE_MSGDEF = _concat(
    "std_msgs/Header header\n"
    "string[] name\n"
    "float64[] position\n"
    "float64[] velocity\n"
    "float64[] effort\n",
    [("std_msgs/Header", _HEADER_MSG), ("builtin_interfaces/Time", _TIME_MSG)],
)

IMU_MSGDEF = _concat(
    "std_msgs/Header header\n"
    "geometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\n"
    "geometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\n"
    "geometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n",
    [
        ("std_msgs/Header", _HEADER_MSG),
        ("builtin_interfaces/Time", _TIME_MSG),
        ("geometry_msgs/Quaternion", _QUATERNION_MSG),
        ("geometry_msgs/Vector3", _VECTOR3_MSG),
    ],
)

_ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
_ZERO_COV = np.zeros(9)
# ROS convention (sensor_msgs/Imu): covariance[0] = -1 says "this field has no estimate".
_NO_ORIENTATION_COV = np.array([-1.0] + [0.0] * 8)


class _CdrBuffer:
    """Append-only CDR writer; offsets are counted after the encapsulation header."""

    __slots__ = ("parts", "size")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_ENCAPSULATION_CDR_LE]
        self.size = 0

    def align(self, n: int) -> None:
        pad = (-self.size) % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.size += pad

    def raw(self, data: bytes) -> None:
        self.parts.append(data)
        self.size += len(data)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self.align(4)
        self.raw(struct.pack("<iI", sec, nanosec))
        self.raw(_string_bytes(frame_id))

    def float64_sequence(self, values: np.ndarray | None) -> None:
        self.align(4)
        if values is None or len(values) == 0:
            self.raw(b"\x00\x00\x00\x00")
            return
        self.raw(struct.pack("<I", len(values)))
        self.align(8)
        self.raw(np.ascontiguousarray(values, dtype="<f8").tobytes())

    def float64_array(self, values: np.ndarray) -> None:
        self.align(8)
        self.raw(np.ascontiguousarray(values, dtype="<f8").tobytes())

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def _string_bytes(text: str) -> bytes:
    data = text.encode() + b"\x00"
    return struct.pack("<I", len(data)) + data


@lru_cache(maxsize=64)
def _string_sequence(names: tuple[str, ...], start_offset: int) -> bytes:
    """A string[] field's bytes, cached: the 18 joint names are the same in every message.

    Padding inside depends on where the sequence starts modulo 4, hence the offset in the key.
    """
    out = bytearray(struct.pack("<I", len(names)))
    for name in names:
        out += b"\x00" * ((-(start_offset + len(out))) % 4)
        out += _string_bytes(name)
    return bytes(out)


def encode_joint_state(
    stamp_ns: int,
    names: Sequence[str],
    position: np.ndarray,
    velocity: np.ndarray | None = None,
    effort: np.ndarray | None = None,
    frame_id: str = "",
) -> bytes:
    """CDR bytes of a sensor_msgs/msg/JointState (positions [rad], velocities [rad/s], efforts
    [N*m]); None velocity/effort become empty sequences, as ROS does."""
    buf = _CdrBuffer()
    buf.header(stamp_ns, frame_id)
    buf.align(4)
    names_key = names if isinstance(names, tuple) else tuple(names)
    buf.raw(_string_sequence(names_key, buf.size % 4))
    for values in (position, velocity, effort):
        buf.float64_sequence(None if values is None else np.asarray(values, dtype=float))
    return buf.bytes()


def encode_imu(
    stamp_ns: int,
    quat_wxyz: np.ndarray | None,
    gyro: np.ndarray,
    accel: np.ndarray,
    frame_id: str = "imu",
) -> bytes:
    """CDR bytes of a sensor_msgs/msg/Imu.

    quat_wxyz: orientation, hexpipe order (w, x, y, z); ROS stores (x, y, z, w). None marks
    "no orientation" (covariance[0] = -1). gyro [rad/s]; accel [m/s^2] with gravity in it, as an
    IMU reports it (about +9.81 on z when level and still). Covariances are 0 ("unknown").
    """
    buf = _CdrBuffer()
    buf.header(stamp_ns, frame_id)
    if quat_wxyz is None:
        buf.float64_array(np.array([0.0, 0.0, 0.0, 1.0]))
        buf.float64_array(_NO_ORIENTATION_COV)
    else:
        w, x, y, z = np.asarray(quat_wxyz, dtype=float)
        buf.float64_array(np.array([x, y, z, w]))
        buf.float64_array(_ZERO_COV)
    buf.float64_array(np.asarray(gyro, dtype=float).reshape(3))
    buf.float64_array(_ZERO_COV)
    buf.float64_array(np.asarray(accel, dtype=float).reshape(3))
    buf.float64_array(_ZERO_COV)
    return buf.bytes()


class _Stamp:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class _Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, stamp: _Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class DecodedJointState:
    """What decode_joint_state returns: the attributes of a rosbags JointState message."""

    __slots__ = ("effort", "header", "name", "position", "velocity")

    def __init__(self, header: _Header, name: tuple[str, ...], position: np.ndarray,
                 velocity: np.ndarray, effort: np.ndarray) -> None:
        self.header, self.name = header, name
        self.position, self.velocity, self.effort = position, velocity, effort


class JointStateDecoder:
    """Fast CDR (little endian) JointState decoder for reading long logs.

    rosbags' generic decoder spends most of its time re-checking the 18 joint-name strings of
    every message; here a message whose name block is byte-identical to the previous one
    reuses its names. Returns None for anything but little-endian CDR (callers fall back).
    """

    def __init__(self) -> None:
        self._names_block = b""
        self._names: tuple[str, ...] = ()

    def __call__(self, data: bytes) -> DecodedJointState | None:
        if data[:2] != b"\x00\x01":
            return None
        body = memoryview(data)[4:]
        sec, nanosec, frame_len = struct.unpack_from("<iII", body, 0)
        frame_id = bytes(body[12:12 + frame_len - 1]).decode()
        pos = 12 + frame_len
        pos += (-pos) % 4
        names_start = pos
        (count,) = struct.unpack_from("<I", body, pos)
        pos += 4
        # the name block ends where the position sequence starts: find it by walking strings
        names_end = pos
        for _ in range(count):
            names_end += (-names_end) % 4
            (length,) = struct.unpack_from("<I", body, names_end)
            names_end += 4 + length
        block = bytes(body[names_start:names_end])
        if block != self._names_block:
            names, p = [], pos
            for _ in range(count):
                p += (-p) % 4
                (length,) = struct.unpack_from("<I", body, p)
                names.append(bytes(body[p + 4:p + 3 + length]).decode())
                p += 4 + length
            self._names_block, self._names = block, tuple(names)
        pos = names_end
        arrays = []
        for _ in range(3):
            pos += (-pos) % 4
            (n,) = struct.unpack_from("<I", body, pos)
            pos += 4
            if n:
                pos += (-pos) % 8
            arrays.append(np.frombuffer(body, dtype="<f8", count=n, offset=pos))
            pos += 8 * n
        return DecodedJointState(_Header(_Stamp(sec, nanosec), frame_id), self._names, *arrays)


# ---- tf2_msgs/msg/TFMessage and std_msgs/msg/String (robot model in recordings) -------------

TF_MESSAGE_TYPE = "tf2_msgs/msg/TFMessage"
STRING_TYPE = "std_msgs/msg/String"

TF_MESSAGE_MSGDEF = _concat(
    "geometry_msgs/TransformStamped[] transforms\n",
    [
        ("geometry_msgs/TransformStamped",
         "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"),
        ("std_msgs/Header", _HEADER_MSG),
        ("builtin_interfaces/Time", _TIME_MSG),
        ("geometry_msgs/Transform",
         "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"),
        ("geometry_msgs/Vector3", _VECTOR3_MSG),
        ("geometry_msgs/Quaternion", _QUATERNION_MSG),
    ],
)
STRING_MSGDEF = "string data\n"


def encode_tf_message(stamp_ns: int, transforms: Sequence[tuple]) -> bytes:
    """CDR bytes of a tf2_msgs/msg/TFMessage: `transforms` are (parent, child, xyz [m],
    quat (x, y, z, w)), all stamped `stamp_ns`."""
    buf = _CdrBuffer()
    buf.align(4)
    buf.raw(struct.pack("<I", len(transforms)))
    for parent, child, xyz, quat_xyzw in transforms:
        buf.header(stamp_ns, parent)
        buf.align(4)
        buf.raw(_string_bytes(child))
        buf.float64_array(np.asarray(xyz, dtype=float).reshape(3))
        buf.float64_array(np.asarray(quat_xyzw, dtype=float).reshape(4))
    return buf.bytes()


def encode_string(text: str) -> bytes:
    """CDR bytes of a std_msgs/msg/String."""
    buf = _CdrBuffer()
    buf.raw(_string_bytes(text))
    return buf.bytes()


class TfEncoder:
    """Fast TFMessage encoder for a fixed list of (parent, child) frames.

    The CDR layout of a TFMessage depends only on the frame names, so it is built once; each
    message then only patches the stamps and the 7 doubles of every transform in place
    (about 20x faster than encode_tf_message for the 18 joints)."""

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        buf = _CdrBuffer()
        buf.align(4)
        buf.raw(struct.pack("<I", len(frames)))
        self._stamp_at: list[int] = []
        self._values_at: list[int] = []
        for parent, child in frames:
            buf.align(4)
            self._stamp_at.append(4 + buf.size)  # + the encapsulation header
            buf.header(0, parent)
            buf.align(4)
            buf.raw(_string_bytes(child))
            buf.align(8)
            self._values_at.append(4 + buf.size)
            buf.float64_array(np.zeros(7))
        self._template = bytearray(buf.bytes())
        self.frames = list(frames)

    def encode(self, stamp_ns: int, xyz: np.ndarray, quat_xyzw: np.ndarray) -> bytes:
        out = self._template[:]
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = struct.pack("<iI", sec, nanosec)
        values = np.ascontiguousarray(np.hstack([np.asarray(xyz, dtype="<f8").reshape(-1, 3),
                                                 np.asarray(quat_xyzw, dtype="<f8")
                                                 .reshape(-1, 4)]))
        for i, (s_at, v_at) in enumerate(zip(self._stamp_at, self._values_at)):
            out[s_at:s_at + 8] = stamp
            out[v_at:v_at + 56] = values[i].tobytes()
        return bytes(out)
