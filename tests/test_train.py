"""hexpipe train at tiny budgets: artifacts, determinism, Ctrl-C + exact resume, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

TINY = {"sac": {"learning_starts": 100, "batch_size": 64}, "eval_every": 400,
        "checkpoint_every": 300, "eval_episodes": 1, "eval_episode_s": 1.0,
        "env": {"randomization": {"enabled": True}, "episode_s": 4.0}}


def hexpipe(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "hexpipe.cli", *args], capture_output=True,
                          text=True, **kwargs)


@pytest.fixture()
def tiny_config(tmp_path):
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path


def test_short_training_writes_config_and_loadable_model(tmp_path, tiny_config):
    from stable_baselines3 import SAC

    out = tmp_path / "run"
    # no --progress/--no-progress: stderr is a pipe here, as under nohup or CI
    r = hexpipe("train", "--terrain", "flat", "--steps", "1000", "--config", str(tiny_config),
                "--out", str(out))
    assert r.returncode == 0, r.stderr
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["sac"]["tau"] == 0.005 and cfg["sac"]["learning_rate"] == 3e-4
    assert cfg["resolved_env"]["terrain"] == "flat"
    model = SAC.load(out / "model.zip", device="cpu")
    assert model.num_timesteps == 1000
    action, _ = model.predict(np.zeros(46, np.float32), deterministic=True)
    assert action.shape == (2,)
    header = (out / "progress.csv").read_text().splitlines()[0]
    assert header.startswith("env_steps,wall_s,episode_reward,episode_length,forward_speed")
    assert (out / "evaluations.csv").is_file() and (out / "best_model.zip").is_file()
    # SB3's logger (configure(["csv", "tensorboard"])): its own CSV and the events, per session.
    assert any((out / "tb" / "run_1").glob("events.out.tfevents.*"))
    sb3_header = (out / "tb" / "run_1" / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("train/critic_loss", "rollout/ep_rew_mean", "eval/eval_reward",
                "reward/velocity", "time/total_timesteps"):
        assert key in sb3_header, key
    # progress.csv rows come from SB3's Monitor (episode length 4 s / 0.02 s = 200 steps).
    rows = (out / "progress.csv").read_text().splitlines()[1:]
    assert rows and all(row.split(",")[3] == "200" for row in rows)
    assert all(float(row.split(",")[4]) > 0 for row in rows)  # the forward-speed info keyword
    # Without a terminal: one plain line per evaluation (eval_every 400 -> at 400 and 800).
    lines = [x for x in r.stdout.splitlines() if x.startswith("eval ")]
    assert [x.split()[1] for x in lines] == ["400/1000", "800/1000"], r.stdout
    assert all("reward" in x and "m/s" in x and "falls" in x and "eta" in x for x in lines)


def test_same_seed_same_first_actions():
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)  # as the trainer: two threads on a loaded 2-core machine crawl

    from hexpipe.learn.config import TrainConfig
    from hexpipe.learn.trainer import make_env

    def first_actions(seed):
        cfg = TrainConfig(terrain="flat", steps=200, seed=seed)
        env = make_env(cfg)
        model = SAC("MlpPolicy", env, learning_starts=50, batch_size=32, seed=seed,
                    buffer_size=500, device="cpu")
        model.learn(150)
        return model.replay_buffer.actions[:150].copy()

    a, b, c = first_actions(1), first_actions(1), first_actions(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_ctrl_c_saves_checkpoint_and_resume_finishes_exactly(tmp_path, tiny_config):
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "hexpipe.cli", "train", "--terrain", "flat",
                             "--steps", "1200", "--config", str(tiny_config), "--out",
                             str(out), "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    state = out / "checkpoint" / "state.json"
    deadline = time.time() + 240
    while not state.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert state.exists(), "no checkpoint appeared"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0 and "--resume" in err and "Traceback" not in err
    saved = json.loads(state.read_text())["num_timesteps"]
    assert 300 <= saved < 1200
    with np.load(out / "checkpoint" / "replay_buffer.npz") as buf:
        assert int(buf["pos"]) == saved

    r = hexpipe("train", "--resume", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    from stable_baselines3 import SAC

    model = SAC.load(out / "model.zip", device="cpu")
    assert model.num_timesteps == 1200
    rows = (out / "progress.csv").read_text().splitlines()[1:]
    steps = [int(row.split(",")[0]) for row in rows]
    assert steps == sorted(steps)
    # Evaluations stay on multiples of eval_every of the total step count across the resume
    # (SB3's stock EvalCallback counts the calls of each learn(): it would shift them).
    evals = [int(row.split(",")[0]) for row in
             (out / "evaluations.csv").read_text().splitlines()[1:]]
    assert evals and all(s % 400 == 0 for s in evals) and evals[-1] == 1200, evals
    assert (out / "tb" / "run_2" / "progress.csv").is_file()  # the resumed session's log


@pytest.mark.parametrize("args, needle", [
    (["--terrain", "moon"], "unknown terrain"),
    (["--terrain", "course:low-grass,rocky:x"], "course segment length 'x' is not a number"),
    (["--terrain", "flat", "--algo", "dqn"], "unknown algo"),
    (["--terrain", "flat", "--controller", "wheels"], "unknown controller"),
    (["--terrain", "flat", "--steps", "0"], "--steps = 0 is out of range"),
    (["--resume", "/nonexistent/run"], "not a resumable run"),
])
def test_bad_input_one_line_errors(args, needle):
    r = hexpipe("train", *args, "--no-progress")
    assert r.returncode != 0
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_unknown_config_key_is_an_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sac:\n  learning_rat: 0.1\n")
    r = hexpipe("train", "--terrain", "flat", "--config", str(bad), "--out",
                str(tmp_path / "x"), "--no-progress")
    assert r.returncode != 0 and "learning_rat" in r.stderr and "Traceback" not in r.stderr
    assert not (Path(tmp_path) / "x").exists()


def test_checkpoint_step_count_matches_the_replay_buffer_inside_a_callback():
    """SB3 counts a step before it stores the step's transition and runs callbacks (our
    periodic checkpoints, or a Ctrl-C landing in one) in between: the count a checkpoint saves
    must be the buffer's, or a resumed run is one transition short."""
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from hexpipe.learn.trainer import stored_timesteps

    seen = []

    class Probe(BaseCallback):
        def _on_step(self) -> bool:
            buf = self.model.replay_buffer
            seen.append((self.model.num_timesteps, stored_timesteps(self.model), buf.pos))
            return True

    env = gym.make("hexpipe/HexapodCPG-v0", terrain="flat", episode_s=0.2)
    model = SAC("MlpPolicy", env, learning_starts=1000, buffer_size=8, seed=0, verbose=0)
    model.learn(total_timesteps=20, callback=Probe())  # the ring buffer wraps twice
    assert len(seen) == 20
    for counted, stored, pos in seen:
        assert counted == stored + 1  # inside the callback the last step is not stored yet
        assert pos == stored % 8
    assert stored_timesteps(model) == model.num_timesteps == 20  # after learn: all stored


