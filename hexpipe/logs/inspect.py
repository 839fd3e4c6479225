"""inspect: what a log holds (topics, types, counts, rates, duration, metadata names)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hexpipe.logs.log_files import detect_format
from hexpipe.logs.log_sources import McapSource, RosbagsSource, open_source


def _topic_times(source: McapSource | RosbagsSource, topics: list[str]) -> dict[str, list[int]]:
    """Log times per topic without decoding payloads."""
    times: dict[str, list[int]] = {t: [] for t in topics}
    if isinstance(source, McapSource):
        try:
            for _, channel, message in source._reader.iter_messages(log_time_order=False):
                times[channel.topic].append(message.log_time)
        except Exception as exc:  # noqa: BLE001 - damage the chunk check could not see
            from hexpipe.errors import DamagedData

            raise DamagedData(f"{source.path} could not be read ({type(exc).__name__}); run "
                              f"`hexpipe recover {source.path} --out FIXED.mcap`") from None
    else:
        reader = source._reader
        for connection, log_ns, _ in reader.messages(connections=reader.connections):
            times[connection.topic].append(log_ns)
    return times


def inspect(path: str | Path) -> dict[str, Any]:
    """Summary dict of a log: format, duration [s], topics (type, count, rate [Hz]), metadata."""
    path = Path(path)
    fmt = detect_format(path)
    source = open_source(path, fmt)
    try:
        integrity = getattr(source, "integrity", None)  # MCAP: every chunk's CRC checked
        times = _topic_times(source, list(source.topics))
        metadata = source.metadata()
        topic_rows = []
        for topic, info in sorted(source.topics.items()):
            t = np.array(times.get(topic, []), dtype=np.int64)
            span_s = float(t.max() - t.min()) * 1e-9 if len(t) else 0.0
            topic_rows.append({
                "topic": topic, "type": info.msgtype, "count": len(t),
                "rate_hz": (len(t) - 1) / span_s if span_s > 0 else None,
                "start_s": float(t.min()) * 1e-9 if len(t) else None, "duration_s": span_s})
    finally:
        source.close()
    starts = [r["start_s"] for r in topic_rows if r["start_s"] is not None]
    ends = [r["start_s"] + r["duration_s"] for r in topic_rows if r["start_s"] is not None]
    return {
        "path": str(path), "format": fmt,
        "size_bytes": sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir()
        else path.stat().st_size,
        "message_count": sum(r["count"] for r in topic_rows),
        "start_s": min(starts) if starts else None,
        "duration_s": max(ends) - min(starts) if starts else 0.0,
        "topics": topic_rows, "metadata": sorted(metadata),
        "integrity": integrity.to_dict() if integrity is not None else None,
    }


def print_inspect(summary: dict[str, Any]) -> None:
    """Render an inspect() summary as a rich table on stdout."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{summary['path']} ({summary['format']}, "
                        f"{summary['duration_s']:.2f} s, {summary['message_count']} messages)")
    for column, justify in (("topic", "left"), ("type", "left"), ("count", "right"),
                            ("rate [Hz]", "right"), ("duration [s]", "right")):
        table.add_column(column, justify=justify)
    for row in summary["topics"]:
        rate = f"{row['rate_hz']:.1f}" if row["rate_hz"] is not None else "-"
        table.add_row(row["topic"], row["type"], str(row["count"]), rate,
                      f"{row['duration_s']:.2f}")
    console = Console()
    console.print(table)
    console.print("metadata: " + (", ".join(summary["metadata"]) or "none"))
    if summary.get("integrity"):
        console.print(f"integrity: {summary['integrity']['chunks']} chunks, CRCs checked, "
                      "none corrupt")
