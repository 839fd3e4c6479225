"""The mixed-terrain course (issue 14): builder, per-body drag, env labels, eval on a course."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from hexpipe.cli import app
from hexpipe.errors import HexpipeError
from hexpipe.terrain.course import (
    build_course,
    course_from_model,
    layout,
    make_course_config,
    parse_course_spec,
)
from hexpipe.terrain.height import load_height_map

SMALL = dict(sequence="low-grass,rocky,tall-grass", segment_m=1.0, width_m=2.0)


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def small_course(tmp_path_factory):
    out = tmp_path_factory.mktemp("course") / "c"
    cfg = make_course_config(**SMALL, seed=7)
    scene = build_course(cfg, out)
    return cfg, out, mujoco.MjModel.from_xml_path(str(scene))


# ---- builder ----------------------------------------------------------------------------------
def test_course_yaml_says_where_each_segment_is(small_course):
    cfg, out, model = small_course
    meta = yaml.safe_load((out / "terrain.yaml").read_text())
    assert meta["terrain"] == "course" and meta["seed"] == 7
    assert meta["course"]["sequence"] == ["low-grass", "rocky", "tall-grass"]
    assert meta["course"]["segment_m"] == 1.0 and meta["course"]["seed"] == 7
    segs = meta["segments"]
    assert [s["label"] for s in segs] == ["low-grass", "rocky", "tall-grass"]
    assert [(s["begin_m"], s["end_m"]) for s in segs] == [(-1.5, 1.0), (1.0, 2.0), (2.0, 4.0)]
    assert meta["boundaries_m"] == [1.0, 2.0]
    assert [s["drag_pa_s"] for s in segs] == [0.3, 0.0, 3.0]
    assert len({s["seed"] for s in segs}) == 3  # each segment its own draw
    for name in ("scene.xml", "robot.xml", "heightfield.png", "heightfield_0.bin",
                 "heightfield_2.bin", "stalks.stl"):
        assert (out / name).is_file(), name
    # The compiled model carries the same layout (no files needed at run time) ...
    lay = course_from_model(model)
    assert lay.labels == ("low-grass", "rocky", "tall-grass")
    assert lay.begin_m == (-1.5, 1.0, 2.0) and lay.end_m == (1.0, 2.0, 4.0)
    assert lay.transition_m == 0.5
    assert model.opt.viscosity == 0.0  # no global medium on a course
    # ... and one heightfield geom per segment with its terrain's contact.
    for k, (friction, timeconst) in enumerate([(0.9, 0.03), (0.8, 0.01), (0.8, 0.03)]):
        g = model.geom(f"terrain_{k}")
        assert g.friction[0] == pytest.approx(friction)
        assert g.solref[0] == pytest.approx(timeconst)


def test_course_heights_match_mujoco_and_pad_is_flat(small_course):
    _, out, model = small_course
    hm = load_height_map(out)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    geomid = np.zeros(1, np.int32)
    groups = np.zeros(6, np.uint8)
    groups[0] = 1  # terrain geoms only (robot collision geoms are group 3)
    for _ in range(200):
        x, y = rng.uniform(-1.4, 3.9), rng.uniform(-0.9, 0.9)
        dist = mujoco.mj_ray(model, data, np.array([x, y, 1.0]), np.array([0, 0, -1.0]),
                             groups, 1, -1, geomid)
        assert abs((1.0 - dist) - hm.height_at(x, y)) < 1e-6, (x, y)
    assert abs(hm.height_at(0.0, 0.0)) < 1e-6 and abs(hm.height_at(0.3, -0.2)) < 1e-6
    # Continuous across each boundary (the pieces share their edge column).
    for b in (1.0, 2.0):
        ys = np.linspace(-0.9, 0.9, 19)
        gap = np.abs(hm.height_at(b - 1e-3, ys) - hm.height_at(b + 1e-3, ys)).max()
        assert gap < 0.01


def test_course_is_deterministic_and_seeded(tmp_path):
    for out, seed in (("a", 3), ("b", 3), ("c", 4)):
        build_course(make_course_config(**SMALL, seed=seed), tmp_path / out)
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    assert _digest(tmp_path / "a")["heightfield.png"] != _digest(tmp_path / "c")[
        "heightfield.png"]


def test_committed_course_is_up_to_date(tmp_path):
    committed = Path(__file__).resolve().parents[1] / "data" / "terrains" / "course"
    build_course(make_course_config(), tmp_path / "course")
    fresh = {k: v for k, v in _digest(tmp_path / "course").items() if k != "terrain.yaml"}
    stored = {k: v for k, v in _digest(committed).items()
              if k not in ("terrain.yaml", "preview.png", "render.png")}
    assert fresh == stored, "run `hexpipe build-terrain course`"


def test_cli_builds_a_course_with_preview(tmp_path):
    r = CliRunner().invoke(app, ["build-terrain", "course", "--sequence", "rocky,terrain3",
                                 "--segment-m", "1", "--seed", "2", "--out", str(tmp_path / "c")])
    assert r.exit_code == 0, r.output
    assert "segment 1: tall-grass" in r.output
    meta = yaml.safe_load((tmp_path / "c" / "terrain.yaml").read_text())
    assert meta["preview"] == "course-map" and meta["boundaries_m"] == [1.0]
    assert (tmp_path / "c" / "preview.png").stat().st_size > 10_000


@pytest.mark.parametrize("args, needle", [
    (["--sequence", "rocky,moon"], "unknown terrain 'moon'"),
    (["--sequence", "rocky,,flat"], "empty entry"),
    (["--sequence", ""], "empty"),
    (["--sequence", "rocky,course"], "cannot contain a course"),
    (["--segment-m", "0.2"], "--segment-m = 0.2 is out of range"),
    (["--segment-m", "nan"], "--segment-m"),
    (["--segment-m", "2", "--transition-m", "3"], "longer than a segment"),
    (["--size", "8x4"], "--size is not for a course"),
])
def test_cli_bad_course_input_is_one_line(tmp_path, args, needle):
    out = tmp_path / "c"
    r = CliRunner().invoke(app, ["build-terrain", "course", *args, "--out", str(out)])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.output
    assert not out.exists()


def test_course_options_refused_for_a_single_terrain(tmp_path):
    r = CliRunner().invoke(app, ["build-terrain", "rocky", "--segment-m", "2", "--out",
                                 str(tmp_path / "r")])
    assert r.exit_code == 2 and "for `build-terrain course`" in r.output


def test_course_spec_parsing():
    cfg = parse_course_spec("course:rocky,terrain1:2", seed=5)
    assert cfg.sequence == ("rocky", "low-grass") and cfg.segment_m == 2.0 and cfg.seed == 5
    assert parse_course_spec("course").sequence == ("low-grass", "rocky", "tall-grass")
    for bad in ("course:rocky:x", "course:a:b:c", "course:moon"):
        with pytest.raises(HexpipeError):
            parse_course_spec(bad)


# ---- drag ---------------------------------------------------------------------------------------
def _fluid_reference(model, data, mu: float) -> np.ndarray:
    """MuJoCo's own viscous forces at this state with a global viscosity mu."""
    saved = model.opt.viscosity
    model.opt.viscosity = mu
    mujoco.mj_forward(model, data)
    ref = data.qfrc_fluid.copy()
    model.opt.viscosity = saved
    mujoco.mj_forward(model, data)
    return ref


