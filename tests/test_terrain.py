"""Terrains: every scene compiles and steps cleanly with the real JetHexa, heights match MuJoCo,
builds are deterministic per seed, and the CLI refuses bad input with one line and no output."""

from __future__ import annotations

import hashlib
import re
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from hexpipe.cli import app
from hexpipe.errors import HexpipeError
from hexpipe.terrain import (
    TERRAIN_NAMES,
    TerrainParams,
    build,
    default_params,
    load_height_map,
    resolve_name,
)
from hexpipe.terrain import builder as builder_module

SIM_S = 3.0
TERRAIN_ONLY = np.array([1, 0, 0, 0, 0, 0], np.uint8)  # geom group 0: the terrain, not the robot


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("terrains")
    return {name: build(name, seed=7, out_dir=root / name) for name in TERRAIN_NAMES}


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


_DECIMAL = re.compile(r"-?\d+\.\d+(?:[eE][-+]?\d+)?")


def _at_12_digits(obj):
    """`obj` (parsed YAML) with every float at 12 significant digits (see below)."""
    if isinstance(obj, dict):
        return {k: _at_12_digits(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_at_12_digits(v) for v in obj]
    return float(f"{obj:.12g}") if isinstance(obj, float) else obj


def _digest_across_machines(folder: Path) -> dict[str, str]:
    """`_digest`, with every decimal in an .xml file read at 12 significant digits: a terrain's
    computed sizes (e.g. the heightfield's z range, a max over the generated heights) differ in
    the last bit between CPUs (numpy's SIMD reductions), which says nothing about the scene."""
    out = _digest(folder)
    for p in sorted(folder.glob("*.xml")):
        text = _DECIMAL.sub(lambda m: f"{float(m.group()):.12g}", p.read_text())
        out[p.name] = hashlib.sha256(text.encode()).hexdigest()
    return out


def _ray_height(model, data, x: float, y: float) -> float:
    geom = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]),
                         TERRAIN_ONLY, 1, -1, geom)
    return 2.0 - dist


# ---- names ------------------------------------------------------------------------------------
def test_resolve_name_accepts_paper_numbers_and_lists_valid_names():
    assert resolve_name("terrain1") == "low-grass"
    assert resolve_name("terrain2") == "rocky"
    assert resolve_name("terrain3") == "tall-grass"
    assert resolve_name("Tall_Grass") == "tall-grass"
    with pytest.raises(HexpipeError, match="flat, low-grass, rocky, tall-grass"):
        resolve_name("mud")


# ---- Menagerie-style model test ---------------------------------------------------------------
@pytest.mark.parametrize("name", TERRAIN_NAMES)
def test_scene_steps_under_noisy_control_without_warnings(built, name):
    model = mujoco.MjModel.from_xml_path(str(built[name]))  # loads standalone, from its file
    assert model.nu == 18
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    hold = 25  # new random target every 50 ms
    for step in range(int(SIM_S / model.opt.timestep)):
        if step % hold == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    warnings = {mujoco.mjtWarning(i).name: int(data.warning[i].number)
                for i in range(len(data.warning)) if data.warning[i].number}
    assert warnings == {}
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert data.time == pytest.approx(SIM_S, abs=model.opt.timestep)


@pytest.mark.parametrize("name", TERRAIN_NAMES)
def test_home_keyframe_stands_on_the_spawn_pad(built, name):
    model = mujoco.MjModel.from_xml_path(str(built[name]))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(1)
    radius, angle = rng.uniform(0, 0.35, 300), rng.uniform(0, 2 * np.pi, 300)
    pad = [_ray_height(model, data, r * np.cos(a), r * np.sin(a)) for r, a in zip(radius, angle)]
    assert np.max(np.abs(pad)) < 1e-12  # the pad surface is z = 0 (up to ray arithmetic)
    foot_geoms = [model.geom(f"{leg}_foot_geom") for leg in ("LF", "RF", "LM", "RM", "LR", "RR")]
    bottoms = [data.geom_xpos[g.id][2] - model.geom_size[g.id][0] for g in foot_geoms]
    assert np.max(np.abs(bottoms)) < 1e-3  # feet touch the pad, none floats or sinks


def test_height_at_matches_mujoco_ray(built):
    rng = np.random.default_rng(2)
    for name in ("rocky", "low-grass"):
        model = mujoco.MjModel.from_xml_path(str(built[name]))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        height_map = load_height_map(built[name].parent)
        x, y = rng.uniform(-1.45, 6.45, 400), rng.uniform(-1.95, 1.95, 400)
        ray = np.array([_ray_height(model, data, a, b) for a, b in zip(x, y)])
        np.testing.assert_allclose(height_map.height_at(x, y), ray, atol=1e-9)
        assert np.isnan(height_map.height_at(10.0, 0.0))  # off the terrain
    assert load_height_map(built["flat"].parent).height_at(3.0, 1.0) == 0.0