def test_callbacks_leave_training_bit_identical(tmp_path):
    """The trainer's callbacks (Monitor rows, held-out evaluations, best model, checkpoints,
    SB3's logger) do not touch what is learned: the same weights as a bare `model.learn`."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hexpipe.config import from_dict
    from hexpipe.learn.config import TrainConfig
    from hexpipe.learn.trainer import Trainer, _build_model, make_env

    cfg = from_dict(TrainConfig, {**TINY, "terrain": "flat", "steps": 300, "seed": 7,
                                  "eval_every": 140, "checkpoint_every": 100,
                                  "env": {**TINY["env"], "episode_s": 1.0}}, "test")
    Trainer(cfg, tmp_path / "run").run(progress=False)
    from stable_baselines3 import SAC

    trained = SAC.load(tmp_path / "run" / "model.zip", device="cpu").policy.state_dict()
    vec = DummyVecEnv([lambda: make_env(cfg)])
    vec.seed(cfg.seed)
    bare = _build_model(cfg, vec)
    bare.learn(total_timesteps=cfg.steps)
    plain = bare.policy.state_dict()
    assert trained.keys() == plain.keys()
    assert all(np.array_equal(trained[k].numpy(), plain[k].numpy()) for k in trained)
    evals = (tmp_path / "run" / "evaluations.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in evals] == [140, 280]


def test_keep_snapshots_keeps_each_checkpoint_policy(tmp_path):
    from stable_baselines3 import SAC

    config = tmp_path / "train.yaml"
    config.write_text(yaml.safe_dump({**TINY, "keep_snapshots": True}))
    out = tmp_path / "run"
    r = hexpipe("train", "--terrain", "flat", "--steps", "700", "--config", str(config),
                "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    snaps = sorted((out / "snapshots").glob("model_*.zip"))
    steps = sorted(int(p.stem.split("_")[1]) for p in snaps)
    assert steps[:2] == [300, 600], steps  # checkpoint_every 300
    assert not list((out / "snapshots").glob("*.tmp.zip"))
    assert SAC.load(out / "snapshots" / "model_300.zip", device="cpu").num_timesteps in (299, 300)


def test_init_from_fine_tunes_a_shipped_policy(tmp_path, tiny_config):
    """`--init-from models/low-grass` (a SAC model): the run starts from the shipped weights
    (no gradient step yet below learning_starts: the saved policy is the shipped one, tensor
    for tensor), the config pins the file; a missing source or another network is one line."""
    import torch
    from stable_baselines3 import SAC

    from hexpipe.errors import HexpipeError
    from hexpipe.hashing import sha256_file
    from hexpipe.stages import train as stage

    root = Path(__file__).resolve().parents[1]
    shipped = root / "models" / "low-grass" / "policy.zip"
    out = tmp_path / "ft"
    r = hexpipe("train", "--terrain", "flat", "--steps", "60", "--config", str(tiny_config),
                "--init-from", str(shipped.parent), "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["init_from"] == str(shipped) and cfg["init_from_sha256"] == sha256_file(shipped)
    got, want = (SAC.load(p, device="cpu") for p in (out / "model.zip", shipped))
    for (k, a), (_, b) in zip(got.policy.state_dict().items(), want.policy.state_dict().items()):
        assert torch.equal(a, b), k
    assert torch.equal(got.log_ent_coef, want.log_ent_coef)
    fresh = SAC.load(out / "model.zip", device="cpu")  # and it is a fresh run otherwise
    assert fresh.num_timesteps == 60
    with pytest.raises(HexpipeError, match="does not exist") as err:
        stage.run("flat", 60, None, None, None, tiny_config, tmp_path / "x", None, False,
                  init_from=tmp_path / "nope")
    assert "\n" not in str(err.value)
    narrow = tmp_path / "narrow.yaml"
    narrow.write_text(yaml.safe_dump({**TINY, "sac": {**TINY["sac"], "net_arch": [32, 32]}}))
    with pytest.raises(HexpipeError, match="does not match this config's net_arch") as err:
        stage.run("flat", 60, None, None, None, narrow, tmp_path / "y", None, False,
                  init_from=shipped)
    assert "\n" not in str(err.value)


def test_init_from_with_a_fixed_entropy_coefficient(tmp_path):
    """A fine-tune may fix SAC's temperature (`sac.ent_coef: "0.002"`): the shipped policy's
    weights come over, its learned temperature does not (SB3 keeps none for a fixed one), and
    the run trains with the fixed value; a value SB3 cannot read is one line before any env."""
    import torch
    from stable_baselines3 import SAC

    from hexpipe.errors import HexpipeError
    from hexpipe.stages import train as stage

    shipped = Path(__file__).resolve().parents[1] / "models" / "low-grass" / "policy.zip"
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text(yaml.safe_dump({**TINY, "sac": {**TINY["sac"], "ent_coef": "0.002"}}))
    out = tmp_path / "ft"
    stage.run("flat", 60, None, None, None, fixed, out, None, False, init_from=shipped)
    got, want = (SAC.load(p, device="cpu") for p in (out / "model.zip", shipped))
    assert got.log_ent_coef is None and float(got.ent_coef_tensor) == pytest.approx(0.002)
    for (k, a), (_, b) in zip(got.policy.state_dict().items(), want.policy.state_dict().items()):
        assert torch.equal(a, b), k
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**TINY, "sac": {**TINY["sac"], "ent_coef": "atuo"}}))
    with pytest.raises(HexpipeError, match="sac.ent_coef 'atuo' is not valid") as err:
        stage.run("flat", 60, None, None, None, bad, tmp_path / "z", None, False)
    assert "\n" not in str(err.value)


def test_training_on_a_course(tmp_path, tiny_config):
    """A policy can train on a course (segments of several terrains along x, the robot walking
    from one onto the next): the run keeps the course spec, and its episodes run on it."""
    out = tmp_path / "run"
    r = hexpipe("train", "--terrain", "course:low-grass,rocky:0.5", "--steps", "120", "--config",
                str(tiny_config), "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["terrain"] == "course:low-grass,rocky:0.5"
    assert cfg["resolved_env"]["terrain"] == "course:low-grass,rocky:0.5"
