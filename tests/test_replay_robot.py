"""The open-loop replay of `hexpipe compare` runs on the one simulated robot (SimRobot): the
schedule it builds from recorded commands drives the physics exactly as the robot's own
`command` + `advance` do (servo ramp, warm start, course drag), and courses replay."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hexpipe.analysis.prepare import CommandSchedule
from hexpipe.analysis.replay import control_schedule, load_replay_model
from hexpipe.control.sensor_model import SensorConfig
from hexpipe.sim.robot import STATE_SPEC, SimRobot, servo_ramp


def _state(robot) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(robot.model, STATE_SPEC))
    mujoco.mj_getState(robot.model, robot.data, out, STATE_SPEC)
    return out


def _commands(robot, n_periods: int, period: int) -> np.ndarray:
    """A tripod-ish swing around the start targets, one command per period."""
    phase = np.arange(n_periods)[:, None] * 0.6 + np.arange(18)[None, :]
    return robot.targets + 0.15 * np.sin(phase) * (np.arange(18) % 3 != 0)


@pytest.fixture(scope="module")
def course_model():
    model, _ = load_replay_model("course:low-grass,tall-grass:0.6", 3)
    return model


@pytest.mark.parametrize("scene", ["flat", "course"])
@pytest.mark.parametrize("move_time_s", [0.0, 0.02, 0.034])
def test_replay_schedule_drives_the_robot_as_its_own_commands(scene, move_time_s, course_model):
    """robot.command + robot.advance per period (the env's / sim backend's path) against the
    replay's path: control_schedule (SimRobot's servo law) + robot.run (mujoco.rollout on flat,
    the Python step loop with the drag on a course). Bit-identical, moves cut short included
    (move_time_s 0.034 > the 0.02 s period)."""
    model = load_replay_model("flat", 0)[0] if scene == "flat" else course_model
    periods, dt_s = 40, 0.02
    a = SimRobot(model, sensors=SensorConfig(bus="ideal"), policy_dt_s=dt_s)
    a.reset(None, np.random.default_rng(0))
    k = round(dt_s / a.dt_s)
    q = _commands(a, periods, k)
    a.advance(dt_s)  # one period on the start targets, then a command every period
    for cmd in q:
        a.command(cmd, move_time_s)
        a.advance(dt_s)
    end_a = _state(a)

    b = SimRobot(model, sensors=SensorConfig(bus="ideal"), policy_dt_s=dt_s)
    b.reset(None, np.random.default_rng(1))
    assert (b.drag is not None) == (scene == "course")
    step_t = np.arange((periods + 1) * k) * b.dt_s
    sched = CommandSchedule(np.arange(1, periods + 1) * dt_s, q, "commands", "/c")
    ctrl = control_schedule(step_t, b.dt_s, sched, b.targets, move_time_s)
    states, _ = b.run(ctrl)
    assert np.array_equal(states[-1], end_a)
    assert np.array_equal(_state(b), end_a)
    # The path matters: without the drag (or on another schedule) the end state moves.
    if scene == "course":
        c = SimRobot(model, sensors=SensorConfig(bus="ideal"), policy_dt_s=dt_s)
        c.reset(None, np.random.default_rng(1))
        c.drag = None
        assert not np.array_equal(c.run(ctrl)[0][-1], end_a)


def test_servo_ramp_is_the_robots_step_by_step_law():
    start, target = np.linspace(-0.3, 0.4, 18), np.linspace(0.5, -0.2, 18)
    out = np.empty((7, 18))
    servo_ramp(start, target, 5, out)
    ctrl, delta = start.copy(), (target - start) / 5
    for i in range(4):
        ctrl = ctrl + delta
        assert np.array_equal(out[i], ctrl)  # sequential sums, as SimRobot.advance adds them
    assert np.array_equal(out[4:], np.tile(target, (3, 1)))
    short = np.empty((2, 18))
    servo_ramp(start, target, 5, short)  # cut short by the next command
    assert np.array_equal(short, out[:2])
    hold = np.empty((3, 18))
    servo_ramp(start, target, 1, hold)  # move time 0: held from the first step
    assert np.array_equal(hold, np.tile(target, (3, 1)))


def test_open_loop_compare_runs_on_a_course(tmp_path):
    """Courses replay (before: refused, the replay had no drag): the stage runs and reports."""
    from hexpipe.analysis.sim_recording import record_sim_gait
    from hexpipe.stages.compare import CompareConfig, run

    log = record_sim_gait(tmp_path / "gait.mcap", duration_s=2.0)
    flat = run(CompareConfig(log=str(log), out=str(tmp_path / "flat"), terrain="flat"))
    course = run(CompareConfig(log=str(log), out=str(tmp_path / "course"),
                               terrain="course:tall-grass:2"))
    assert (tmp_path / "course" / "report.html").is_file()
    assert course["input"]["replay"]["terrain"] == "course:tall-grass:2"
    assert flat["joints"]["mean_rmse_rad"] < 1e-6  # its own physics: the log itself
    # Tall grass everywhere (3 Pa s drag): the replayed robot lags the flat recording.
    assert course["diff"]["metrics"]["mean_forward_speed"] < -0.005
