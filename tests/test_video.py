"""Videos of the walk: `hexpipe eval --video`, `hexpipe compare --video`, their bad inputs.

Short renders (a fraction of a second of sim time) through the real renderer and encoders
(MuJoCo offscreen GL, imageio-ffmpeg, Pillow); decoded back with imageio."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from hexpipe.analysis import video as vid
from hexpipe.errors import HexpipeError


def hexpipe_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "hexpipe.cli", *args], capture_output=True,
                          text=True, env=env)


def _eval(tmp_path: Path, name: str, **kw) -> dict:
    from hexpipe.stages import eval as stage

    return stage.run("flat", None, True, episodes=2, seed=0, out=tmp_path / name,
                     episode_s=kw.pop("episode_s", 0.4), progress=False, **kw)


def test_eval_video_frames_and_size(tmp_path):
    path = tmp_path / "walk.mp4"
    m = _eval(tmp_path, "filmed", video=path, video_episodes=2)
    frames = iio.imread(path)
    # 2 episodes of 0.4 s at 25 fps: frames at t = 0, 0.04, ..., 0.40 in each
    assert frames.shape == (22, 240, 320, 3)
    assert m["video"]["frames"] == 22 and m["video"]["size"] == [320, 240]
    assert frames.std() > 10  # a picture, not a blank frame
    assert not list(tmp_path.glob(".*partial*"))  # renamed into place
    assert json.loads((tmp_path / "filmed" / "metrics.json").read_text())["video"]["frames"] == 22
    with pytest.raises(HexpipeError, match="--video-episodes"):
        _eval(tmp_path, "e", video=tmp_path / "w.mp4", video_episodes=3)


def test_rendering_does_not_change_the_episode(tmp_path):
    """The same episode with and without the renderer: every recorded array identical."""
    import gymnasium as gym

    import hexpipe.sim  # noqa: F401  (registers the env ids)
    from hexpipe.analysis.metrics import trajectory_metrics
    from hexpipe.analysis.rollout import load_policy, run_episode

    env = gym.make("hexpipe/HexapodCPG-v0", terrain="rocky", randomization=False,
                   episode_s=0.6)
    policy = load_policy(None)
    plain = run_episode(env, policy, seed=3, terrain_seed=900_003)
    with vid.VideoWriter(tmp_path / "w.mp4", fps=50) as writer:
        recorder = vid.EpisodeVideo(writer, size=(64, 48))
        filmed = run_episode(env, policy, seed=3, terrain_seed=900_003, video=recorder)
        recorder.close()
    env.close()
    assert writer.frames == 31
    for name in ("t_s", "pos_world_m", "quat_wxyz", "joint_pos_rad", "lin_acc_world_mps2",
                 "reward"):
        np.testing.assert_array_equal(getattr(filmed, name), getattr(plain, name), name)
    assert trajectory_metrics(filmed) == trajectory_metrics(plain)


def test_gif_writer_decodes_to_the_frames_given(tmp_path):
    rng = np.random.default_rng(0)
    given = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(5)]
    with vid.VideoWriter(tmp_path / "x.gif", fps=10) as w:
        for f in given:
            w.append(vid.caption(f, ["t 0.00 s"]))
    frames = iio.imread(tmp_path / "x.gif")
    assert frames.shape[:3] == (5, 48, 64)


@pytest.mark.parametrize("video, needle", [
    ("walk.avi", "unknown video format '.avi'"),
    ("afile/walk.mp4", "is not a folder"),
])
def test_eval_video_bad_path_is_one_line(tmp_path, video, needle):
    (tmp_path / "afile").write_text("x")
    r = hexpipe_cli("eval", "--terrain", "flat", "--open-loop", "--episodes", "1",
                    "--episode-s", "0.2", "--out", str(tmp_path / "e"),
                    "--video", str(tmp_path / video))
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "e").exists()


def test_long_gif_is_refused_before_rendering(tmp_path):
    with pytest.raises(HexpipeError, match="use .mp4"):
        _eval(tmp_path, "e", episode_s=20.0, video=tmp_path / "w.gif", video_episodes=2)
    assert not (tmp_path / "e").exists()
    vid.check_frames(tmp_path / "w.mp4", 10**6)  # MP4 streams: no limit


def test_check_path():
    for bad, needle in (("walk", "unknown video format ''"), ("w.MOV", "'.MOV'"),
                        (".", "unknown video format")):
        with pytest.raises(HexpipeError, match=needle):
            vid.check_path(bad)
    assert vid.check_path("runs/x/walk.GIF").name == "walk.GIF"


def test_no_gl_backend_is_one_line_naming_what_to_set(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glfw"  # needs a display, and there is none
    r = hexpipe_cli("eval", "--terrain", "flat", "--open-loop", "--episodes", "1",
                    "--episode-s", "0.2", "--out", str(tmp_path / "e"),
                    "--video", str(tmp_path / "w.mp4"), env=env)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL=egl" in lines[0] and "MUJOCO_GL=osmesa" in lines[0]
    assert not (tmp_path / "w.mp4").exists()


def test_writer_refuses_unknown_extension_and_writes_nothing_on_failure(tmp_path):
    with pytest.raises(HexpipeError, match="unknown video format"):
        vid.VideoWriter(tmp_path / "x.webm")
    with pytest.raises(RuntimeError), vid.VideoWriter(tmp_path / "x.mp4") as w:
        w.append(np.zeros((16, 16, 3), np.uint8))
        raise RuntimeError("render failed")
    assert list(tmp_path.iterdir()) == []


def test_follow_camera_smooths_the_lookat():
    cam = vid.FollowCamera(tau_s=0.5)
    cam.reset(np.zeros(3))
    c = cam.update(np.array([1.0, 0.0, 0.0]), 0.5)
    assert c.lookat[0] == pytest.approx(1 - np.exp(-1))
    for _ in range(100):
        c = cam.update(np.array([1.0, 0.0, 0.0]), 0.1)
    assert c.lookat[0] == pytest.approx(1.0, abs=1e-6)


@pytest.fixture(scope="module")
def gait_logs(tmp_path_factory):
    from hexpipe.analysis.sim_recording import record_sim_gait

    d = tmp_path_factory.mktemp("gait")
    return {"truth": record_sim_gait(d / "truth.mcap", 1.0),
            "robot": record_sim_gait(d / "robot.mcap", 1.0, ground_truth=False)}


def test_render_pair_side_by_side_and_base_sources(gait_logs, tmp_path):
    from hexpipe.analysis.comparison import compare_trajectories
    from hexpipe.analysis.prepare import prepare_log
    from hexpipe.analysis.replay import load_replay_model, replay
    from hexpipe.logs import read_log

    model, _ = load_replay_model("flat", 0, tmp_path)
    p = prepare_log(read_log(gait_logs["robot"]), model_dt_s=model.opt.timestep)
    assert p.traj.pos_world_m is None  # like a real robot log
    sim = replay(model, p.t_s, p.commands, p.init)
    real_a, sim_a, _ = compare_trajectories(p.traj, sim, p.valid)["aligned"]
    info = vid.render_pair(model, (real_a, sim_a), ("real", "sim"), tmp_path / "pair.gif",
                           fps=10, size=(80, 60))
    frames = iio.imread(tmp_path / "pair.gif")
    assert frames.shape[1:3] == (60, 160) and len(frames) == info["frames"]
    assert info["frames"] == int(np.floor(real_a.duration_s * 10 + 1e-9)) + 1
    assert info["base"][0].startswith("the other side's") and info["base"][1] == "its own position"
    short = vid.render_pair(model, (real_a, sim_a), ("real", "sim"), tmp_path / "short.mp4",
                            fps=10, size=(80, 60), max_s=0.5)
    assert short["frames"] == 6 and len(iio.imread(tmp_path / "short.mp4")) == 6
    ghost = vid.render_pair(model, (real_a, sim_a), ("real", "sim"), tmp_path / "ghost.gif",
                            fps=10, size=(80, 60), max_s=0.2, layout="ghost")
    over = iio.imread(tmp_path / "ghost.gif")
    assert over.shape[:3] == (3, 60, 80) and ghost["layout"] == "ghost"
    # the ghost tints the robot blue where it overlaps the solid one
    solid = frames[0][:, :80, :3].astype(int)
    assert (over[0][18:, :, 2].astype(int) - solid[18:, :, 2]).max() > 40
    with pytest.raises(HexpipeError, match="layout"):
        vid.render_pair(model, (real_a, sim_a), ("a", "b"), tmp_path / "x.mp4", layout="top")
    # same joints and attitude, same base: both panels show the same robot
    left, right = frames[-1][:, :80].astype(int), frames[-1][:, 80:].astype(int)
    assert np.abs(left[18:] - right[18:]).mean() < 8  # below the captions


def test_compare_video_bad_extension_is_one_line(gait_logs, tmp_path):
    bad = hexpipe_cli("compare", str(gait_logs["truth"]), "--out", str(tmp_path / "c2"),
                      "--video", str(tmp_path / "cmp.mov"))
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "unknown video format" in bad.stderr and not (tmp_path / "c2").exists()


@pytest.mark.slow  # the whole compare stage with its plots and report: ~20 s
def test_compare_video_cli(gait_logs, tmp_path):
    out = tmp_path / "cmp"
    r = hexpipe_cli("compare", str(gait_logs["truth"]), "--terrain", "flat", "--out", str(out),
                    "--video", str(tmp_path / "cmp.mp4"), "--video-s", "0.5")
    assert r.returncode == 0, r.stderr
    assert "video:" in r.stdout and "its own position" in r.stdout
    m = json.loads((out / "metrics.json").read_text())
    v = m["input"]["video"]
    frames = iio.imread(tmp_path / "cmp.mp4")
    assert frames.shape[1:3] == (240, 640) and len(frames) == v["frames"] == 13


REPO = Path(__file__).resolve().parents[1]


def _shipped() -> list[Path]:
    return sorted(p for p in (REPO / "models").iterdir() if (p / "policy.zip").is_file())


def test_shipped_models_carry_a_small_clip_shown_in_the_readme():
    readme = (REPO / "models" / "README.md").read_text()
    assert _shipped()
    for model in _shipped():
        gif = model / "walk.gif"
        assert gif.is_file(), f"{gif}: run scripts/model_clips.py"
        assert gif.stat().st_size < 1_000_000, gif
        frames = iio.imread(gif)
        assert frames.shape[1:3] == (240, 320) and len(frames) >= 20, gif
        assert f"]({model.name}/walk.gif)" in readme, model.name
        record = json.loads((model / "walk.json").read_text())
        from hexpipe.hashing import sha256_file

        assert record["policy_sha256"] == sha256_file(model / "policy.zip"), (
            f"{gif} shows an older policy: run scripts/model_clips.py --terrain {model.name}")
        assert record["frames"] == len(frames) and record["bytes"] == gif.stat().st_size


def _clips_script():
    from script_module import load_script

    return load_script("model_clips")


def test_model_clips_script_bad_input():
    clips = _clips_script()
    for argv, needle in ((["--size", "big"], "WIDTHxHEIGHT"), (["--fps", "0"], "--fps"),
                         (["--terrain", "moon"], "moon")):
        with pytest.raises(SystemExit, match=needle):
            clips.main(["--models", str(REPO / "models"), *argv])


@pytest.mark.slow  # loads an SB3 policy (torch): ~15 s
def test_model_clips_script_writes_a_clip(tmp_path):
    import shutil

    model = tmp_path / "rocky"
    model.mkdir()
    for name in ("policy.zip", "config.yaml"):
        shutil.copy(REPO / "models" / "rocky" / name, model / name)
    _clips_script().main(["--models", str(tmp_path), "--seconds", "0.4", "--fps", "5",
                          "--size", "64x48"])
    assert iio.imread(model / "walk.gif").shape[:3] == (3, 48, 64)
    assert json.loads((model / "walk.json").read_text())["frames"] == 3
