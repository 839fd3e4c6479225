"""Typed configs <-> plain dicts / YAML. One place for defaults.

Configs are dataclasses. `to_dict` turns one into plain data (for YAML, metadata, recordings);
`from_dict` builds one back and checks it on the way in: unknown keys, wrong types (a string where
a number goes, a 2-element list where 18 go), NaN/inf, values outside a field's documented range
(`bounded(...)`) and values outside a `Literal[...]` are each refused with one line that names the
key, the value and what is allowed. A typo in a YAML file is an error, never silent behaviour.

Ranges live on the field:  `episode_s: float = bounded(20.0, gt=0, le=3600)  # [s]`.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

from hexpipe.compat import type_hints
from hexpipe.errors import HexpipeError

T = TypeVar("T")


def to_dict(obj: Any) -> Any:
    """Dataclasses (nested), tuples and numpy values -> plain YAML-safe data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return obj.tolist()
    return obj


def bounded(default: Any = dataclasses.MISSING, *, ge: float | None = None,
            gt: float | None = None, le: float | None = None, lt: float | None = None,
            default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field whose value (or each element, for tuples) must lie in a range."""
    bounds = {k: v for k, v in (("ge", ge), ("gt", gt), ("le", le), ("lt", lt)) if v is not None}
    kwargs: dict[str, Any] = {"metadata": {"bounds": bounds}}
    if default_factory is not dataclasses.MISSING:
        kwargs["default_factory"] = default_factory
    else:
        kwargs["default"] = default
    return dataclasses.field(**kwargs)


def describe_bounds(bounds: dict) -> str:
    """{'gt': 0, 'le': 5} -> '> 0 and <= 5'."""
    ops = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}
    return " and ".join(f"{ops[k]} {v}" if isinstance(v, int) else f"{ops[k]} {v:g}"
                        for k, v in bounds.items())


def check_bounds(value: float, bounds: dict, where: str) -> None:
    """Raise HexpipeError unless `value` is finite and inside `bounds` (see `bounded`)."""
    if not math.isfinite(value):
        raise HexpipeError(f"{where} = {value!r} is not a finite number; give a finite value"
                           + (f" {describe_bounds(bounds)}" if bounds else ""))
    ok = ((bounds.get("ge") is None or value >= bounds["ge"])
          and (bounds.get("gt") is None or value > bounds["gt"])
          and (bounds.get("le") is None or value <= bounds["le"])
          and (bounds.get("lt") is None or value < bounds["lt"]))
    if not ok:
        raise HexpipeError(f"{where} = {value!r} is out of range; allowed: {describe_bounds(bounds)}")


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp)).replace("typing.", "")


def _bad(where: str, value: Any, expected: str) -> HexpipeError:
    return HexpipeError(f"{where} = {value!r} is not valid; expected {expected}")


def _coerce(tp: Any, value: Any, where: str) -> Any:
    """Check `value` against type hint `tp` (recursively) and convert YAML data to it."""
    origin = typing.get_origin(tp)
    if tp is Any or tp is object:
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise _bad(where, value, f"a mapping of {_type_name(tp)} keys")
        return from_dict(tp, value, where)
    if origin in (typing.Union, getattr(types, "UnionType", typing.Union)):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            if type(None) in typing.get_args(tp):
                return None
            raise _bad(where, value, "a value (null is not allowed)")
        errors = []
        for arg in args:
            try:
                return _coerce(arg, value, where)
            except HexpipeError as exc:
                errors.append(exc)
        if len(errors) == 1:
            raise errors[0]
        raise _bad(where, value, " or ".join(_type_name(a) for a in args))
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed or isinstance(value, bool) != any(isinstance(a, bool) for a in allowed):
            raise HexpipeError(f"{where} = {value!r} is not allowed; use one of "
                               f"{', '.join(repr(a) for a in allowed)}")
        return value
    if origin is tuple or tp is tuple:
        if not isinstance(value, (list, tuple)):
            raise _bad(where, value, "a list")
        args = typing.get_args(tp)
        if not args:
            return tuple(value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _bad(where, value, f"a list of {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is list or tp is list:
        if not isinstance(value, (list, tuple)):
            raise _bad(where, value, "a list")
        args = typing.get_args(tp)
        return [_coerce(args[0], v, f"{where}[{i}]") if args else v for i, v in enumerate(value)]
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            raise _bad(where, value, "a mapping")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise _bad(where, value, "true or false")
        return value
    if tp is int:
        if isinstance(value, bool):
            raise _bad(where, value, "an integer")
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            return int(value)
        if not isinstance(value, int) and not (hasattr(value, "dtype") and value.dtype.kind in "iu"):
            raise _bad(where, value, "an integer")
        return int(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) and not (
                hasattr(value, "dtype") and value.dtype.kind in "iuf"):
            raise _bad(where, value, "a number")
        value = float(value)
        if not math.isfinite(value):
            raise HexpipeError(f"{where} = {value!r} is not a finite number; give a finite value")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise _bad(where, value, "a string")
        return value
    return value


def _check_field_bounds(value: Any, bounds: dict, where: str) -> None:
    if not bounds or value is None:
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_field_bounds(v, bounds, f"{where}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        check_bounds(float(value), bounds, where)


def from_dict(cls: type[T], data: dict | None, where: str = "config") -> T:
    """Build dataclass `cls` from a dict, recursively, checking keys, types and ranges.

    Any problem raises HexpipeError with one line naming the key, the value and what is allowed.
    """
    if data is not None and not isinstance(data, dict):
        raise _bad(where, data, f"a mapping of {_type_name(cls)} keys")
    data = dict(data or {})
    hints = type_hints(cls)  # typing.get_type_hints, also on the robot's Python 3.8
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise HexpipeError(f"unknown key(s) {unknown} in {where}; valid keys: {sorted(fields)}")
    kwargs = {}
    for key, value in data.items():
        value = _coerce(hints[key], value, f"{where}.{key}")
        _check_field_bounds(value, fields[key].metadata.get("bounds", {}), f"{where}.{key}")
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except HexpipeError as exc:
        raise HexpipeError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise HexpipeError(f"{where} is not valid: {exc}") from None


def validate(obj: Any, where: str = "config") -> Any:
    """Check an already-built dataclass (e.g. from CLI options) the way `from_dict` would."""
    return from_dict(type(obj), {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)
                                 if f.init}, where)


def merge(base: dict, override: dict) -> dict:
    """Recursive dict merge (override wins)."""
    out = dict(base)
    for key, value in (override or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def load_yaml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise HexpipeError(f"config file '{path}' does not exist; pass an existing YAML file")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise HexpipeError(f"'{path}' is not valid YAML ({exc.__class__.__name__}); fix it") from None
    if not isinstance(data, dict):
        raise HexpipeError(f"'{path}' must hold a mapping at the top level")
    return data


def dump_yaml(data: Any, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(to_dict(data), sort_keys=False))
    return path