def test_terrain_covers_a_60_s_walk_at_0_1_mps(built):
    height_map = load_height_map(built["rocky"].parent)
    x = np.linspace(0.0, 6.0, 200)
    assert np.isfinite(height_map.height_at(x, np.zeros_like(x))).all()
    meta = yaml.safe_load((built["rocky"].parent / "terrain.yaml").read_text())
    assert meta["derived"]["forward_extent_m"] >= 6.0


# ---- terrain character ------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_rocky_obstacles_stay_below_ground_clearance(tmp_path, seed):
    build("rocky", seed=seed, out_dir=tmp_path / "r")
    meta = yaml.safe_load((tmp_path / "r" / "terrain.yaml").read_text())
    rise = meta["derived"]["max_rise_15cm_m"]
    assert 0.04 < rise < 0.10  # real stones, yet below the JetHexa's ~0.10 m clearance
    assert meta["derived"]["z_max_m"] - meta["derived"]["z_min_m"] > 0.15  # large ups and downs


def test_difficulty_scales_roughness_and_zero_is_flat(tmp_path):
    rises = []
    for d in (0.5, 1.0, 2.0):
        build("rocky", seed=3, difficulty=d, out_dir=tmp_path / f"d{d}")
        meta = yaml.safe_load((tmp_path / f"d{d}" / "terrain.yaml").read_text())
        rises.append(meta["derived"]["max_rise_15cm_m"])
    assert rises[0] < rises[1] < rises[2]
    scene = build("tall-grass", seed=3, difficulty=0.0, out_dir=tmp_path / "zero")
    model = mujoco.MjModel.from_xml_path(str(scene))
    assert model.opt.viscosity == 0.0
    heights = load_height_map(tmp_path / "zero").heights_m
    assert np.all(heights == 0.0)


def _passive_force_on_torso(model, speed_mps: float) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    data.qvel[:] = 0.0
    data.qvel[0] = speed_mps  # torso moving forward, legs still
    mujoco.mj_forward(model, data)
    return data.qfrc_passive[:3].copy()


def test_tall_grass_drag_grows_with_speed_and_follows_the_parameter(built, tmp_path):
    model = mujoco.MjModel.from_xml_path(str(built["tall-grass"]))
    p = default_params("tall-grass")
    assert model.opt.viscosity == p.drag_pa_s and model.opt.density == 0.0
    slow, fast = _passive_force_on_torso(model, 0.1), _passive_force_on_torso(model, 0.2)
    assert slow[0] < -0.1  # a real resistance at walking speed [N]
    np.testing.assert_allclose(fast, 2 * slow, rtol=1e-6)  # linear in speed: not a wall
    strong = TerrainParams.from_dict({**p.to_dict(), "drag_pa_s": 2 * p.drag_pa_s})
    scene = build("tall-grass", params=strong, out_dir=tmp_path / "strong")
    strong_force = _passive_force_on_torso(mujoco.MjModel.from_xml_path(str(scene)), 0.1)
    np.testing.assert_allclose(strong_force, 2 * slow, rtol=1e-6)
    flat = mujoco.MjModel.from_xml_path(str(built["flat"]))
    assert np.allclose(_passive_force_on_torso(flat, 0.1), 0.0)
    low = mujoco.MjModel.from_xml_path(str(built["low-grass"]))
    assert 0 > _passive_force_on_torso(low, 0.1)[0] > slow[0]  # light resistance


# ---- determinism, round trip, speed -----------------------------------------------------------
@pytest.mark.parametrize("name", TERRAIN_NAMES)
def test_same_seed_gives_byte_identical_files(tmp_path, name):
    build(name, seed=11, out_dir=tmp_path / "a")
    build(name, seed=11, out_dir=tmp_path / "b")
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    if name != "flat":
        build(name, seed=12, out_dir=tmp_path / "c")
        png = "heightfield.png"
        assert _digest(tmp_path / "a")[png] != _digest(tmp_path / "c")[png]


def test_terrain_yaml_params_rebuild_the_same_terrain(built, tmp_path):
    meta = yaml.safe_load((built["rocky"].parent / "terrain.yaml").read_text())
    params = TerrainParams.from_dict(meta["params"])
    assert params == default_params("rocky", seed=7)
    build("rocky", params=params, out_dir=tmp_path / "again")
    assert _digest(tmp_path / "again") == _digest(built["rocky"].parent)
    assert meta["units"]["drag_pa_s"] == "Pa*s" and meta["units"]["cell_m"] == "m"
    with pytest.raises(HexpipeError, match="unknown TerrainParams parameter"):
        TerrainParams.from_dict({**meta["params"], "roughnes": 1})