def _generalized(model, data, forces) -> np.ndarray:
    q = np.zeros(model.nv)
    for b in range(1, model.nbody):
        mujoco.mj_applyFT(model, data, forces[b - 1, 0:3].copy(), forces[b - 1, 3:6].copy(),
                          data.xipos[b].copy(), b, q)
    return q


def _moving_robot_at(model, x: float, seed: int = 0):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[0] = x
    data.qvel[:] = np.random.default_rng(seed).normal(0.0, 1.0, model.nv)
    mujoco.mj_forward(model, data)
    return data


def test_drag_acts_only_inside_its_segment(tmp_path):
    from hexpipe.sim.drag import DragField

    cfg = make_course_config("rocky,tall-grass", 2.0, transition_m=0.0, width_m=2.0)
    model = mujoco.MjModel.from_xml_path(str(build_course(cfg, tmp_path / "c")))
    field = DragField.from_model(model)
    field.bind(model)
    # The whole robot on rocks: not one body feels a force.
    data = _moving_robot_at(model, 1.0)
    assert np.all(field.forces(data) == 0.0)
    # The whole robot in the tall grass: MuJoCo's viscous model at 3 Pa*s, to rounding.
    data = _moving_robot_at(model, 3.0)
    ours = _generalized(model, data, field.forces(data))
    ref = _fluid_reference(model, data, 3.0)
    assert np.abs(ref).max() > 0.1
    assert np.allclose(ours, ref, rtol=1e-9, atol=1e-12)
    # Straddling the boundary (torso centre on it): bodies behind it feel none, ahead all.
    data = _moving_robot_at(model, 2.0 + 1e-4)
    forces = field.forces(data)
    behind = data.xipos[1:, 0] < 2.0
    assert behind.any() and (~behind).any()
    assert np.all(forces[behind] == 0.0)
    assert np.all(np.abs(forces[~behind & (model.body_mass[1:] > 0)]).sum(axis=1) > 0)


