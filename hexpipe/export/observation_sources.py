"""Observations to check export parity on: random ones, and ones like the robot will see.

Parity on random inputs alone can miss a bug that only shows on realistic inputs (a folded
normalization, a saturated tanh), so export also checks "rollout" observations. Where they
come from is pluggable (`RolloutObs`), tried in this order when none is given:

1. `gymnasium.make("hexpipe/HexapodCPG-v0", terrain=...)` driven by the policy itself;
2. a recorded `rollout_obs.npy` (shape (N, 46)) in the model directory;
3. synthetic gait-like observations built from the layout and the config (last resort).

Every source says what it was, and the export report prints it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexpipe.control.observation import OBS_SIZE, build_observation
from hexpipe.errors import HexpipeError

ENV_ID = "hexpipe/HexapodCPG-v0"
RECORDED_OBS_NPY = "rollout_obs.npy"

# A source is an array, a path to an (N, 46) .npy, or a callable (n, rng) -> (N, 46) array.
RolloutObs = np.ndarray | str | Path | Callable[[int, np.random.Generator], np.ndarray] | None
ActFn = Callable[[np.ndarray], np.ndarray]  # obs (46,) -> action (2,)


@dataclass
class ObsBatch:
    """A batch of observations and a sentence about where they came from."""

    obs: np.ndarray  # (N, 46) float32
    kind: str  # "random", "env", "npy", "array", "callable", "synthetic_gait"
    detail: str


def check_obs_array(obs: np.ndarray, what: str) -> np.ndarray:
    """(N, 46) finite float32, or a HexpipeError naming `what`."""
    arr = np.asarray(obs)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != OBS_SIZE:
        raise HexpipeError(f"{what} has shape {tuple(np.shape(obs))}; expected (N, {OBS_SIZE})")
    if not np.all(np.isfinite(arr)):
        raise HexpipeError(f"{what} contains NaN or inf values")
    return arr.astype(np.float32)


def random_observations(n: int, rng: np.random.Generator) -> ObsBatch:
    """Half physically plausible states, half wide uniform noise (stresses saturation)."""
    n_plausible = n // 2
    quat = rng.normal(size=(n_plausible, 4))
    plausible = np.stack([
        build_observation(q, rng.normal(0.0, 0.3, 3), rng.normal(0.0, 1.0, 3),
                          rng.uniform(-1.5, 1.5, 18), rng.normal(0.0, 3.0, 18))
        for q in quat
    ]) if n_plausible else np.zeros((0, OBS_SIZE), np.float32)
    wide = rng.uniform(-5.0, 5.0, size=(n - n_plausible, OBS_SIZE)).astype(np.float32)
    return ObsBatch(np.concatenate([plausible, wide]).astype(np.float32), "random",
                    f"{n_plausible} plausible states (unit quaternion, joint angles in "
                    f"+-1.5 rad) + {n - n_plausible} uniform(-5, 5) vectors")


def env_rollout_observations(n: int, act_fn: ActFn, terrain: str | None,
                             seed: int) -> tuple[ObsBatch | None, str]:
    """Roll the policy out in the hexpipe env; (None, why) when the env is not available."""
    try:
        import gymnasium as gym
    except ImportError as exc:  # pragma: no cover - gymnasium is a dependency
        return None, f"gymnasium not importable ({exc})"
    import hexpipe.sim  # noqa: F401 - registers hexpipe/HexapodCPG-v0
    kwargs = {"terrain": terrain} if terrain else {}
    try:
        env = gym.make(ENV_ID, **kwargs)
    except Exception as exc:  # noqa: BLE001 - NameNotFound, no mujoco, bad terrain: fall back
        return None, f"{ENV_ID} unavailable ({type(exc).__name__}: {str(exc)[:120]})"
    rows = []
    try:
        obs, _ = env.reset(seed=seed)
        for _ in range(n):
            obs = np.asarray(obs, dtype=np.float32).reshape(-1)
            if obs.shape != (OBS_SIZE,):
                return None, f"{ENV_ID} gives observations of shape {obs.shape}"
            rows.append(obs)
            obs, _, terminated, truncated, _ = env.step(act_fn(obs))
            if terminated or truncated:
                obs, _ = env.reset()
    finally:
        env.close()
    where = f"terrain={terrain}" if terrain else "default terrain"
    return ObsBatch(np.stack(rows), "env",
                    f"{n} steps of {ENV_ID} ({where}) driven by the exported policy"), ""


def synthetic_gait_observations(n: int, rng: np.random.Generator, rate_cpm: float,
                                policy_dt_s: float) -> ObsBatch:
    """Gait-like states when no env and no recording exist: what the config describes.

    Tripod-phased joint sinusoids at the config's gait rate around a standing pose (velocities
    the exact derivative), a slightly rocking torso and ~0.1 m/s forward velocity: the value
    ranges a walking robot produces, not a physics rollout.
    """
    t_s = np.arange(n) * policy_dt_s
    omega = 2.0 * np.pi * rate_cpm / 60.0  # [rad/s]
    phase_leg = np.array([0.0, np.pi, np.pi, 0.0, 0.0, np.pi])  # tripod groups
    stand = np.tile([0.0, 0.35, -1.45], 6)  # [rad] hip, knee, ankle
    amp = np.tile([0.35, 0.25, 0.15], 6)  # [rad]
    phase = np.repeat(phase_leg, 3) + np.tile([0.0, np.pi / 2, np.pi / 2], 6)
    rows = []
    for t in t_s:
        arg = omega * t + phase
        roll, pitch = 0.03 * np.sin(omega * t), 0.02 * np.cos(2 * omega * t)  # [rad]
        quat = np.array([1.0, roll / 2, pitch / 2, 0.0])
        rows.append(build_observation(
            quat, [0.1 + rng.normal(0, 0.02), rng.normal(0, 0.02), rng.normal(0, 0.01)],
            [0.03 * omega * np.cos(omega * t), 0.0, rng.normal(0, 0.05)],
            stand + amp * np.sin(arg), amp * omega * np.cos(arg)))
    return ObsBatch(np.stack(rows), "synthetic_gait",
                    f"{n} synthetic tripod-gait states at N={rate_cpm:g} cycles/min, "
                    f"policy_dt={policy_dt_s:g} s (no env, no recording)")


def rollout_observations(source: RolloutObs, n: int, act_fn: ActFn, rng: np.random.Generator,
                         *, model_dir: Path | None, terrain: str | None, seed: int,
                         rate_cpm: float, policy_dt_s: float) -> tuple[ObsBatch, list[str]]:
    """Rollout observations from `source`, or by the fallback order above; plus notes."""
    notes: list[str] = []
    if isinstance(source, np.ndarray):
        obs = check_obs_array(source, "rollout_obs array")
        return ObsBatch(obs, "array", f"{len(obs)} observations passed by the caller"), notes
    if isinstance(source, (str, Path)):
        return load_recorded(Path(source)), notes
    if callable(source):
        obs = check_obs_array(source(n, rng), "rollout_obs callable result")
        name = getattr(source, "__name__", type(source).__name__)
        return ObsBatch(obs, "callable", f"{len(obs)} observations from {name}()"), notes
    batch, why = env_rollout_observations(n, act_fn, terrain, seed)
    if batch is not None:
        return batch, notes
    notes.append(f"env rollouts not used: {why}")
    if model_dir is not None and (model_dir / RECORDED_OBS_NPY).is_file():
        return load_recorded(model_dir / RECORDED_OBS_NPY), notes
    notes.append(f"no recorded {RECORDED_OBS_NPY} beside the model")
    return synthetic_gait_observations(n, rng, rate_cpm, policy_dt_s), notes


def load_recorded(path: Path) -> ObsBatch:
    """A recorded (N, 46) .npy of observations."""
    if not path.is_file():
        raise HexpipeError(f"rollout observations {path} do not exist; record them as an "
                           f"(N, {OBS_SIZE}) .npy or omit the option")
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise HexpipeError(f"{path} is not a readable .npy ({exc})") from None
    obs = check_obs_array(arr, str(path))
    return ObsBatch(obs, "npy", f"{len(obs)} recorded observations from {path}")

