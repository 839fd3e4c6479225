"""hexpipe eval / randomize stages and the open-loop walking quality the issue demands."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import hexpipe.sim  # noqa: F401  (registers the env ids)


def hexpipe_cli(*args):
    return subprocess.run([sys.executable, "-m", "hexpipe.cli", *args], capture_output=True,
                          text=True)


def test_open_loop_walks_forward_on_flat():
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", randomization=False,
                   episode_s=10.0)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(2))
        done = term or trunc
    assert not info["fell"]
    assert info["x"] / 10.0 >= 0.08
    env.close()


@pytest.mark.parametrize("terrain", ["low-grass", "rocky", "tall-grass"])
def test_open_loop_does_not_fall_in_60_s(terrain):
    env = gym.make("hexpipe/HexapodCPG-v0", terrain=terrain, randomization=False,
                   episode_s=60.0, max_episode_steps=3000)  # the spec's default is 20 s
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(2))
        steps += 1
        done = term or trunc
    assert not info["fell"] and steps == 3000
    assert np.hypot(info["x"], info["y"]) > 2.0  # it walks, not just stands
    env.close()


def test_eval_open_loop_writes_metrics_and_plots(tmp_path):
    out = tmp_path / "eval"
    r = hexpipe_cli("eval", "--terrain", "rocky", "--open-loop", "--episodes", "2",
                    "--episode-s", "4", "--out", str(out))
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key in ("mean_episode_reward", "mean_forward_speed", "speed_error",
                "time_to_target_speed_s", "vertical_accel_std", "roll_angular_accel_std",
                "pitch_angular_accel_std", "exceedances_per_10s", "max_lateral_deviation_m",
                "falls", "cost_of_transport"):
        assert key in m, key
    assert m["episodes"] == 2 and len(m["per_episode"]) == 2
    assert m["per_episode"][0]["terrain_seed"] != m["per_episode"][1]["terrain_seed"]
    assert m["config"]["randomization"]["enabled"] is False
    assert 0.05 < m["mean_forward_speed"] < 0.2
    for png in ("speed.png", "stability.png", "path.png"):
        assert (out / png).stat().st_size > 10_000


@pytest.mark.parametrize("args, needle", [
    (["--terrain", "rocky"], "exactly one of"),
    (["--terrain", "moon", "--open-loop"], "unknown terrain"),
    (["--terrain", "flat", "--policy", "/no/such/model"], "does not exist"),
    (["--terrain", "flat", "--open-loop", "--episodes", "0"], "--episodes"),
])
def test_eval_bad_input(args, needle):
    r = hexpipe_cli("eval", *args)
    assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr


def test_eval_rejects_a_zip_that_is_not_sb3(tmp_path):
    import zipfile

    bad = tmp_path / "policy.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("hello.txt", "not a model")
    r = hexpipe_cli("eval", "--terrain", "flat", "--policy", str(bad))
    assert r.returncode != 0 and "not an SB3 model" in r.stderr


def test_randomize_writes_loadable_deterministic_sets(tmp_path):
    from hexpipe.stages.randomize import load_params

    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        r = hexpipe_cli("randomize", "--n", "4", "--seed", "7", "--out", str(out))
        assert r.returncode == 0, r.stderr
    index = json.loads((a / "index.json").read_text())
    assert index["sets"] == [f"set_{k:03d}.yaml" for k in range(4)]
    for name in index["sets"]:
        assert (a / name).read_bytes() == (b / name).read_bytes()
    params = load_params(a / "set_002.yaml")
    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat")
    env.reset(seed=0, options={"params": params})
    assert np.allclose(env.unwrapped.model.geom_friction[:, 0], params["friction"])
    env.close()
    sets = [yaml.safe_load((a / n).read_text())["params"]["friction"] for n in index["sets"]]
    assert len(set(sets)) == 4


def test_randomize_bad_input(tmp_path):
    r = hexpipe_cli("randomize", "--n", "0", "--out", str(tmp_path / "x"))
    assert r.returncode != 0 and "--n = 0" in r.stderr
    bad = tmp_path / "dr.yaml"
    bad.write_text("frictoin: [0.1, 0.2]\n")
    r = hexpipe_cli("randomize", "--config", str(bad), "--out", str(tmp_path / "y"))
    assert r.returncode != 0 and "frictoin" in r.stderr and not (tmp_path / "y").exists()


def test_eval_sensors_preset_override(tmp_path):
    from hexpipe.stages import eval as stage

    m = stage.run("flat", None, True, episodes=1, out=tmp_path, episode_s=0.5, progress=False,
                  sensors="robot")
    assert m["config"]["sensors"]["preset"] == "robot"
    r = hexpipe_cli("eval", "--terrain", "flat", "--open-loop", "--episodes", "1",
                    "--episode-s", "0.5", "--sensors", "bogus", "--out", str(tmp_path / "b"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "bogus" in r.stderr and "robot" in r.stderr


def test_eval_standing_start_measures_time_to_target_from_rest(tmp_path):
    from hexpipe.stages import eval as stage

    # tall grass: the open-loop CPG walks about v_tar there (0.104 m/s), inside the 10 % band
    kw = dict(episodes=1, episode_s=5.0, progress=False)
    walk = stage.run("tall-grass", None, True, out=tmp_path / "w", start="walking", **kw)
    stand = stage.run("tall-grass", None, True, out=tmp_path / "s", start="standing", **kw)
    assert walk["start"] == "walking" and stand["start"] == "standing"
    # From rest the CPG must first grow its gait: the robot needs longer and covers less.
    assert stand["mean_forward_speed"] < walk["mean_forward_speed"]
    tw, ts = walk["time_to_target_speed_s"], stand["time_to_target_speed_s"]
    assert ts is not None and (tw is None or ts > tw)
    assert 0.7 < ts < 4.0  # the gait grows in ~0.7 s, then the body speeds up
    # the 2 m metric and the whole-episode one are both there (5 s: < 2 m of travel)
    e = stand["per_episode"][0]
    assert e["lateral_window_complete"] == 0
    assert e["max_lateral_deviation_episode_m"] == pytest.approx(e["max_lateral_deviation_m"],
                                                                 abs=0.02)


def test_eval_sensing_sets_bus_and_velocity_source(tmp_path):
    from hexpipe.stages import eval as stage

    kw = dict(episodes=1, episode_s=0.5, progress=False)
    ideal = stage.run("flat", None, True, out=tmp_path / "i", sensing="ideal", **kw)
    robot = stage.run("flat", None, True, out=tmp_path / "r", sensing="robot", sensors="train",
                      **kw)
    assert ideal["config"]["sensors"] | {"attitude_tau_s": 0} == {
        "preset": "robot", "bus": "ideal", "lin_vel_source": "true", "attitude_tau_s": 0,
        "attitude_obs": "quat", "gyro_bias_samples": 100}
    assert robot["config"]["sensors"]["bus"] == "lx115200"
    assert robot["config"]["sensors"]["lin_vel_source"] == "estimated"
    assert robot["config"]["sensors"]["preset"] == "train"  # --sensors still picks the preset
    assert ideal["sensing"] == "ideal"


@pytest.mark.parametrize("args, needle", [
    (["--start", "running"], "--start = 'running'"),
    (["--sensing", "perfect"], "--sensing = 'perfect'"),
    (["--config", "/no/such/config.yaml"], "does not exist"),
])
def test_eval_protocol_bad_input(tmp_path, args, needle):
    r = hexpipe_cli("eval", "--terrain", "flat", "--open-loop", "--episodes", "1",
                    "--episode-s", "0.5", "--out", str(tmp_path / "x"), *args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr and not (tmp_path / "x").exists()


def test_eval_config_gives_the_open_loop_a_policys_env(tmp_path):
    from pathlib import Path

    from hexpipe.stages import eval as stage

    shipped = Path(__file__).resolve().parents[1] / "configs" / "shipped.yaml"
    m = stage.run("flat", None, True, episodes=1, out=tmp_path, episode_s=0.5, progress=False,
                  config=shipped, sensing="robot")
    assert m["config"]["reward"]["lambda_v"] == 7.0
    assert m["config"]["reward"]["speed_scale_mps"] == 0.05
    assert m["config"]["reward"]["speed_window_s"] == 1.0
    assert m["config"]["sensors"]["attitude_obs"] == "heading_relative"
    assert m["config"]["randomization"]["enabled"] is False  # eval is always nominal


def test_trainer_validates_on_seeds_eval_does_not_score():
    """The trainer picks best_model.zip on its own validation terrain seeds, not on the ones
    `hexpipe eval --seed S` scores (900000 + S + k), so an acceptance eval is held out."""
    from hexpipe.learn.config import TrainConfig
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE, VALIDATION_TERRAIN_SEED_BASE

    cfg = TrainConfig()
    assert cfg.eval_seed_base == VALIDATION_TERRAIN_SEED_BASE
    validation = set(range(cfg.eval_seed_base, cfg.eval_seed_base + 1000))
    evaluated = set(range(EVAL_TERRAIN_SEED_BASE, EVAL_TERRAIN_SEED_BASE + 1000))
    assert not validation & evaluated


def test_eval_reports_terrain_seeds_that_chose_the_checkpoint(tmp_path):
    """The shipped tall-grass policy was chosen on 900000-900002 (the trainer's default then): an
    eval on those seeds says so in metrics.json and in one CLI note; --seed 3 is fully held out."""
    from hexpipe.analysis.rollout import validation_seeds
    from hexpipe.stages import eval as stage

    assert validation_seeds({"eval_seed_base": 800000, "eval_episodes": 2}) == (800000, 800001)
    assert validation_seeds({"terrain": "rocky"}) == ()
    kw = dict(episodes=2, episode_s=0.3, progress=False)
    m = stage.run("rocky", Path("models/tall-grass/policy.onnx"), False, seed=2, out=tmp_path / "a",
                  **kw)
    assert m["selection_overlap_terrain_seeds"] == [900002]
    m = stage.run("rocky", Path("models/tall-grass/policy.onnx"), False, seed=3, out=tmp_path / "b",
                  **kw)
    assert m["selection_overlap_terrain_seeds"] == []
    assert stage.run("rocky", None, True, seed=0, out=tmp_path / "c", **kw)[
        "selection_overlap_terrain_seeds"] == []
    r = hexpipe_cli("eval", "--terrain", "flat", "--policy", "models/tall-grass/policy.onnx",
                    "--episodes", "1", "--episode-s", "0.3", "--out", str(tmp_path / "d"))
    assert r.returncode == 0, r.stderr
    assert "note: terrain seeds 900000 (1 of 1 episodes) also chose this checkpoint" in \
        r.stdout and "--seed 1 or above" in r.stdout


def test_cpg_episodes_carry_the_gait_phase_the_settle_metric_uses():
    """Every CPG sim episode records the CPG's gait phase, so time_to_target_speed_s averages
    over the actual gait cycle; its rate is the policy's (here the open loop's nominal 1 Hz)."""
    from hexpipe.analysis.rollout import load_policy, run_episode

    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", randomization=False, episode_s=3.0)
    traj = run_episode(env, load_policy(None), seed=0, terrain_seed=None)
    env.close()
    assert traj.gait_phase_rad is not None and len(traj.gait_phase_rad) == len(traj)
    ph = np.unwrap(traj.gait_phase_rad)
    rate_hz = (ph[-1] - ph[0]) / (2 * np.pi * (traj.t_s[-1] - traj.t_s[0]))
    assert rate_hz == pytest.approx(1.0, abs=0.01)  # 60 cycles/min


def test_eval_open_loop_with_hold_is_the_cpg_behind_the_configs_heading_hold(tmp_path):
    """`--open-loop --hold`: the zero action through the --config's heading hold (the baseline
    "CPG + hold, nothing learned"); it steers where the plain open loop does not, and each
    misuse is one line."""
    from hexpipe.errors import HexpipeError
    from hexpipe.stages import eval as stage

    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump({"env": {"action_mapping": {"heading_gain": 2.0}}}))
    kw = dict(episodes=1, episode_s=3.0, progress=False, config=config)
    plain = stage.run("rocky", None, True, out=tmp_path / "p", **kw)
    held = stage.run("rocky", None, True, out=tmp_path / "h", hold=True, **kw)
    assert held["hold"] is True and plain["hold"] is False and held["open_loop"] is True
    assert held["policy"] == "open-loop + heading hold 2"
    assert held["per_episode"][0]["mean_yaw_rate"] != plain["per_episode"][0]["mean_yaw_rate"]
    rocky = Path(__file__).resolve().parents[1] / "models" / "rocky"
    for call, match in ((dict(policy=rocky, open_loop=False), "--open-loop"),
                        (dict(policy=None, open_loop=True, config=None), "heading_gain > 0")):
        args = {**kw, **call}
        with pytest.raises(HexpipeError, match=match) as err:
            stage.run("rocky", args.pop("policy"), args.pop("open_loop"), out=tmp_path / "x",
                      hold=True, **args)
        assert "\n" not in str(err.value)