def test_drag_ramps_over_the_transition():
    lay = layout(make_course_config("rocky,tall-grass", 2.0, transition_m=0.5))
    assert lay.drag_at(1.74) == 0.0 and lay.drag_at(2.26) == 3.0
    assert lay.drag_at(2.0) == pytest.approx(1.5)
    assert lay.label_at(1.999) == "rocky" and lay.label_at(2.0) == "tall-grass"


def test_drag_field_equals_mujoco_viscosity_step_for_step(tmp_path):
    """With the explicit integrator (where MuJoCo's own viscosity is explicit too) a uniform
    field and `option viscosity` give the same motion to rounding: same force, same state."""
    from hexpipe.sim.drag import DragField
    from hexpipe.terrain import build

    model = mujoco.MjModel.from_xml_path(str(build("tall-grass", seed=0, out_dir=tmp_path / "t")))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    mu = float(model.opt.viscosity)
    field = DragField(np.array([0.0]), np.array([mu]))
    field.bind(model)
    final = {}
    for mode in ("viscosity", "field", "none"):
        model.opt.viscosity = mu if mode == "viscosity" else 0.0
        data = _moving_robot_at(model, 0.0)
        for _ in range(20):
            field.step(model, data) if mode == "field" else mujoco.mj_step(model, data)
        assert np.all(data.xfrc_applied == 0.0)  # the drag is taken out after each step
        final[mode] = data.qvel.copy()
    assert np.abs(final["field"] - final["viscosity"]).max() < 1e-9
    assert np.abs(final["none"] - final["viscosity"]).max() > 1e-2


def test_simrobot_drag_tracks_viscosity(tmp_path):
    """One tall-grass scene three ways through SimRobot (implicit integrator): MuJoCo's
    viscosity, the per-body field at the same drag, and no drag. Over 0.4 s of swinging legs
    the torso under the field stays within a quarter of the no-drag gap of the viscosity path
    (measured: a tenth; the rest is implicit vs explicit damping of the lightest links)."""
    from hexpipe.control.sensor_model import SensorConfig
    from hexpipe.sim.drag import DragField
    from hexpipe.sim.robot import SimRobot
    from hexpipe.terrain import build

    scene = build("tall-grass", seed=0, out_dir=tmp_path / "tg")
    paths = {}
    for mode in ("viscosity", "field", "none"):
        model = mujoco.MjModel.from_xml_path(str(scene))
        mu = model.opt.viscosity
        robot = SimRobot(model, sensors=SensorConfig(bus="ideal"))
        if mode != "viscosity":
            model.opt.viscosity = 0.0
        if mode == "field":
            robot.drag = DragField(np.array([0.0]), np.array([mu]))
        robot.reset(None, np.random.default_rng(0))
        home = model.key_ctrl[0].copy()
        xs = []
        for k in range(20):  # hips sweeping: the legs swing through the grass
            targets = home.copy()
            targets[0::3] += 0.3 * np.sin(2 * np.pi * k / 25)
            robot.command(targets, 0.02)
            robot.advance(0.02)
            xs.append(robot.data.xipos[1].copy())
        paths[mode] = np.array(xs)
    gap_field = np.abs(paths["field"] - paths["viscosity"]).max()
    gap_none = np.abs(paths["none"] - paths["viscosity"]).max()
    assert gap_field < 0.25 * gap_none, (gap_field, gap_none)


# ---- env --------------------------------------------------------------------------------------
def test_env_reports_the_segment_label_at_known_x():
    from hexpipe.sim.env import HexapodCPGEnv

    env = HexapodCPGEnv(terrain="course:flat,rocky,tall-grass:1", episode_s=1.0)
    try:
        _, info = env.reset(seed=0)
        assert info["terrain_label"] == "flat" and info["segment"] == 0
        robot = env.unwrapped.robot
        for x, label, seg in [(-1.0, "flat", 0), (0.99, "flat", 0), (1.0, "rocky", 1),
                              (1.5, "rocky", 1), (2.0, "tall-grass", 2), (3.9, "tall-grass", 2),
                              (9.0, "tall-grass", 2)]:
            robot.data.qpos[0] = x
            assert robot.terrain_label() == label and robot.segment() == seg, x
        robot.data.qpos[0] = 1.5  # teleport onto the rocks: the next step says so
        robot.data.qpos[2] += 0.1
        mujoco.mj_forward(robot.model, robot.data)
        _, _, _, _, info = env.step(np.zeros(2))
        assert info["terrain_label"] == "rocky" and info["segment"] == 1
        assert robot.truth_summary()["terrain_label"] == "rocky"
    finally:
        env.close()


