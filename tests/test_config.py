"""hexpipe.config: typed, range-checked configs refuse bad values with one line naming the key."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from hexpipe.config import bounded, from_dict, validate
from hexpipe.errors import HexpipeError


@dataclass(frozen=True)
class Inner:
    gain: float = bounded(1.0, gt=0.0, le=10.0)


@dataclass(frozen=True)
class Outer:
    mode: Literal["ideal", "lx115200"] = "ideal"
    episode_s: float = bounded(20.0, gt=0.0, le=3600.0)
    steps: int = bounded(10, ge=1)
    scale: tuple[float, ...] = bounded((1.0,) * 3, gt=0.0)
    pair: tuple[float, float] = (0.5, 1.0)
    flag: bool = True
    inner: Inner = field(default_factory=Inner)


def test_valid_values_are_converted() -> None:
    cfg = from_dict(Outer, {"episode_s": 5, "steps": 3.0, "scale": [1, 2, 3], "pair": [0.1, 0.2],
                            "inner": {"gain": 2}})
    assert cfg.episode_s == 5.0 and isinstance(cfg.steps, int) and cfg.scale == (1.0, 2.0, 3.0)
    assert cfg.inner.gain == 2.0
    assert validate(cfg) == cfg


@pytest.mark.parametrize(("data", "names"), [
    ({"mode": "estimate"}, ["mode", "estimate", "lx115200"]),
    ({"episode_s": "abc"}, ["episode_s", "abc", "number"]),
    ({"episode_s": float("nan")}, ["episode_s", "finite"]),
    ({"episode_s": float("inf")}, ["episode_s", "finite"]),
    ({"episode_s": -3}, ["episode_s", "-3", "> 0"]),
    ({"steps": 2.5}, ["steps", "integer"]),
    ({"steps": True}, ["steps", "integer"]),
    ({"scale": [1.0, -2.0]}, ["scale[1]", "> 0"]),
    ({"pair": [0.1]}, ["pair", "2 values"]),
    ({"flag": "yes"}, ["flag", "true or false"]),
    ({"inner": {"gain": 0}}, ["inner.gain", "> 0"]),
    ({"inner": 3}, ["inner", "mapping"]),
    ({"typo": 1}, ["typo", "valid keys"]),
])
def test_bad_values_are_refused_with_one_line(data: dict, names: list[str]) -> None:
    with pytest.raises(HexpipeError) as info:
        from_dict(Outer, data, "cfg")
    message = str(info.value)
    assert "\n" not in message
    for name in names:
        assert name in message, message
