"""`hexpipe eval --policies DIR --classifier C`: switched per-terrain policies, scored.

Each episode runs the CPG env (nominal physics, held-out terrain seeds, the sensor preset given
or the policies' own) with a `PolicySwitcher` as the policy: the classifier sees the same
feature rows as on the robot; the one CPG keeps running through every switch. Beside the usual
metrics (analysis.metrics), metrics.json holds

- `classifier.accuracy`: decided label == terrain under the robot, over every tick with a full
  window; `classifier.accuracy_pure` over windows fully inside one terrain (on a course: every
  row on one segment and the whole robot clear of the blended transitions);
- `classifier.confusion`: rows true terrain, columns decided label (ticks with a full window);
- `switches`: per episode, each switch (tick, time, x, from, to);
- `boundaries`: per episode, each crossing of a terrain boundary and the delay until the active
  policy became the new terrain's (null if it never did);
and path.png shows each path coloured by the active policy.

The terrain under the robot comes from the env's per-step label (`info["terrain"]` on a course)
or, on a single terrain, the terrain's name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.errors import HexpipeError
from hexpipe.runtime.policy_set import base_env as policy_set_env
from hexpipe.stages.eval_env import eval_env_config, make_out_dir

COLORS = {"low-grass": "tab:green", "rocky": "tab:brown", "tall-grass": "tab:olive"}


def step_label(info: dict, default: str) -> str:
    """The terrain under the robot this step (a course's per-step label, else the terrain)."""
    for key in ("terrain", "terrain_label", "segment"):
        value = info.get(key)
        if isinstance(value, str):
            return value
    return default


def tell_truth(switcher, label: str) -> None:
    """An oracle switcher (`OracleClassifier`) decides on the terrain under the robot now."""
    if hasattr(switcher.classifier, "truth"):
        switcher.classifier.truth = label


def run_switched_episode(env, switcher, seed: int, terrain_seed: int | None, terrain: str,
                         params=None):
    """One episode with `switcher` acting; (Trajectory, per-tick record dict)."""
    from hexpipe.analysis.trajectory import from_truth_samples
    from hexpipe.guards import check_physics

    options: dict = {"terrain_seed": terrain_seed}
    if params is not None:
        options["params"] = params
    obs, info = env.reset(seed=seed, options=options)
    u = env.unwrapped
    switcher.reset()
    switcher.bind(u.cpg, u.pipeline)
    samples, rewards = [u.truth()], [0.0]
    truth, decided, active = [], [], []
    current = step_label(info, terrain)
    done, info = False, {"fell": False}
    while not done:
        truth.append(current)
        tell_truth(switcher, current)
        action = switcher(obs)
        decided.append(switcher.decision["label"])
        active.append(switcher.decision["active_policy"])
        obs, reward, term, trunc, info = env.step(action)
        current = step_label(info, terrain)
        check_physics(u.model, u.data, "eval episode")
        samples.append(u.truth())
        rewards.append(float(reward))
        done = term or trunc

    traj = from_truth_samples(samples, rewards, info["fell"], u.model,
                              {"seed": seed, "terrain_seed": terrain_seed})
    record = {"truth": truth, "decided": decided, "active": active,
              "switches": list(switcher.switches)}
    return traj, record


def score_episode(record: dict, labels: list[str], window: int, dt_s: float,
                  pos_x: np.ndarray, boundaries_m: list[float] | None = None,
                  clear: np.ndarray | None = None) -> dict:
    """Classifier accuracy / confusion, switches and boundary delays of one episode.

    A boundary counts once, at the first tick the torso's x is past it (a robot that wobbles
    on the line does not make several); its delay runs from there to the first tick the active
    policy is the new terrain's ((hit - crossing + 1) ticks: the decision of the crossing tick
    acts on it), up to the next boundary's crossing. `clear` (per tick, a course's
    `clear_of_transitions`): pure windows also need every row clear of the transitions."""
    truth, decided, active = record["truth"], record["decided"], record["active"]
    n = len(truth)
    index = {lab: i for i, lab in enumerate(labels)}
    conf = np.zeros((len(labels), len(labels)), dtype=np.int64)
    pure_conf = np.zeros_like(conf)
    hits = total = pure_hits = pure_total = 0
    for k in range(n):
        if decided[k] is None or truth[k] not in index:
            continue
        ok = decided[k] == truth[k]
        conf[index[truth[k]], index[decided[k]]] += 1
        hits, total = hits + ok, total + 1
        # the window ending at tick k is pure if its rows k-window+1..k share one terrain
        lo = max(0, k - window + 1)
        if k - lo + 1 == window and all(t == truth[k] for t in truth[lo:k + 1]) and (
                clear is None or bool(np.all(clear[lo:k + 1]))):
            pure_hits, pure_total = pure_hits + ok, pure_total + 1
            pure_conf[index[truth[k]], index[decided[k]]] += 1
    boundaries = []
    firsts = []
    for b in boundaries_m or []:  # the first tick the torso is past each boundary
        hit = np.flatnonzero(pos_x[:n] >= b)
        firsts.append((float(b), int(hit[0]) if len(hit) else None))
    for i, (b, k) in enumerate(firsts):
        if k is None:
            continue
        nxt = next((kk for _, kk in firsts[i + 1:] if kk is not None), n)
        to = truth[k]
        hit = next((j for j in range(k, nxt) if active[j] == to), None)
        boundaries.append({"tick": k, "t_s": k * dt_s, "x_m": b,
                           "from": truth[k - 1] if k > 0 else None, "to": to,
                           "active_at_crossing": active[k],
                           "delay_s": None if hit is None else (hit - k + 1) * dt_s})
    switches = [{**s, "t_s": s["tick"] * dt_s,
                 "x_m": float(pos_x[min(s["tick"], len(pos_x) - 1)])} for s in record["switches"]]
    return {"confusion": conf, "pure_conf": pure_conf, "hits": hits, "total": total, "pure_hits": pure_hits,
            "pure_total": pure_total, "boundaries": boundaries, "switches": switches,
            "wrong_active_ticks": int(sum(a != t for a, t in zip(active, truth)))}


def plot_switched_paths(trajs, records, labels, path: Path, title: str, heightmap=None,
                        boundaries_x=None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    if heightmap is not None:
        hm, ext = heightmap
        ax.imshow(hm, extent=ext, origin="lower", cmap="Greys", alpha=0.35, aspect="auto")
    for x in boundaries_x or []:
        ax.axvline(x, color="k", ls="--", lw=0.8)
    seen = set()
    for traj, rec in zip(trajs, records):
        xy = traj.pos_world_m[1:, :2]
        act = rec["active"]
        for lab in labels:
            m = np.array([a == lab for a in act[:len(xy)]])
            if m.any():
                ax.scatter(xy[m, 0], xy[m, 1], s=3, color=COLORS.get(lab),
                           label=None if lab in seen else f"active: {lab}")
                seen.add(lab)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, markerscale=4, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


class SwitchedSource:
    """`hexpipe.analysis.course.ActionSource` face of a `PolicySwitcher` (course eval): acts,
    names the active policy, and logs per step the terrain under the robot and the decision."""

    def __init__(self, switcher, env) -> None:

        self.switcher, self.env = switcher, env
        switcher.bind(env.unwrapped.cpg, env.unwrapped.pipeline)
        self.record: dict = {}

    def reset(self, info: dict) -> None:
        self.switcher.reset()
        course = getattr(self.env.unwrapped.robot, "course", None)
        self.record = {"truth": [], "decided": [], "active": [], "switches": [], "x": [],
                       "boundaries_m": [] if course is None
                       else [float(b) for b in course.boundaries_m]}

    def act(self, obs: np.ndarray, info: dict) -> tuple[np.ndarray, str]:
        self.record["truth"].append(step_label(info, "?"))
        tell_truth(self.switcher, self.record["truth"][-1])
        self.record["x"].append(float(self.env.unwrapped.data.qpos[0]))
        action = self.switcher(obs)
        self.record["decided"].append(self.switcher.decision["label"])
        self.record["active"].append(self.switcher.active)
        return action, self.switcher.active

    def episode_log(self) -> dict:
        return {**self.record, "switches": list(self.switcher.switches)}


def _summarise(metrics: dict, scores: list[dict], labels: list[str], classifier: Path,
               meta: dict) -> dict:
    """The switching part of metrics.json (classifier scores, switches, boundary delays)."""
    conf = sum(s["confusion"] for s in scores)
    delays = [b["delay_s"] for s in scores for b in s["boundaries"]]
    found = [d for d in delays if d is not None]
    return {
        "policy": "switched (oracle)" if meta["hexpipe.switching"].get("oracle") else "switched",
        "policies": {lab: p["path"] for lab, p in meta["hexpipe.policies"].items()},
        "classifier": {
            "path": str(classifier), "labels": labels,
            "accuracy": sum(s["hits"] for s in scores) / max(sum(s["total"] for s in scores), 1),
            "accuracy_pure": (sum(s["pure_hits"] for s in scores)
                              / max(sum(s["pure_total"] for s in scores), 1)),
            "accuracy_pure_per_terrain": _per_terrain(scores, labels),
            "pure_windows": sum(s["pure_total"] for s in scores),
            "pure_windows_per_terrain": {lab: int(sum(s["pure_conf"][i].sum() for s in scores))
                                         for i, lab in enumerate(labels)},
            "confusion": conf.tolist(),
            "confusion_note": "rows: terrain under the robot, columns: decided label, every "
                              "tick with a full window"},
        "switching": meta["hexpipe.switching"],
        "switches": [s["switches"] for s in scores],
        "n_switches": sum(len(s["switches"]) for s in scores),
        "boundaries": [s["boundaries"] for s in scores],
        "boundary_delay_s": {"n": len(delays), "missed": len(delays) - len(found),
                             "mean": float(np.mean(found)) if found else None,
                             "max": float(np.max(found)) if found else None,
                             "within_1s": int(sum(d <= 1.0 for d in found))},
        "wrong_active_ticks": int(sum(s["wrong_active_ticks"] for s in scores)),
    }


def _per_terrain(scores: list[dict], labels: list[str]) -> dict:
    out = {}
    for i, lab in enumerate(labels):
        hits = sum(s["pure_conf"][i, i] for s in scores)
        tot = sum(s["pure_conf"][i].sum() for s in scores)
        out[lab] = float(hits / tot) if tot else None
    return out


def run_course(terrain: str, policies_dir: Path, classifier: Path, episodes: int, seed: int,
               out: Path | None, episode_s: float | None, progress: bool, params, sensors,
               hysteresis: int | None, config: Path | None = None,
               oracle: bool = False) -> dict:
    """Switching on a course: 14a's course eval (segments, crossings, path by active policy)
    with a `SwitchedSource`, plus the classifier / switching scores."""
    from hexpipe.atomic import write_text_atomic
    from hexpipe.stages.eval_course import evaluate, prepare, reward_of_config
    from hexpipe.stages.switching import open_switching

    reward = reward_of_config(config)
    switcher, spec, meta = open_switching(policies_dir, classifier, hysteresis, oracle=oracle)
    labels = list(switcher.labels)
    base_env = policy_set_env(switcher.policies, spec)
    ce = prepare(terrain, base_env, "cpg", episode_s, out, params, sensors, reward)
    source = SwitchedSource(switcher, ce.env)
    dt_s = ce.env_cfg.control.policy_dt_s
    m = evaluate(ce, source, episodes, seed, progress,
                 describe={"policy": "switched (oracle)" if oracle else "switched",
                           "reward_config": None if config is None else str(config)})
    scores = []
    for ep in m["per_episode"]:
        rec = ep.pop("extra")
        x = np.asarray(rec["x"] or [0.0])  # torso x when each tick's observation was taken
        clear = ce.env.unwrapped.robot.course.clear_of_transitions(x)
        scores.append(score_episode(rec, labels, switcher.classifier.window, dt_s, x,
                                    rec["boundaries_m"], clear))
        ep["classifier_accuracy"] = scores[-1]["hits"] / max(scores[-1]["total"], 1)
        ep["switches"] = scores[-1]["switches"]
        ep["boundaries"] = scores[-1]["boundaries"]
    m.update(_summarise(m, scores, labels, classifier, meta))
    write_text_atomic(ce.out / "metrics.json", jsonio.dumps(m, indent=2, default=float))
    return m


def run(terrain: str, policies_dir: Path, classifier: Path, episodes: int = 5, seed: int = 0,
        out: Path | None = None, episode_s: float | None = None, progress: bool = True,
        params: Path | None = None, sensors: str | None = None,
        hysteresis: int | None = None, config: Path | None = None,
        oracle: bool = False) -> dict:
    """`config`: score with its reward (`eval_course.reward_of_config`); `oracle`: the sim's
    ground-truth terrain picks the policy instead of the classifier (an upper bound)."""
    from hexpipe.stages.eval_course import is_course_terrain

    if episodes < 1:
        raise HexpipeError(f"--episodes must be >= 1, got {episodes}")
    if is_course_terrain(terrain):
        return run_course(terrain, policies_dir, classifier, episodes, seed, out, episode_s,
                          progress, params, sensors, hysteresis, config, oracle)
    return run_single(terrain, policies_dir, classifier, episodes, seed, out,
                      20.0 if episode_s is None else episode_s, progress, params, sensors,
                      hysteresis, config, oracle)


def run_single(terrain: str, policies_dir: Path, classifier: Path, episodes: int = 5,
               seed: int = 0, out: Path | None = None, episode_s: float = 20.0,
               progress: bool = True, params: Path | None = None, sensors: str | None = None,
               hysteresis: int | None = None, config: Path | None = None,
               oracle: bool = False) -> dict:
    import gymnasium as gym
    from rich.progress import Progress

    import hexpipe
    import hexpipe.sim  # noqa: F401  (registers the env ids)
    from hexpipe.analysis.metrics import aggregate, trajectory_metrics
    from hexpipe.analysis.rollout import heightmap
    from hexpipe.config import to_dict
    from hexpipe.guards import route_mujoco_warnings
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE
    from hexpipe.stages.eval_course import reward_of_config
    from hexpipe.stages.switching import open_switching
    from hexpipe.terrain.names import resolve_name

    if episodes < 1:
        raise HexpipeError(f"--episodes must be >= 1, got {episodes}")
    if episode_s <= 0:
        raise HexpipeError(f"--episode-s must be positive, got {episode_s}")
    route_mujoco_warnings()
    reward = reward_of_config(config)
    switcher, spec, meta = open_switching(policies_dir, classifier, hysteresis, oracle=oracle)
    labels = list(switcher.labels)
    fixed = None
    if params is not None:
        from hexpipe.sim.params import load_params

        fixed = load_params(params)
    terrain = resolve_name(terrain)
    base_env = policy_set_env(switcher.policies, spec)
    if reward is not None:
        base_env.update(reward)
    env_cfg = eval_env_config(base_env, terrain, episode_s,
                              {"preset": sensors} if sensors is not None else None)
    out = make_out_dir(out, Path("runs") / f"eval-{terrain}-switched")
    dt_s = env_cfg.control.policy_dt_s
    env = gym.make("hexpipe/HexapodCPG-v0", config=env_cfg,
                   max_episode_steps=int(round(env_cfg.episode_s / dt_s)))
    trajs, records, per_episode, scores = [], [], [], []
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(f"eval {terrain} (switched)", total=episodes)
        for k in range(episodes):
            tseed = EVAL_TERRAIN_SEED_BASE + seed + k
            traj, rec = run_switched_episode(env, switcher, seed + k, tseed, terrain, fixed)
            sc = score_episode(rec, labels, switcher.classifier.window, dt_s,
                               traj.pos_world_m[:, 0])
            trajs.append(traj)
            records.append(rec)
            scores.append(sc)
            per_episode.append({**trajectory_metrics(traj, v_tar_mps=env_cfg.v_tar_mps),
                                "terrain_seed": tseed, "switches": sc["switches"],
                                "boundaries": sc["boundaries"],
                                "classifier_accuracy": sc["hits"] / max(sc["total"], 1),
                                "wrong_active_ticks": sc["wrong_active_ticks"]})
            bar.advance(task)
    hm = heightmap(env.unwrapped.model)
    env.close()
    metrics = {**aggregate(per_episode), "terrain": terrain,
               **_summarise({}, scores, labels, classifier, meta),
        "controller": "cpg", "open_loop": False, "seed": seed, "per_episode": per_episode,
        "reward_config": None if config is None else str(config),
        "config": to_dict(env_cfg), "hexpipe_version": hexpipe.__version__}
    from hexpipe.atomic import write_text_atomic

    write_text_atomic(out / "metrics.json", jsonio.dumps(metrics, indent=2, default=float))
    bx = sorted({round(b["x_m"], 2) for s in scores[-1:] for b in s["boundaries"]})
    plot_switched_paths(trajs, records, labels, out / "path.png",
                        f"{terrain}: paths coloured by the active policy ({episodes} seeds)",
                        heightmap=None if hm is None else (hm[0], hm[1]), boundaries_x=bx)
    return metrics
