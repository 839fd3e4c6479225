"""Labelled feature streams from sim rollouts: what the terrain classifier learns from.

Each episode runs the CPG env on one terrain under domain randomization and the robot's sensing
(sensor preset `robot`, servo bus `lx115200`: the same `SimRobot` + `ObservationPipeline` the
runtime's sim backend and the robot use) with one driver: a shipped policy (models/<terrain>)
or the open-loop CPG (zero action). Every driver walks every terrain, so the classifier cannot
learn "which policy drives" instead of "which ground". Each tick gives one feature row
(`hexpipe.runtime.terrain.feature_row`: observation, CPG phase, previous action, accelerometer),
the very row
`PolicySwitcher` builds on the robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hexpipe.runtime.terrain import N_FEATURES, PHASE_SLICE, cpg_phase_rad, feature_row

Driver = Callable[[np.ndarray], np.ndarray] | None  # None: open-loop CPG


@dataclass
class Episode:
    terrain: str
    driver: str
    seed: int
    features: np.ndarray  # (T, N_FEATURES) float32
    labels: np.ndarray  # (T,) int: the terrain under the robot at each row
    fell: bool = False
    extra: dict = field(default_factory=dict)


def env_config(terrain: str, episode_s: float, sensors: str = "robot",
               randomization: bool = True, base: dict | None = None) -> dict:
    """The env settings data collection uses: `base` (the drivers' env,
    `runtime.policy_set.base_env`: their action filter, attitude input, CPG and periods) on
    `terrain` with randomized (or nominal) physics and the robot's sensing."""
    from hexpipe.config import merge

    return merge(dict(base or {}), {
        "terrain": terrain, "episode_s": float(episode_s),
        "randomization": {"enabled": bool(randomization)},
        "sensors": {"preset": sensors, "bus": "lx115200", "lin_vel_source": "estimated"}})


def rollout(env, driver: Driver, seed: int, label: int, terrain_seed: int | None = None,
            label_fn: Callable[[dict], int] | None = None,
            positions: list | None = None, targets: list | None = None,
            joint_mapping=None, nominal_rate_cpm: float | None = None
            ) -> tuple[np.ndarray, np.ndarray, bool]:
    """One episode of `env` (a HexapodCPGEnv) with `driver`; (features, labels, fell).

    `label_fn(info)` gives a per-step label (a course); otherwise every row is `label`.
    `positions` (a list) gets the torso's x [m] at each row; `targets` (a list) the CPG's
    joint references (18,) [rad] in force at each row (the last command sent).
    `joint_mapping` (a CPG JointMapping): the driver's own gait shape for this episode, where
    it differs from the env's (`classify.train.driver_mappings`); `nominal_rate_cpm` the
    gait rate N0 it trained at, likewise (`classify.train.driver_rates`): the switcher runs
    each policy at its own N0, so the classifier must learn from that walk, not from the
    policy at the set's first policy's rate.
    """
    u = getattr(env, "unwrapped", env)
    options = {"terrain_seed": terrain_seed} if terrain_seed is not None else None
    obs, info = env.reset(seed=seed, options=options)
    if joint_mapping is not None:  # the robot starts from its keyframe: no reference sent yet
        u.cpg.set_mapping(joint_mapping)
    if nominal_rate_cpm is not None:  # `reset` put the env's gait rate back
        u.cpg.set_nominal_rate(nominal_rate_cpm)
    rows, labels = [], []
    prev = np.zeros(2, dtype=np.float32)
    zero = np.zeros(2, dtype=np.float32)
    current = label if label_fn is None else label_fn(info)
    fell = False
    for _ in range(u.max_steps):
        rows.append(feature_row(obs, cpg_phase_rad(u.cpg), prev, u.pipeline.accel))
        labels.append(current)
        if positions is not None:
            positions.append(float(u.data.qpos[0]))
        if targets is not None:
            targets.append(u.cpg.joint_targets().astype(np.float32))
        action = zero if driver is None else np.clip(
            np.asarray(driver(obs), dtype=np.float32).reshape(2), -1.0, 1.0)
        obs, _, term, trunc, info = env.step(action)
        prev = action
        if label_fn is not None:
            current = label_fn(info)
        if term:
            fell = True
            break
        if trunc:
            break
    feats = np.asarray(rows, dtype=np.float32).reshape(-1, N_FEATURES)
    return feats, np.asarray(labels, dtype=np.int64), fell


