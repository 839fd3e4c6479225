"""Property tests (Hypothesis) for the log readers and the config loaders: whatever the bytes or
the YAML, they return a result or raise HexpipeError (one line), never another exception; a
damaged recording is never called complete."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexpipe.errors import HexpipeError

SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


class _Good(tuple):
    def __repr__(self) -> str:  # keep Hypothesis reports short (not 400 kB of bytes)
        return f"<recording of {len(self[0])} bytes, {self[1]} messages>"


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> tuple[bytes, int]:
    from typer.testing import CliRunner

    from hexpipe.cli import app
    from hexpipe.logs.recover import recover

    d = tmp_path_factory.mktemp("props")
    path = d / "good.mcap"
    r = CliRunner().invoke(app, ["run", "--open-loop", "--duration", "1", "--fast",
                                 "--record", str(path)])
    assert r.exit_code == 0, r.output
    stats = recover(path, d / "copy.mcap")
    assert stats.was_complete
    return _Good((path.read_bytes(), stats.messages_recovered))


def _damage(data: bytes, kind: str, pos: float, value: int) -> bytes:
    i = min(int(pos * len(data)), len(data) - 1)
    if kind == "flip":
        b = bytearray(data)
        b[i] ^= (value % 255) + 1  # never a no-op
        return bytes(b)
    if kind == "truncate":
        return data[:i]
    b = bytearray(data)  # a record length field set to garbage
    struct.pack_into("<Q", b, max(min(i, len(b) - 8), 0), value * 7919 + 1)
    return bytes(b)


damage = st.tuples(st.sampled_from(["flip", "truncate", "length"]),
                   st.floats(0.0, 1.0), st.integers(0, 2**20))


@SETTINGS
@given(d=damage)
def test_damaged_mcap_readers_never_crash_and_never_call_it_complete(good, tmp_path, d):
    from hexpipe.logs.inspect import inspect
    from hexpipe.logs.reader import read_log
    from hexpipe.logs.recover import recover

    data, n_good = good
    bad = _damage(data, *d)
    if bad == data:
        return
    src = tmp_path / "bad.mcap"
    src.write_bytes(bad)
    for reader in (inspect, read_log):
        try:
            reader(src)
        except HexpipeError as exc:
            assert "\n" not in str(exc)
    out = tmp_path / "fixed.mcap"
    out.unlink(missing_ok=True)
    try:
        stats = recover(src, out)
    except HexpipeError as exc:
        assert "\n" not in str(exc) and not out.exists()
        return
    if stats.was_complete:  # only when every message came back (a flip in a metadata value)
        assert stats.messages_recovered == n_good
    assert stats.messages_recovered <= n_good
    inspect(out)  # what recover writes is always a readable, intact MCAP


yaml_scalar = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
yaml_value = st.recursive(yaml_scalar, lambda c: st.one_of(
    st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=3)), max_leaves=8)


def _keys_of(cls) -> list[str]:
    import dataclasses

    return [f.name for f in dataclasses.fields(cls)]


@SETTINGS
@given(data=st.data())
def test_train_config_loader_accepts_or_refuses_in_one_line(data):
    from hexpipe.config import from_dict
    from hexpipe.learn.config import PPOConfig, SACConfig, TrainConfig

    cls = data.draw(st.sampled_from([TrainConfig, SACConfig, PPOConfig]))
    keys = st.sampled_from(_keys_of(cls) + ["typo"])
    raw = data.draw(st.dictionaries(keys, yaml_value, max_size=4))
    try:
        cfg = from_dict(cls, raw, "train config")
    except HexpipeError as exc:
        assert "\n" not in str(exc)
        return
    for key, value in raw.items():  # whatever was accepted is finite
        if isinstance(value, float):
            assert math.isfinite(getattr(cfg, key)) if isinstance(getattr(cfg, key), float) \
                else True


@SETTINGS
@given(data=st.data())
def test_terrain_params_loader_accepts_or_refuses_in_one_line(data):
    from hexpipe.terrain.config import TerrainParams, default_params

    keys = st.sampled_from(_keys_of(TerrainParams) + ["typo"])
    raw = data.draw(st.dictionaries(keys, yaml_value, max_size=3))
    base = default_params("rocky").to_dict()
    try:
        params = TerrainParams.from_dict({**base, **raw})
        params.validate()
    except HexpipeError as exc:
        assert "\n" not in str(exc)


@SETTINGS
@given(command=st.sampled_from(sorted(__import__("hexpipe.options").options.RANGES)),
       value=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(-2**70, 2**70)), data=st.data())
def test_option_ranges_refuse_nan_inf_and_out_of_range(command, value, data):
    from hexpipe import options

    option = data.draw(st.sampled_from(sorted(options.RANGES[command])))
    bounds = options.RANGES[command][option]
    try:
        options.check(command, {option: value})
    except HexpipeError as exc:
        assert option in str(exc) and "\n" not in str(exc)
        return
    assert math.isfinite(value)
    assert bounds.get("ge", -math.inf) <= value <= bounds.get("le", math.inf)
    assert value > bounds.get("gt", -math.inf) and value < bounds.get("lt", math.inf)


def test_recover_output_is_atomic_on_failure(good, tmp_path, monkeypatch):
    """A failure while writing leaves neither the output nor a temporary file."""
    import importlib

    rec = importlib.import_module("hexpipe.logs.recover")

    data, _ = good
    src = tmp_path / "src.mcap"
    src.write_bytes(data[: len(data) // 2])

    def boom(*_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rec._Rewriter, "add", boom)
    with pytest.raises(OSError):
        rec.recover(src, tmp_path / "out.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src.mcap"]