def test_env_on_a_single_terrain_reports_its_name():
    from hexpipe.sim.env import HexapodCPGEnv

    env = HexapodCPGEnv(terrain="terrain2", episode_s=1.0)
    try:
        _, info = env.reset(seed=0)
        _, _, _, _, info = env.step(np.zeros(2))
        assert info["terrain_label"] == "rocky" and info["segment"] is None
        assert env.unwrapped.robot.drag is None  # single terrains keep MuJoCo's medium
    finally:
        env.close()


# ---- eval on a course -----------------------------------------------------------------------
def _synthetic_episode(layout_, x, dt=0.02, fell=False, active=None):
    from hexpipe.analysis.course import CourseEpisode
    from hexpipe.analysis.trajectory import Trajectory

    n = len(x)
    pos = np.zeros((n, 3))
    pos[:, 0] = x
    quat = np.tile([1.0, 0, 0, 0], (n, 1))
    traj = Trajectory(t_s=np.arange(n) * dt, quat_wxyz=quat, ang_vel_body_radps=np.zeros((n, 3)),
                      pos_world_m=pos, reward=np.ones(n), fell=fell)
    segs = np.array([layout_.segment_at(v) for v in x])
    return CourseEpisode(traj=traj, labels=[layout_.labels[s] for s in segs], segments=segs,
                         active=active or ["p"] * n)


def test_segment_metrics_and_crossings_on_a_known_path():
    from hexpipe.analysis.course import boundary_crossings, segment_metrics

    lay = layout(make_course_config("low-grass,rocky,tall-grass", 1.0))
    x = np.arange(0, 1251) * 0.002  # 0.1 m/s at 50 Hz: 2.5 m in 25 s
    active = ["a"] * 600 + ["b"] * 651
    ep = _synthetic_episode(lay, x, fell=True, active=active)
    cross = boundary_crossings(ep, lay)
    assert [c["t_s"] for c in cross] == pytest.approx([10.0, 20.0])
    segs = segment_metrics(ep, lay)
    assert [s["mean_forward_speed"] for s in segs] == pytest.approx([0.1, 0.1, 0.1])
    # a step counts where it ends: the one that reaches x = 1.0 is rocky's
    assert [s["time_s"] for s in segs] == pytest.approx([9.98, 10.0, 5.02])
    assert [s["reward"] for s in segs] == pytest.approx([499, 500, 251])
    assert [s["falls"] for s in segs] == [0, 0, 1]
    assert segs[0]["active_share"] == {"a": 1.0}
    assert set(segs[1]["active_share"]) == {"a", "b"}
    never = boundary_crossings(_synthetic_episode(lay, np.linspace(0, 0.5, 50)), lay)
    assert [c["t_s"] for c in never] == [None, None]


def test_eval_open_loop_on_a_course(tmp_path):
    from hexpipe.stages import eval as stage

    out = tmp_path / "ev"
    m = stage.run("course:low-grass,rocky,tall-grass:0.5", None, True, episodes=1, seed=0,
                  out=out, episode_s=2.0, progress=False)
    assert m["terrain"].startswith("course") and m["episodes"] == 1
    assert [s["label"] for s in m["per_segment"]] == ["low-grass", "rocky", "tall-grass"]
    assert m["per_segment"][0]["reached"] == 1 and m["per_segment"][0]["time_s"] > 1.5
    assert [c["x_m"] for c in m["boundary_crossings"]] == [0.5, 1.0]
    assert m["course"]["boundaries_m"] == [0.5, 1.0]
    ep = m["per_episode"][0]
    assert ep["active_share"] == {"open-loop": 1.0} and len(ep["segments"]) == 3
    stored = json.loads((out / "metrics.json").read_text())
    assert stored["per_segment"] == json.loads(json.dumps(m["per_segment"]))
    for png in ("path.png", "speed.png", "stability.png"):
        assert (out / png).stat().st_size > 10_000
    assert not (out / "path_active.png").exists()  # one policy only


