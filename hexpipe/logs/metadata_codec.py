"""MCAP metadata records hold str -> str maps; hexpipe stores richer values losslessly.

Strings are stored as they are (readable in Foxglove's metadata panel); any other value
(numbers, lists, nested config dicts) is JSON-encoded and its key listed under `_json_keys`, so
decoding gives back exactly what was written and a real string "1" stays a string.
"""

from __future__ import annotations

import json
from typing import Any

from hexpipe import jsonio

JSON_KEYS_FIELD = "_json_keys"


def to_jsonable(value: Any) -> Any:
    """numpy arrays and scalars -> plain Python (for json.dumps's `default`)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if hasattr(value, "item"):
        return value.item()
    if isinstance(value, (set, tuple)):
        return list(value)
    raise TypeError(f"cannot store a {type(value).__name__} in a hexpipe log: {value!r}")


def encode_metadata(values: dict[str, Any]) -> dict[str, str]:
    """A dict of any JSON-able values -> the str -> str map an MCAP metadata record holds."""
    out: dict[str, str] = {}
    json_keys: list[str] = []
    for key, value in values.items():
        if key == JSON_KEYS_FIELD:
            raise ValueError(f"metadata key {JSON_KEYS_FIELD!r} is reserved")
        if isinstance(value, str):
            out[str(key)] = value
        else:
            out[str(key)] = jsonio.dumps(value, default=to_jsonable, sort_keys=True)  # no NaN
            json_keys.append(str(key))
    if json_keys:
        out[JSON_KEYS_FIELD] = ",".join(json_keys)
    return out


def decode_metadata(record: dict[str, str]) -> dict[str, Any]:
    """Inverse of encode_metadata; a record from another writer comes back as plain strings."""
    json_keys = set(filter(None, record.get(JSON_KEYS_FIELD, "").split(",")))
    out: dict[str, Any] = {}
    for key, value in record.items():
        if key == JSON_KEYS_FIELD:
            continue
        if key in json_keys:
            try:
                out[key] = json.loads(value)
            except json.JSONDecodeError:
                out[key] = value
        else:
            out[key] = value
    return out