def test_build_is_fast_enough_for_per_episode_rebuilds(tmp_path):
    for name in TERRAIN_NAMES:
        build(name, seed=0, out_dir=tmp_path / name)  # warm imports
        start = time.perf_counter()
        build(name, seed=1, out_dir=tmp_path / name)
        elapsed = time.perf_counter() - start
        assert elapsed < 1.0, f"{name}: {elapsed:.2f} s"  # ~0.01-0.1 s measured; 2 busy cores


def test_failed_build_leaves_no_partial_output(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(builder_module, "scene_xml", broken)
    with pytest.raises(RuntimeError):
        build("rocky", out_dir=tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_rebuild_replaces_a_terrain_but_refuses_a_foreign_directory(tmp_path):
    build("rocky", seed=1, out_dir=tmp_path / "t")
    build("flat", seed=1, out_dir=tmp_path / "t")
    assert not (tmp_path / "t" / "heightfield.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t"]
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(HexpipeError, match="not empty"):
        build("rocky", out_dir=tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"


# ---- CLI ----------------------------------------------------------------------------------------
def _cli(*args: str):
    return CliRunner().invoke(app, ["build-terrain", *args])


def test_cli_builds_with_preview_deterministically(tmp_path):
    for out in ("a", "b"):
        result = _cli("terrain2", "--seed", "4", "--size", "6x3", "--out", str(tmp_path / out))
        assert result.exit_code == 0, result.output
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    meta = yaml.safe_load((tmp_path / "a" / "terrain.yaml").read_text())
    assert meta["terrain"] == "rocky" and meta["params"]["size_m"] == [6.0, 3.0]
    assert meta["preview"] in ("mujoco-render", "shaded-heightmap")
    assert (tmp_path / "a" / "preview.png").stat().st_size > 10_000
    assert set(_digest(tmp_path / "a")) == {"scene.xml", "robot.xml", "heightfield.png",
                                            "terrain.yaml", "preview.png"}


def test_heightmap_preview_fallback(tmp_path):
    build("rocky", seed=0, out_dir=tmp_path / "t", preview=True, allow_render=False)
    meta = yaml.safe_load((tmp_path / "t" / "terrain.yaml").read_text())
    assert meta["preview"] == "shaded-heightmap"
    assert (tmp_path / "t" / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, message", [
    (("mud",), "valid names are: flat, low-grass, rocky, tall-grass"),
    (("rocky", "--size", "0x4"), "must be positive"),
    (("rocky", "--size", "8x-2"), "must be positive"),
    (("rocky", "--size", "big"), "LENGTHxWIDTH"),
    (("rocky", "--difficulty", "-1"), "difficulty"),
])
def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "out"
    result = _cli(*args, "--out", str(out), "--no-preview")
    assert result.exit_code != 0
    text = result.output.strip()
    assert message in text and len(text.splitlines()) == 1 and "Traceback" not in text
    assert list(tmp_path.iterdir()) == []


def test_cli_unwritable_output_dir(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")  # a file where a directory must go (root ignores chmod)
    for out in (blocker / "sub", blocker):
        result = _cli("rocky", "--no-preview", "--out", str(out))
        assert result.exit_code != 0
        text = result.output.strip()
        assert text.startswith("error:") and len(text.splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


# ---- committed defaults -------------------------------------------------------------------------
COMMITTED = Path(__file__).resolve().parents[1] / "data" / "terrains"


@pytest.mark.parametrize("name", TERRAIN_NAMES)
def test_committed_default_terrain_is_up_to_date(tmp_path, name):
    """data/terrains/NAME is `hexpipe build-terrain NAME` (seed 0); preview.png is left out of
    the comparison (its pixels depend on the machine's GL). Rebuild after changing the robot or
    a generator: `hexpipe build-terrain NAME` for each terrain."""
    committed = COMMITTED / name
    assert (committed / "preview.png").is_file()
    build(name, seed=0, out_dir=tmp_path / name)
    fresh = _digest_across_machines(tmp_path / name)
    stored = {k: v for k, v in _digest_across_machines(committed).items() if k != "preview.png"}
    stale = sorted(k for k in set(fresh) | set(stored) if fresh.get(k) != stored.get(k)
                   and k != "terrain.yaml")
    assert stale == [], f"stale {stale} in {committed}: run `hexpipe build-terrain {name}`"
    stored_meta = yaml.safe_load((committed / "terrain.yaml").read_text())
    fresh_meta = yaml.safe_load((tmp_path / name / "terrain.yaml").read_text())
    for meta in (stored_meta, fresh_meta):  # the CLI build records its preview, the API none
        meta.pop("preview")
        meta["files"].pop("preview", None)
    assert _at_12_digits(stored_meta) == _at_12_digits(fresh_meta)
