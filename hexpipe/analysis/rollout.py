"""Run episodes of a policy (SB3 zip, model dir, ONNX, or the open-loop CPG) and record them.

Used by `hexpipe eval`; each episode becomes an `analysis.Trajectory` (ground truth at the policy
rate) that `analysis.metrics` scores with the paper's metrics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexpipe.control.action_mapping import ActionMapping, HeadingHold
from hexpipe.errors import HexpipeError
from hexpipe.hashing import sha256_file

Policy = Callable[[np.ndarray], np.ndarray]


@dataclass
class LoadedPolicy:
    act: Policy | None  # None: open loop (zero action)
    source: str
    controller: str  # "cpg" or "joints"
    env_config: dict  # env settings the policy was trained with ({} when unknown)
    sha256: str | None = None
    # terrain seeds of the training's periodic evaluation, which chose best_model.zip (() when
    # unknown): `hexpipe eval` on any of them scores the checkpoint on ground it was picked on
    validation_terrain_seeds: tuple[int, ...] = ()


def validation_seeds(config: dict) -> tuple[int, ...]:
    """The terrain seeds a training config's periodic evaluation ran on (eval_seed_base + k for
    k < eval_episodes); () for a config without them (not a training config)."""
    base, n = config.get("eval_seed_base"), config.get("eval_episodes")
    if not isinstance(base, int) or not isinstance(n, int):
        return ()
    return tuple(range(base, base + n))


def _model_dir_files(path: Path) -> tuple[Path, dict]:
    from hexpipe.config import load_yaml

    for name in ("policy.zip", "best_model.zip", "model.zip"):
        if (path / name).is_file():
            zip_path = path / name
            break
    else:
        raise HexpipeError(f"'{path}' holds no policy.zip / best_model.zip / model.zip; pass a "
                           "model directory, an SB3 zip or a policy.onnx")
    config = load_yaml(path / "config.yaml") if (path / "config.yaml").is_file() else {}
    return zip_path, config


def load_policy(path: str | Path | None) -> LoadedPolicy:
    """A model directory, an SB3 .zip, a .onnx file, or None for the open-loop CPG."""
    if path is None:
        return LoadedPolicy(None, "open-loop", "cpg", {})
    path = Path(path)
    if not path.exists():
        raise HexpipeError(f"policy '{path}' does not exist; pass a model directory, an SB3 zip "
                           "or a policy.onnx")
    if path.suffix == ".onnx":
        from hexpipe.runtime.policy import OnnxPolicy

        policy = OnnxPolicy(path)
        meta = policy.metadata
        train_cfg = meta.get("hexpipe.config") or {}
        env = train_cfg.get("resolved_env") or {}
        return LoadedPolicy(HeadingHold.wrap(policy, policy.spec.action_mapping), str(path),
                            "cpg", env, sha256_file(path), validation_seeds(train_cfg))
    config: dict = {}
    zip_path = path
    if path.is_dir():
        zip_path, config = _model_dir_files(path)
    elif (path.parent / "config.yaml").is_file():
        from hexpipe.config import load_yaml

        config = load_yaml(path.parent / "config.yaml")
    model = _load_sb3(zip_path)

    def act(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return action

    env = config.get("resolved_env") or config.get("env") or {}
    controller = config.get("controller") or ("joints" if model.action_space.shape[0] == 18
                                              else "cpg")
    if controller == "cpg":  # the heading hold set after training (config.yaml's env)
        gain = float((env.get("action_mapping") or {}).get("heading_gain", 0.0))
        act = HeadingHold.wrap(act, ActionMapping(heading_gain=gain))
    return LoadedPolicy(act, str(zip_path), controller, env, sha256_file(zip_path),
                        validation_seeds(config))


def _load_sb3(zip_path: Path):
    import zipfile

    from stable_baselines3 import PPO, SAC

    if not zipfile.is_zipfile(zip_path):
        raise HexpipeError(f"'{zip_path}' is not a zip file (not an SB3 model)")
    with zipfile.ZipFile(zip_path) as archive:
        if "data" not in archive.namelist():
            raise HexpipeError(f"'{zip_path}' is a zip but not an SB3 model (no 'data' entry)")
        data = archive.read("data").decode(errors="replace")
    if '"sb3_contrib.crossq' in data:
        try:
            from sb3_contrib import CrossQ
        except ImportError:
            raise HexpipeError(f"'{zip_path}' is a CrossQ model, which needs sb3-contrib: "
                               "pip install 'hexpipe[train]'") from None
        return CrossQ.load(str(zip_path), device="cpu", custom_objects={"buffer_size": 1})
    cls = PPO if '"stable_baselines3.ppo' in data else SAC
    return cls.load(str(zip_path), device="cpu")


def run_episode(env, policy: LoadedPolicy, seed: int, terrain_seed: int | None, params=None,
                start: str | None = None, video=None):
    """One deterministic episode; returns an analysis.Trajectory at the policy rate.
    `params`: a fixed physical parameter set for the episode (None: the env's own);
    `start`: "walking" | "standing" (None: the env's own choice); `video`: an
    `analysis.video.EpisodeVideo` that renders the episode (it reads the sim, changes nothing)."""
    from hexpipe.analysis.trajectory import from_truth_samples
    from hexpipe.guards import check_physics

    options = {"terrain_seed": terrain_seed}
    if params is not None:
        options["params"] = params
    if start is not None:
        options["start"] = start
    obs, _ = env.reset(seed=seed, options=options)
    u = env.unwrapped
    samples = [u.truth()]
    rewards = [0.0]
    if video is not None:
        video.begin(env, f"seed {terrain_seed}")
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    done, info = False, {"fell": False}
    while not done:
        action = zero if policy.act is None else policy.act(obs)
        obs, reward, term, trunc, info = env.step(action)
        check_physics(u.model, u.data, "eval episode")
        samples.append(u.truth())
        rewards.append(float(reward))
        done = term or trunc
        if video is not None:
            video.step(env)

    return from_truth_samples(samples, rewards, info["fell"], u.model,
                              {"seed": seed, "terrain_seed": terrain_seed})


def heightmap(model) -> tuple[np.ndarray, tuple[float, float, float, float]] | None:
    """Heights [m] (rows along y from ymin) and extent of the scene's heightfield, if any
    (the first one: a single terrain has one; a course has one per segment, see
    `analysis.course.hfield_pieces`)."""
    from hexpipe.analysis.course import hfield_pieces

    pieces = hfield_pieces(model)
    return pieces[0] if pieces else None