@pytest.mark.slow
def test_eval_policy_on_a_course_crosses_boundaries(tmp_path):
    from hexpipe.stages import eval as stage

    root = Path(__file__).resolve().parents[1]
    m = stage.run("course:low-grass,rocky,tall-grass:0.5", root / "models" / "rocky", False,
                  episodes=1, out=tmp_path / "ev", episode_s=20.0, progress=False)
    assert m["boundary_crossings"][0]["crossed"] == 1
    assert m["per_episode"][0]["active_share"] == {"rocky": 1.0}


def test_eval_course_bad_input_is_one_line(tmp_path):
    r = CliRunner().invoke(app, ["eval", "--terrain", "course:rocky,moon", "--open-loop",
                                 "--out", str(tmp_path / "e")])
    assert r.exit_code == 2 and "unknown terrain 'moon'" in r.output
    r = CliRunner().invoke(app, ["eval", "--terrain", str(tmp_path / "none.xml"), "--open-loop",
                                 "--out", str(tmp_path / "e")])
    assert r.exit_code == 2 and "does not exist" in r.output


def test_open_loop_replay_loads_a_course_with_its_drag(small_course, tmp_path):
    """The open-loop replay runs on SimRobot (tests/test_replay_robot.py), which applies the
    course's drag: the course loads by spec or scene file, drag profile and all."""
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.sim.drag import DragField

    _, out, _ = small_course
    for terrain in ("course:low-grass,rocky,tall-grass:1", str(out / "scene.xml")):
        model, _ = load_replay_model(terrain, 7, tmp_path)
        assert DragField.from_model(model) is not None


def test_eval_on_a_course_scores_with_the_reward_of_config(tmp_path):
    """`--config` on a course: every controller is scored with that config's reward (the whole
    section, defaults filled in) and keeps its own observation; the rewards then compare."""
    from hexpipe.stages import eval as stage
    from hexpipe.stages.eval_course import reward_of_config

    root = Path(__file__).resolve().parents[1]
    shipped = root / "configs" / "shipped.yaml"
    rew = reward_of_config(shipped)
    shipped_reward = yaml.safe_load(shipped.read_text())["env"]["reward"]
    assert all(rew["reward"][k] == v for k, v in shipped_reward.items())  # the file's own terms
    assert rew["v_tar_mps"] == 0.1 and "fall_penalty" in rew["reward"]
    kw = dict(episodes=1, seed=0, episode_s=2.0, progress=False)
    own = stage.run("course:low-grass,rocky:0.5", None, True, out=tmp_path / "a", **kw)
    scored = stage.run("course:low-grass,rocky:0.5", None, True, out=tmp_path / "b",
                       config=shipped, **kw)
    assert scored["config"]["reward"] == rew["reward"]
    assert own["config"]["reward"] != rew["reward"]  # the open loop's own: the defaults
    assert scored["config"]["sensors"] == own["config"]["sensors"]  # observation kept
    assert scored["mean_forward_speed"] == own["mean_forward_speed"]  # same walk, other score
    assert scored["mean_episode_reward"] != own["mean_episode_reward"]
    assert scored["reward_config"] == str(shipped)
    bad = tmp_path / "bad.yaml"
    bad.write_text("steps: 10\n")
    r = CliRunner().invoke(app, ["eval", "--terrain", "course:low-grass,rocky:0.5",
                                 "--open-loop", "--config", str(bad), "--out",
                                 str(tmp_path / "e")])
    assert r.exit_code == 2 and "no env.reward" in r.output and len(r.output.splitlines()) == 1


def test_course_episode_ends_at_the_finish_line(tmp_path, monkeypatch):
    """A robot reaching the far end finishes (not a fall off the heightfield's edge). With the
    finish line moved to x = 0.1 m, the open loop gets there in about a second."""
    import hexpipe.analysis.course as course_mod
    from hexpipe.stages import eval as stage

    monkeypatch.setattr(course_mod, "FINISH_MARGIN_M", 1.9)  # course end 2.0 m -> line 0.1 m
    m = stage.run("course:low-grass,rocky:0.5", None, True, episodes=1, seed=0,
                  out=tmp_path / "ev", episode_s=6.0, progress=False)
    ep = m["per_episode"][0]
    assert ep["finished"] and m["finished"] == 1 and m["falls"] == 0
    assert ep["duration_s"] < 4.0
