"""Strict JSON for every file and record hexpipe writes: no NaN / Infinity (RFC 8259).

Python's json writes a bare `NaN`, which strict parsers (JavaScript, jq, Foxglove, Go, serde)
reject. Here non-finite floats become null, numpy values become plain Python, and the encoder
runs with allow_nan=False so nothing non-standard can slip through.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(obj: Any) -> Any:
    """A copy with NaN/inf -> None and numpy arrays/scalars, tuples, sets -> plain Python."""
    if isinstance(obj, dict):
        return {(k if isinstance(k, str) else str(k)): finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [finite(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if hasattr(obj, "tolist"):  # numpy array or scalar
        return finite(obj.tolist())
    if hasattr(obj, "item"):
        return finite(obj.item())
    return obj


def dumps(obj: Any, default: Any = None, **kwargs: Any) -> str:
    """json.dumps, strict: non-finite floats are written as null."""
    kwargs["allow_nan"] = False
    try:
        return json.dumps(obj, default=default, **kwargs)
    except (ValueError, TypeError):
        return json.dumps(finite(obj), default=default, **kwargs)


def dump(obj: Any, fp, default: Any = None, **kwargs: Any) -> None:
    """json.dump, strict (see dumps)."""
    fp.write(dumps(obj, default=default, **kwargs))