def windows(features: np.ndarray, labels: np.ndarray, window: int, stride: int,
            pure_only: bool = True, clear: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Windows (N, window, F) and their labels (the last row's); with `pure_only`, only
    windows whose rows all carry one label (and, given `clear` (T,) bool, are all clear of a
    course's transitions: `CourseLayout.clear_of_transitions`)."""
    n = len(features) - window + 1
    if n <= 0:
        return (np.zeros((0, window, features.shape[1]), np.float32),
                np.zeros(0, np.int64))
    starts = np.arange(0, n, stride)
    idx = starts[:, None] + np.arange(window)[None]
    lab = labels[idx]
    keep = (lab == lab[:, -1:]).all(axis=1) if pure_only else np.ones(len(starts), bool)
    if pure_only and clear is not None:
        keep &= np.asarray(clear, dtype=bool)[idx].all(axis=1)
    return features[idx[keep]], lab[keep, -1]


def boundary_windows(features: np.ndarray, labels: np.ndarray, window: int, stride: int,
                     min_new_frac: float) -> tuple[np.ndarray, np.ndarray]:
    """The windows `windows(pure_only=True)` leaves out: those across a real boundary (a
    course episode's rows carry two labels), labelled as the synthetic changes are: the newest
    row's terrain once it fills at least `min_new_frac` of the window, else the oldest row's.
    On a course they teach what a boundary really looks like (blended ground, the drag ramp)."""
    n = len(features) - window + 1
    if n <= 0:
        return (np.zeros((0, window, features.shape[1]), np.float32), np.zeros(0, np.int64))
    idx = np.arange(0, n, stride)[:, None] + np.arange(window)[None]
    lab = labels[idx]
    mixed = ~(lab == lab[:, -1:]).all(axis=1)
    lab = lab[mixed]
    new_share = (lab == lab[:, -1:]).mean(axis=1)
    y = np.where(new_share >= min_new_frac, lab[:, -1], lab[:, 0])
    return features[idx[mixed]], y.astype(np.int64)


def spliced_windows(episodes: list[Episode], window: int, count: int,
                    rng: np.random.Generator, min_new_frac: float) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Synthetic terrain changes: the tail of one terrain's stream followed by the head of
    another's, joined where their CPG phases match (the gait runs on through the change).

    The label is the new terrain once at least `min_new_frac` of the window is on it (the
    classifier learns to answer within that part of a window after a boundary), else the old.
    """
    by_label: dict[int, list[Episode]] = {}
    for ep in episodes:
        if len(ep.features) > 2 * window and (ep.labels == ep.labels[0]).all():
            by_label.setdefault(int(ep.labels[0]), []).append(ep)
    keys = sorted(by_label)
    if len(keys) < 2 or count <= 0:
        return np.zeros((0, window, N_FEATURES), np.float32), np.zeros(0, np.int64)
    xs = np.empty((count, window, N_FEATURES), np.float32)
    ys = np.empty(count, np.int64)
    ph = PHASE_SLICE  # sin, cos of the phase
    for k in range(count):
        a, b = rng.choice(keys, size=2, replace=False)
        ea = by_label[a][rng.integers(len(by_label[a]))]
        eb = by_label[b][rng.integers(len(by_label[b]))]
        new = int(rng.integers(1, window))  # rows on the new terrain
        i = int(rng.integers(window, len(ea.features) - 1))  # the change happens after row i
        old_part = ea.features[i - (window - new) + 1:i + 1]
        # the new stream's row that follows row i's phase best
        cand = np.arange(window, len(eb.features) - window)
        nxt = ea.features[min(i + 1, len(ea.features) - 1), ph]
        j = int(cand[np.argmax(eb.features[cand, ph] @ nxt)])
        xs[k, :window - new] = old_part
        xs[k, window - new:] = eb.features[j:j + new]
        ys[k] = b if new >= min_new_frac * window else a
    return xs, ys
