"""Episodes on a course (hexpipe.terrain.course): the rollout with per-step terrain labels and
active policy, metrics per segment, boundary-crossing times, and the path coloured by segment
or by active policy.

What drives an episode is an *action source*: anything with `reset(info)` and
`act(obs, info) -> (action, active_name)`. `SinglePolicy` is one policy (or the open-loop CPG)
and reports its own name every step; a terrain-classifier switcher reports whichever policy it
has active, and may expose `episode_log() -> dict[str, list]` (e.g. predicted labels and
probabilities per step), which the episode keeps in `extra`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from hexpipe.analysis.trajectory import Trajectory, from_truth_samples


class ActionSource(Protocol):
    def reset(self, info: dict) -> None: ...

    def act(self, obs: np.ndarray, info: dict) -> tuple[np.ndarray, str]: ...


class SinglePolicy:
    """One policy for the whole episode (`loaded.act` None: the open-loop CPG, zero action)."""

    def __init__(self, loaded, name: str, action_shape: tuple[int, ...]) -> None:
        self.loaded = loaded
        self.name = name
        self._zero = np.zeros(action_shape, dtype=np.float32)

    def reset(self, info: dict) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict) -> tuple[np.ndarray, str]:
        if self.loaded.act is None:
            return self._zero, self.name
        return self.loaded.act(obs), self.name


@dataclass
class CourseEpisode:
    """One episode: the trajectory (policy rate, sample 0 at reset) and per-sample series."""

    traj: Trajectory
    labels: list[str | None]  # ground-truth terrain under the torso at each sample
    segments: np.ndarray  # (N,) course segment index at each sample
    active: list[str]  # policy whose action led to each sample (sample 0: the first one)
    extra: dict = field(default_factory=dict)  # the source's own per-step log, if any
    finished: bool = False  # the torso reached the finish line (FINISH_MARGIN_M before the end)


# The episode ends (a success, not a fall) once the torso is this close to the course's far
# end: a robot faster than the target speed would otherwise walk off the heightfield's edge
# before the default episode length (sized for the target speed) runs out, and that read as
# a fall on the last segment.
FINISH_MARGIN_M = 0.5


def run_course_episode(env, source: ActionSource, seed: int, terrain_seed: int | None,
                       params=None) -> CourseEpisode:
    """One deterministic episode on a course env driven by `source` (until the episode's end,
    a fall, or the finish line: FINISH_MARGIN_M before the course's far end)."""
    from hexpipe.guards import check_physics

    options = {"terrain_seed": terrain_seed}
    if params is not None:
        options["params"] = params
    obs, info = env.reset(seed=seed, options=options)
    u = env.unwrapped
    source.reset(info)
    samples, rewards = [u.truth()], [0.0]
    labels, segments, active = [info.get("terrain_label")], [info.get("segment")], []
    course = getattr(u.robot, "course", None)
    finish_x = np.inf if course is None else float(course.end_m[-1]) - FINISH_MARGIN_M
    done, fell, finished = False, False, False
    while not done:
        action, name = source.act(obs, info)
        active.append(str(name))
        obs, reward, term, trunc, info = env.step(action)
        check_physics(u.model, u.data, "eval episode")
        samples.append(u.truth())
        rewards.append(float(reward))
        labels.append(info.get("terrain_label"))
        segments.append(info.get("segment"))
        fell = bool(info.get("fell", False))
        finished = not fell and float(u.data.qpos[0]) >= finish_x
        done = term or trunc or finished
    active.insert(0, active[0] if active else "")

    traj = from_truth_samples(samples, rewards, fell, u.model,
                              {"seed": seed, "terrain_seed": terrain_seed})
    log = getattr(source, "episode_log", None)
    return CourseEpisode(traj=traj, labels=labels,
                         segments=np.array([-1 if s is None else s for s in segments]),
                         active=active, extra=log() if callable(log) else {},
                         finished=finished)


# ---- metrics ----------------------------------------------------------------------------------
def segment_metrics(ep: CourseEpisode, layout) -> list[dict]:
    """Per segment: steps and time spent in it, x distance covered in it and the speed that
    gives, reward (sum and per second), whether the episode fell there, and which policies were
    active there (share of its steps). A step counts for the segment its end position lies in."""
    x = ep.traj.pos_world_m[:, 0]
    dt = np.diff(ep.traj.t_s)
    dx = np.diff(x)
    seg = ep.segments[1:]
    reward = ep.traj.reward[1:] if ep.traj.reward is not None else np.zeros(len(dt))
    out = []
    for k, label in enumerate(layout.labels):
        mask = seg == k
        time_s = float(dt[mask].sum())
        names = [a for a, m in zip(ep.active[1:], mask) if m]
        share = {n: names.count(n) / len(names) for n in sorted(set(names))} if names else {}
        out.append({
            "index": k, "label": label, "reached": bool(mask.any()),
            "steps": int(mask.sum()), "time_s": time_s,
            "distance_m": float(dx[mask].sum()),
            "mean_forward_speed": float(dx[mask].sum() / time_s) if time_s > 0 else None,
            "reward": float(reward[mask].sum()),
            "reward_per_s": float(reward[mask].sum() / time_s) if time_s > 0 else None,
            "falls": int(bool(ep.traj.fell) and int(ep.segments[-1]) == k),
            "active_share": share,
        })
    return out


def boundary_crossings(ep: CourseEpisode, layout) -> list[dict]:
    """Each boundary: the first time [s since reset] the torso's x reached it (None: never)."""
    t = ep.traj.t_s - ep.traj.t_s[0]
    x = ep.traj.pos_world_m[:, 0]
    out = []
    for k, b in enumerate(layout.boundaries_m, start=1):
        hit = np.flatnonzero(x >= b)
        out.append({"boundary": k, "x_m": float(b), "from": layout.labels[k - 1],
                    "to": layout.labels[k], "t_s": float(t[hit[0]]) if len(hit) else None})
    return out


def aggregate_segments(per_episode: list[list[dict]]) -> list[dict]:
    """Segment metrics over episodes: means over the episodes that reached the segment, falls
    summed, `reached` counted."""
    if not per_episode:
        return []
    out = []
    for k in range(len(per_episode[0])):
        rows = [ep[k] for ep in per_episode]
        hit = [r for r in rows if r["reached"]]

        def mean(key: str, rows=hit):
            vals = [r[key] for r in rows if r[key] is not None]
            return float(np.mean(vals)) if vals else None

        out.append({"index": k, "label": rows[0]["label"], "reached": len(hit),
                    "episodes": len(rows), "time_s": mean("time_s"),
                    "distance_m": mean("distance_m"),
                    "mean_forward_speed": mean("mean_forward_speed"),
                    "reward": mean("reward"), "reward_per_s": mean("reward_per_s"),
                    "falls": int(sum(r["falls"] for r in rows))})
    return out


def aggregate_crossings(per_episode: list[list[dict]]) -> list[dict]:
    if not per_episode:
        return []
    out = []
    for k in range(len(per_episode[0])):
        rows = [ep[k] for ep in per_episode]
        times = [r["t_s"] for r in rows if r["t_s"] is not None]
        out.append({**{key: rows[0][key] for key in ("boundary", "x_m", "from", "to")},
                    "crossed": len(times), "episodes": len(rows),
                    "mean_t_s": float(np.mean(times)) if times else None})
    return out


def paired_gain_ci(rewards: Sequence[float], reference: Sequence[float], level: float = 0.95,
                   n_resamples: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """(low, high) [%]: a confidence interval of mean(rewards) / mean(reference) - 1, from a
    paired percentile bootstrap over the episodes (scipy.stats.bootstrap). Paired because the
    rows of a course report run the same terrain seeds: a hard seed is hard for every
    controller, so resampling the seeds jointly keeps that out of the interval. Why: one
    10-episode row against a 10 % threshold needs its noise beside it."""
    from scipy.stats import bootstrap

    a = np.asarray(rewards, dtype=float)
    b = np.asarray(reference, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or len(a) < 2:
        raise ValueError("paired_gain_ci needs two equally long 1-D reward series, >= 2 each "
                         f"(got {a.shape} and {b.shape})")
    # percentile, not BCa: BCa is undefined when every resample gives one value (a row that
    # is its reference times a constant), and at 10 episodes neither is more than a guide
    res = bootstrap((a, b), lambda x, y: (np.mean(x) / np.mean(y) - 1.0) * 100.0, paired=True,
                    vectorized=False, confidence_level=level, n_resamples=n_resamples,
                    method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


# ---- plots ------------------------------------------------------------------------------------
def hfield_pieces(model) -> list[tuple[np.ndarray, tuple[float, float, float, float]]]:
    """Every heightfield geom of the scene: heights [m] (rows from ymin) and extent."""
    import mujoco

    out = []
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_HFIELD:
            continue
        h = model.geom_dataid[g]
        nrow, ncol = model.hfield_nrow[h], model.hfield_ncol[h]
        adr = model.hfield_adr[h]
        sx, sy, sz, _ = model.hfield_size[h]
        data = model.hfield_data[adr: adr + nrow * ncol].reshape(nrow, ncol)
        cx, cy, cz = model.geom_pos[g]
        out.append((data * sz + cz, (cx - sx, cx + sx, cy - sy, cy + sy)))
    return out


def plot_course_path(episodes: Sequence[CourseEpisode], layout, path: str | Path,
                     color_by: str = "segment", pieces=None, title: str | None = None) -> Path:
    """Top view of the torso paths over the course, each point coloured by the segment it is
    in (`color_by="segment"`) or by the policy active there (`color_by="active"`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from hexpipe.terrain.course_preview import segment_color

    fig = Figure(figsize=(12, 5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    x0, x1 = layout.begin_m[0], layout.end_m[-1]
    y0, y1 = -1.0, 1.0
    if pieces:
        lo = min(float(p[0].min()) for p in pieces)
        hi = max(float(p[0].max()) for p in pieces)
        for heights, ext in pieces:
            ax.imshow(heights, origin="lower", extent=ext, cmap="gray", vmin=lo, vmax=hi,
                      alpha=0.6, interpolation="nearest", aspect="auto")
        y0, y1 = pieces[0][1][2], pieces[0][1][3]
    for k, label in enumerate(layout.labels):
        ax.axvspan(layout.begin_m[k], layout.end_m[k], color=segment_color(label, k),
                   alpha=0.18, lw=0)
        ax.text((layout.begin_m[k] + layout.end_m[k]) / 2, y1 - 0.04 * (y1 - y0),
                f"{k}: {label}", ha="center", va="top", fontsize=9, fontweight="bold")
        if k > 0:
            ax.axvline(layout.begin_m[k], color="k", lw=1, ls="--")
    if color_by == "segment":
        names = list(dict.fromkeys(layout.labels))
        colors = {n: segment_color(n, i) for i, n in enumerate(names)}
    elif color_by == "active":
        names = list(dict.fromkeys(a for ep in episodes for a in ep.active))
        from matplotlib import colormaps

        cmap = colormaps["tab10"]
        colors = {n: cmap(i % 10) for i, n in enumerate(names)}
    else:
        raise ValueError(f"color_by must be 'segment' or 'active', got {color_by!r}")
    for ep in episodes:
        xy = ep.traj.pos_world_m[:, :2]
        cats = ([layout.labels[int(s)] if s >= 0 else layout.labels[0] for s in ep.segments]
                if color_by == "segment" else ep.active)
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(segs, colors=[colors[c] for c in cats[1:]], linewidths=2.0)
        ax.add_collection(lc)
        ax.plot(xy[0, 0], xy[0, 1], "o", color="k", ms=4)
        if ep.traj.fell:
            ax.plot(xy[-1, 0], xy[-1, 1], "x", color="r", ms=9, mew=2)
    handles = [Line2D([], [], color=colors[n], lw=3, label=n) for n in names]
    ax.legend(handles=handles, title=color_by, fontsize=8, loc="lower right")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x [m] (boundaries dashed)")
    ax.set_ylabel("y [m]")
    ax.set_title(title or f"Path on the course, coloured by {color_by}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, metadata={"Software": None})
    return path
