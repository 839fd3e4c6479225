"""hexpipe.guards (wall-clock limits, signals) and hexpipe.atomic (outputs) on their own."""

from __future__ import annotations

import os
import signal
import time

import pytest

from hexpipe import guards
from hexpipe.atomic import atomic_output, check_output
from hexpipe.errors import HexpipeError, SafetyStop


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def test_wall_limit_stops_a_busy_loop_with_one_line():
    t0 = time.monotonic()
    with guards.command_guard(), pytest.raises(SafetyStop, match="wall-clock guard: spin"):
        guards.set_wall_limit(0.2, "spin ran past 0.2 s")
        _spin(5.0)
    assert time.monotonic() - t0 < 1.0


def test_nested_wall_limit_restores_the_outer_one_and_never_extends_it():
    with guards.command_guard():
        guards.set_wall_limit(0.5, "outer")
        with guards.wall_limit(60.0, "inner, looser"):  # the outer, tighter one stays
            with pytest.raises(SafetyStop, match="outer"):
                _spin(5.0)
    with guards.command_guard():
        guards.set_wall_limit(30.0, "outer")
        with guards.wall_limit(0.2, "inner"), pytest.raises(SafetyStop, match="inner"):
            _spin(5.0)
        _spin(0.3)  # the inner alarm is gone once its block ended


def test_sigterm_raises_interrupted_143_and_handlers_are_restored():
    before = signal.getsignal(signal.SIGTERM)
    with guards.command_guard(), pytest.raises(guards.Interrupted) as info:
        os.kill(os.getpid(), signal.SIGTERM)
        _spin(2.0)
    assert info.value.exit_code == 143
    assert signal.getsignal(signal.SIGTERM) is before


def test_physics_check_names_the_qacc_warning():
    import mujoco

    from hexpipe.robot.mjcf import load_model

    model = load_model()
    data = mujoco.MjData(model)
    guards.route_mujoco_warnings()
    mujoco.mj_step(model, data)
    guards.check_physics(model, data, "test")  # a sane model passes
    data.qvel[:] = float("nan")
    mujoco.mj_step(model, data)  # MuJoCo warns (BADQACC) and resets the state
    with pytest.raises(SafetyStop, match="went unstable"):
        guards.check_physics(model, data, "test")


def test_atomic_output_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []
    with atomic_output(target) as tmp:
        tmp.write_text("whole")
    assert target.read_text() == "whole" and [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_check_output_refuses_existing_dirs_and_file_parents(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(HexpipeError, match="already exists; pass --force"):
        check_output(tmp_path / "f", False, "--out")
    check_output(tmp_path / "f", True, "--out")
    with pytest.raises(HexpipeError, match="is a folder"):
        check_output(tmp_path, True, "--record")
    with pytest.raises(HexpipeError, match="not a folder"):
        check_output(tmp_path / "f" / "sub.mcap", False, "--out")
