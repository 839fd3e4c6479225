"""MCAP integrity: check every chunk's CRC (and that it decompresses) before a log is trusted.

A complete, indexed MCAP can still hold a damaged chunk (a flipped bit on an SD card): the
mcap reader does not check chunk CRCs, so such a file used to be reported as fine with fewer
messages, analysed in full, or end in a ZstdError traceback. `check_mcap` walks the chunk
index (which reaches every chunk even when a chunk's own length field is damaged), verifies
each chunk and says which are bad and what log time they held; `require_intact` turns that
into one line and exit 4 (`DamagedData`), pointing at `hexpipe recover`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

from hexpipe.errors import DamagedData

MCAP_MAGIC = b"\x89MCAP0\r\n"
_PREFIX = struct.Struct("<BQ")
_CHUNK_OPCODE = 0x06


@dataclass
class CorruptChunk:
    offset: int
    start_ns: int
    end_ns: int
    reason: str


@dataclass
class IntegrityReport:
    path: str
    chunks: int = 0
    corrupt: list[CorruptChunk] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.corrupt

    @property
    def lost_s(self) -> float:
        return sum(max(c.end_ns - c.start_ns, 0) for c in self.corrupt) * 1e-9

    def sentence(self) -> str:
        reasons = sorted({c.reason for c in self.corrupt})
        t0 = min(c.start_ns for c in self.corrupt) * 1e-9
        t1 = max(c.end_ns for c in self.corrupt) * 1e-9
        return (f"{self.path}: {len(self.corrupt)} of {self.chunks} chunks are corrupt "
                f"({', '.join(reasons)}), losing {self.lost_s:.2f} s of log time "
                f"(log time {t0:.3f} .. {t1:.3f} s)")

    def to_dict(self) -> dict[str, Any]:
        return {"chunks": self.chunks, "corrupt_chunks": len(self.corrupt),
                "lost_s": self.lost_s,
                "corrupt": [c.__dict__ for c in self.corrupt]}


def read_chunk_at(data: bytes | memoryview, offset: int, length: int):
    """Parse the chunk record at `offset` whose whole record is `length` bytes (from the
    index): the record's own length field is not trusted."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    if offset < 0 or offset + _PREFIX.size > len(data) or data[offset] != _CHUNK_OPCODE:
        raise ValueError("no chunk record at its indexed offset")
    body = bytes(data[offset + _PREFIX.size:offset + length])
    return Chunk.read(ReadDataStream(BytesIO(body)))


def chunk_records(chunk) -> list:
    """The records of a chunk, CRC checked; raises ValueError naming the problem."""
    from mcap.stream_reader import breakup_chunk

    try:
        return breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # noqa: BLE001 - any failure here means a damaged chunk
        name = type(exc).__name__
        if "crc" in name.lower() or "crc" in str(exc).lower():
            raise ValueError("CRC mismatch") from None
        raise ValueError(f"does not decompress ({name})") from None


_FOOTER = struct.Struct("<QQI")  # summary_start, summary_offset_start, summary_crc


def summary_crc_ok(data: bytes) -> bool:
    """Whether the footer's summary CRC (when the writer set one) matches the summary bytes."""
    import zlib

    fp = len(data) - len(MCAP_MAGIC) - _PREFIX.size - _FOOTER.size
    if fp < len(MCAP_MAGIC) or data[fp] != 0x02:
        return False
    summary_start, _, crc = _FOOTER.unpack_from(data, fp + _PREFIX.size)
    if crc == 0 or summary_start == 0:
        return True
    if summary_start > fp:
        return False
    return zlib.crc32(data[summary_start:fp + _PREFIX.size + 16]) == crc


def read_summary(data: bytes):
    """The MCAP summary (footer -> summary section) of `data`, or None if absent / damaged
    (its CRC does not match)."""
    from mcap.reader import make_reader

    if len(data) < 2 * len(MCAP_MAGIC) or not data.endswith(MCAP_MAGIC):
        return None
    if not summary_crc_ok(data):
        return None
    try:
        return make_reader(BytesIO(data)).get_summary()
    except Exception:  # noqa: BLE001 - a damaged summary is just "no summary"
        return None


def check_mcap(path: str | Path, summary=None, data: bytes | None = None) -> IntegrityReport:
    """Verify every indexed chunk of a complete MCAP (CRC, decompression, framing)."""
    path = Path(path)
    if data is None:
        data = path.read_bytes()
    if summary is None:
        summary = read_summary(data)
    report = IntegrityReport(str(path))
    if summary is None:
        return report
    for ci in summary.chunk_indexes:
        report.chunks += 1
        try:
            chunk = read_chunk_at(data, ci.chunk_start_offset, ci.chunk_length)
            chunk_records(chunk)
        except Exception as exc:  # noqa: BLE001 - see chunk_records
            reason = str(exc) if isinstance(exc, ValueError) else type(exc).__name__
            report.corrupt.append(CorruptChunk(ci.chunk_start_offset, ci.message_start_time,
                                               ci.message_end_time, reason))
    return report


def require_intact(path: str | Path, summary=None) -> IntegrityReport:
    """Raise DamagedData (one line, exit 4) if any chunk of the MCAP is damaged."""
    data = Path(path).read_bytes()
    if not summary_crc_ok(data):
        raise DamagedData(f"{path}: its summary (the index at the end) fails its CRC; run "
                          f"`hexpipe recover {path} --out FIXED.mcap` and use that")
    report = check_mcap(path, summary, data)
    if not report.ok:
        raise DamagedData(f"{report.sentence()}; run `hexpipe recover {path} --out "
                          "FIXED.mcap` to keep the good chunks, and use that")
    return report
