"""SAC / PPO / CrossQ training on the hexpipe envs with checkpoints, evaluation, resume and progress.

Run directory layout:
    config.yaml              resolved TrainConfig (+ env config) that produced everything here
    progress.csv             one row per training episode (env_steps, wall_s, episode_reward,
                             episode_length, forward_speed, eval_reward = latest eval), from
                             SB3's Monitor episode info
    evaluations.csv          one row per evaluation (validation terrain seeds, deterministic)
    tb/run_<n>/              SB3's logger, `configure(..., ["csv", "tensorboard"])`, one folder
                             per training session (run_1; each --resume the next: SB3's CSV
                             writer cannot append): TensorBoard events and SB3's own
                             progress.csv (train/*, rollout/*, time/*, eval/*, reward/<term>)
    checkpoint/model.zip     latest checkpoint; checkpoint/replay_buffer.npz (SAC, CrossQ);
    checkpoint/state.json    num_timesteps, wall time, best eval, first success step
    best_model.zip           best deterministic eval reward so far
    model.zip                the final model
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.config import dump_yaml, from_dict, merge, to_dict
from hexpipe.errors import HexpipeError
from hexpipe.learn.config import TrainConfig
from hexpipe.learn.evaluation import (  # noqa: F401 - re-exported
    EVAL_FIELDS,
    PROGRESS_FIELDS,
    append_csv,
    evaluate,
)


def env_config_dict(cfg: TrainConfig, evaluation: bool = False) -> dict:
    env = merge({"terrain": cfg.terrain}, cfg.env)
    if evaluation:  # nominal physics, fixed validation terrain seeds (passed at reset)
        env = merge(env, {"randomization": {"enabled": False},
                          "episode_s": cfg.eval_episode_s})
    return env


def make_env(cfg: TrainConfig, evaluation: bool = False, heading_hold: bool = True):
    """The training (or the trainer's evaluation) env of `cfg`, with the heading hold of
    `env.action_mapping.heading_gain` in the loop unless `heading_hold` is False (the open-loop
    baseline: the plain CPG), and `cfg.handover`'s starts on training episodes only (not on
    the evaluation's, which the baseline runs too)."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import hexpipe.sim  # noqa: F401  (registers the env ids)
    from hexpipe.learn.wrappers import EpisodeSpeed, HeadingHoldInLoop
    from hexpipe.sim.env import resolve_config

    env_cfg = env_config_dict(cfg, evaluation)
    resolved = resolve_config(env_cfg)
    steps = int(round(resolved.episode_s / resolved.control.policy_dt_s))
    env = gym.make(cfg.env_id, config=env_cfg, max_episode_steps=steps)
    if cfg.handover.enabled and not evaluation:  # training episodes only
        from hexpipe.control.policy_spec import PolicySpec
        from hexpipe.learn.handover import HandoverStart

        env = HandoverStart(env, cfg.handover, PolicySpec.from_env(to_dict(resolved))[0])
    env = EpisodeSpeed(env)  # outside the handover: the agent's own part of the episode
    if heading_hold and resolved.action_mapping.heading_gain > 0:  # cpg only: resolve_train_config
        from hexpipe.control.action_mapping import ActionMapping

        env = HeadingHoldInLoop(env, ActionMapping(
            heading_gain=resolved.action_mapping.heading_gain))
    # SB3's Monitor: info["episode"] = {r, l, t, episode_forward_speed} at each episode's end
    # (progress.csv and SB3's rollout/ep_rew_mean read it).
    return Monitor(env, info_keywords=EPISODE_INFO_KEYWORDS)


EPISODE_INFO_KEYWORDS = ("episode_forward_speed",)


def session_log_dir(tb_root: Path) -> Path:
    """tb/run_<n>: the next free run number (SB3's numbering of tensorboard runs)."""
    from stable_baselines3.common.utils import get_latest_run_id

    return Path(tb_root) / f"run_{get_latest_run_id(str(tb_root), 'run') + 1}"


def _build_model(cfg: TrainConfig, vec_env):
    # No tensorboard_log: the trainer sets SB3's logger itself (Trainer.run).
    from stable_baselines3 import PPO, SAC

    if cfg.algo == "sac":
        s = cfg.sac
        return SAC("MlpPolicy", vec_env, learning_rate=s.learning_rate, batch_size=s.batch_size,
                   buffer_size=min(s.buffer_size, max(cfg.steps, 1)), gamma=s.gamma, tau=s.tau,
                   ent_coef=s.ent_coef, learning_starts=s.learning_starts,
                   train_freq=s.train_freq, gradient_steps=s.gradient_steps,
                   policy_kwargs={"net_arch": list(s.net_arch)}, seed=cfg.seed, verbose=0,
                   device="cpu")
    if cfg.algo == "crossq":
        from sb3_contrib import CrossQ

        c = cfg.crossq
        return CrossQ("MlpPolicy", vec_env, learning_rate=c.learning_rate,
                      batch_size=c.batch_size, buffer_size=min(c.buffer_size, max(cfg.steps, 1)),
                      gamma=c.gamma, ent_coef=c.ent_coef, policy_delay=c.policy_delay,
                      learning_starts=c.learning_starts, train_freq=c.train_freq,
                      gradient_steps=c.gradient_steps,
                      policy_kwargs={"net_arch": {"pi": list(c.actor_net_arch),
                                                  "qf": list(c.critic_net_arch)}},
                      seed=cfg.seed, verbose=0, device="cpu")
    p = cfg.ppo
    return PPO("MlpPolicy", vec_env, learning_rate=p.learning_rate, n_steps=p.n_steps,
               batch_size=p.batch_size, n_epochs=p.n_epochs, gamma=p.gamma,
               gae_lambda=p.gae_lambda, clip_range=p.clip_range, ent_coef=p.ent_coef,
               policy_kwargs={"net_arch": list(p.net_arch)}, seed=cfg.seed, verbose=0,
               device="cpu")


def _load_model(cfg: TrainConfig, path: Path, vec_env):
    from stable_baselines3 import PPO, SAC

    if cfg.algo == "crossq":
        from sb3_contrib import CrossQ

        cls = CrossQ
    else:
        cls = SAC if cfg.algo == "sac" else PPO
    return cls.load(str(path), env=vec_env, device="cpu")



def init_source(path: str | Path) -> Path:
    """The SB3 zip behind `--init-from PATH`: a model folder (policy.zip), a run folder
    (best_model.zip, else model.zip) or a zip; one line when there is none."""
    path = Path(path)
    if path.is_dir():
        for name in ("policy.zip", "best_model.zip", "model.zip"):
            if (path / name).is_file():
                return path / name
        raise HexpipeError(f"--init-from {path} holds no policy.zip, best_model.zip or "
                           "model.zip; give a model folder, a run folder or an SB3 zip")
    if not path.is_file():
        raise HexpipeError(f"--init-from {path} does not exist; give a model folder (e.g. "
                           "models/rocky), a run folder or an SB3 zip")
    return path


def init_weights(model, cfg: TrainConfig, vec_env) -> None:
    """Copy the policy (actor, critics, their targets) and the entropy coefficient of
    `cfg.init_from` into the freshly built `model`: fine-tuning under a changed env (a new gait
    shape, a calibrated robot) keeps what the policy learned; the replay buffer and the
    optimizers start empty. The spaces and network sizes must match; one line if not."""
    from hexpipe.hashing import sha256_file

    src_path = init_source(cfg.init_from)
    if cfg.init_from_sha256 and sha256_file(src_path) != cfg.init_from_sha256:
        raise HexpipeError(f"--init-from {src_path} is not the file this run's config pins "
                           f"(init_from_sha256 {cfg.init_from_sha256[:12]}...)")
    try:
        src = _load_model(cfg, src_path, None)
    except (ValueError, KeyError, RuntimeError, OSError) as exc:
        raise HexpipeError(f"--init-from {src_path} is not a {cfg.algo.upper()} model this "
                           f"hexpipe can load ({type(exc).__name__}: {exc})") from None
    for what in ("observation_space", "action_space"):
        if getattr(src, what) != getattr(vec_env, what):
            raise HexpipeError(f"--init-from {src_path} has {what} {getattr(src, what)} but "
                               f"this env has {getattr(vec_env, what)}; fine-tune a policy of "
                               "the same controller and observation")
    try:
        model.policy.load_state_dict(src.policy.state_dict())
    except RuntimeError as exc:
        raise HexpipeError(f"--init-from {src_path}: its network does not match this config's "
                           f"net_arch ({str(exc).splitlines()[0]})") from None
    # A learned temperature (ent_coef "auto") is carried over; a fixed one (e.g. "0.002": SB3
    # keeps log_ent_coef None) is the new config's own choice.
    if (getattr(src, "log_ent_coef", None) is not None
            and getattr(model, "log_ent_coef", None) is not None):
        import torch

        with torch.no_grad():
            model.log_ent_coef.copy_(src.log_ent_coef)


def stored_timesteps(model) -> int:
    """The step count the replay buffer agrees with. SB3 counts a step (`num_timesteps +=`)
    before it stores that step's transition, and callbacks -- our periodic checkpoints, and so
    a Ctrl-C that lands in one -- run in between: a checkpoint taken there would claim a step
    whose transition the buffer lacks, and a resumed run would be one transition short."""
    n = int(model.num_timesteps)
    buf = getattr(model, "replay_buffer", None)
    k = int(getattr(model, "n_envs", 1) or 1)
    if buf is None or n < k or n % k:
        return n
    size = int(buf.buffer_size)
    if buf.pos % size == (n // k) % size:  # every counted step is stored
        return n
    if buf.pos % size == (n // k - 1) % size:  # the last counted step is not stored yet
        return n - k
    return n

class OpenLoopCPG:
    """The baseline every policy must beat: the CPG with zero action (SB3 predict API)."""

    def predict(self, obs, deterministic: bool = True):
        return np.zeros(2, dtype=np.float32), None


def open_loop_baseline(cfg: TrainConfig) -> dict:
    env = make_env(replace(cfg, controller="cpg"), evaluation=True, heading_hold=False)
    try:
        return evaluate(OpenLoopCPG(), env, cfg)
    finally:
        env.close()


def default_run_dir(cfg: TrainConfig, root: Path = Path("runs")) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return root / f"{cfg.terrain}-{cfg.algo}-{cfg.controller}-s{cfg.seed}-{stamp}"


def resolve_train_config(overrides: dict, config_file: dict | None = None) -> TrainConfig:
    data = merge(config_file or {}, {k: v for k, v in overrides.items() if v is not None})
    cfg = from_dict(TrainConfig, data, "train config")
    # Validate the env part now (unknown keys -> one-line error before any work).
    from hexpipe.sim.env import resolve_config

    env = resolve_config(env_config_dict(cfg))
    if env.action_mapping.heading_gain > 0 and cfg.controller != "cpg":
        raise HexpipeError("env.action_mapping.heading_gain steers the CPG's a1; the "
                           f"'{cfg.controller}' controller has none: drop it or set 0")
    if env.action_mapping.start_gate_radius > 0 and cfg.controller != "cpg":
        raise HexpipeError("env.action_mapping.start_gate_radius holds the CPG's command at a "
                           f"standing start; the '{cfg.controller}' controller has none: drop "
                           "it or set 0")
    if cfg.handover.enabled and cfg.controller != "cpg":
        raise HexpipeError("handover starts hand a CPG over between policies; the "
                           f"'{cfg.controller}' controller has none: drop handover")
    from hexpipe.learn.handover import resolve_handover

    cfg = replace(cfg, handover=resolve_handover(cfg.handover))
    from hexpipe.terrain.course import is_course, parse_course_spec
    from hexpipe.terrain.names import resolve_name

    # A course (segments of several terrains along x) trains a policy that walks what a late
    # switch hands it; its spec is checked now, so a bad one is one line before any work.
    if is_course(cfg.terrain):
        parse_course_spec(cfg.terrain)
        return cfg
    return replace(cfg, terrain=resolve_name(cfg.terrain))


class Trainer:
    """One training run in `run_dir` (new, or resumed from its checkpoint)."""

    def __init__(self, cfg: TrainConfig, run_dir: Path, resume: bool = False) -> None:
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.resume = resume
        self.ckpt_dir = self.run_dir / "checkpoint"
        self.state = {"num_timesteps": 0, "wall_s": 0.0, "best_eval_reward": -np.inf,
                      "open_loop_eval": None,
                      "first_success_step": None, "first_success_wall_s": None,
                      "last_eval_reward": None}

    @classmethod
    def from_run_dir(cls, run_dir: Path) -> Trainer:
        run_dir = Path(run_dir)
        cfg_path = run_dir / "config.yaml"
        if not cfg_path.is_file() or not (run_dir / "checkpoint" / "model.zip").is_file():
            raise HexpipeError(f"'{run_dir}' is not a resumable run (needs config.yaml and "
                               "checkpoint/model.zip); start a new run without --resume")
        from hexpipe.config import load_yaml

        data = load_yaml(cfg_path)
        data.pop("hexpipe_version", None)
        data.pop("resolved_env", None)
        from hexpipe.learn.handover import resolve_handover

        cfg = from_dict(TrainConfig, data, str(cfg_path))
        # the leading policies the run started with, unchanged (their pinned sha256)
        return cls(replace(cfg, handover=resolve_handover(cfg.handover)), run_dir, resume=True)

    # ---- persistence ---------------------------------------------------------------------
    def _write_config(self) -> None:
        import hexpipe
        from hexpipe.sim.env import resolve_config

        data = to_dict(self.cfg)
        data["resolved_env"] = to_dict(resolve_config(env_config_dict(self.cfg)))
        data["hexpipe_version"] = hexpipe.__version__
        dump_yaml(data, self.run_dir / "config.yaml")

    def save_checkpoint(self, model) -> None:
        from hexpipe.learn.replay_io import save_buffer

        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        tmp = self.ckpt_dir / "model.tmp.zip"
        counted = model.num_timesteps
        model.num_timesteps = steps = stored_timesteps(model)
        try:
            model.save(str(tmp))
        finally:
            model.num_timesteps = counted  # the live run goes on with SB3's own count
        tmp.replace(self.ckpt_dir / "model.zip")
        if self.cfg.keep_snapshots:
            snaps = self.run_dir / "snapshots"
            snaps.mkdir(exist_ok=True)
            # named by the callback's step count (the eval rows' steps; the zip inside keeps
            # the buffer-consistent count, `stored_timesteps`)
            part = snaps / f"model_{counted}.tmp.zip"
            shutil.copyfile(self.ckpt_dir / "model.zip", part)
            part.replace(snaps / f"model_{counted}.zip")
        if getattr(model, "replay_buffer", None) is not None:
            save_buffer(model.replay_buffer, self.ckpt_dir / "replay_buffer.npz")
        self.state["num_timesteps"] = steps
        state = {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                 for k, v in self.state.items()}
        (self.ckpt_dir / "state.json").write_text(jsonio.dumps(state, indent=2))

    def _load_state(self) -> None:
        path = self.ckpt_dir / "state.json"
        if path.is_file():
            saved = json.loads(path.read_text())
            self.state.update({k: v for k, v in saved.items() if v is not None})

    # ---- the run -------------------------------------------------------------------------
    def run(self, progress: bool = True) -> dict:
        import torch
        from stable_baselines3.common.logger import configure
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

        from hexpipe.learn.callbacks import TrainClock, training_callbacks

        torch.set_num_threads(self.cfg.torch_threads)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if not self.resume:
            self._write_config()
        cfg = self.cfg
        factories = [lambda: make_env(cfg) for _ in range(cfg.n_envs)]
        vec_env = (SubprocVecEnv(factories) if cfg.n_envs > 1 else DummyVecEnv(factories))
        vec_env.seed(cfg.seed)
        eval_env = make_env(cfg, evaluation=True)
        if self.resume:
            self._load_state()
            model = _load_model(cfg, self.ckpt_dir / "model.zip", vec_env)
            buffer_path = self.ckpt_dir / "replay_buffer.npz"
            if getattr(model, "replay_buffer", None) is not None and buffer_path.is_file():
                from hexpipe.learn.replay_io import load_buffer

                load_buffer(model.replay_buffer, buffer_path)
        else:
            model = _build_model(cfg, vec_env)
            if cfg.init_from is not None:
                init_weights(model, cfg, vec_env)
        if self.state.get("open_loop_eval") is None:
            self.state["open_loop_eval"] = open_loop_baseline(cfg)
        model.set_logger(configure(str(session_log_dir(self.run_dir / "tb")),
                                   ["csv", "tensorboard"]))
        done_steps = int(model.num_timesteps)
        remaining = cfg.steps - done_steps
        clock = TrainClock(self.state.get("wall_s") or 0.0, done_steps)
        callback, bar = training_callbacks(self, eval_env, clock, progress=progress)
        from hexpipe import guards

        guards.route_mujoco_warnings()
        interrupted = False
        try:
            # Wall-clock guard: 10 min + 0.25 s per env step (~10x what 2 cores need).
            with guards.wall_limit(600 + 0.25 * max(remaining, 0),
                                   f"training of {remaining} steps ran past its limit (10 min "
                                   "+ 0.25 s per step); the checkpoint was saved"):
                if remaining > 0:
                    model.learn(total_timesteps=remaining, callback=callback,
                                reset_num_timesteps=not self.resume,
                                progress_bar=False)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
            self.state["wall_s"] = clock.wall_s()
            self.save_checkpoint(model)
            vec_env.close()
            eval_env.close()
        if interrupted:
            from hexpipe.errors import UserInterrupted

            raise UserInterrupted(f"interrupted at {self.state['num_timesteps']} steps; checkpoint "
                                  f"saved. Continue with: hexpipe train --resume {self.run_dir}")
        model.save(str(self.run_dir / "model.zip"))
        summary = {"run_dir": str(self.run_dir), "num_timesteps": int(model.num_timesteps),
                   **{k: v for k, v in self.state.items() if k != "num_timesteps"}}
        (self.run_dir / "summary.json").write_text(jsonio.dumps(summary, indent=2, default=float))
        return summary
