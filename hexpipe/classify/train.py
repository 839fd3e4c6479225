"""`hexpipe train-classifier`: collect labelled windows in sim, train the CNN, export, score.

Writes OUT/classifier.onnx (opset 13, metadata `hexpipe.classifier`: labels, window, rate,
feature layout, hysteresis), OUT/metrics.json (held-out accuracy per terrain on windows fully
inside one terrain, confusion matrix, detection delay after a terrain change), OUT/confusion.png
and OUT/config.yaml (the resolved config). All scores come from the exported ONNX through the
runtime's own `TerrainClassifier` / `FeatureRing` / `SwitchLogic`, i.e. what the robot runs.

Held-out data: other episode seeds (offset 1_000_000) on the eval terrain seeds
(EVAL_TERRAIN_SEED_BASE + k), so neither the physics draw nor the heightfield was seen.
Detection delay: with no course terrain, each held-out stream of one terrain is followed by a
held-out stream of another, joined where their CPG phases match (a synthetic boundary); the
delay is the time from the boundary to the switch of the active label (hysteresis included).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.classify.dataset import boundary_windows, spliced_windows, windows
from hexpipe.config import bounded, dump_yaml, to_dict
from hexpipe.errors import HexpipeError
from hexpipe.runtime.terrain import (
    FEATURE_NAMES,
    N_FEATURES,
    PHASE_SLICE,
    FeatureRing,
    SwitchLogic,
    TerrainClassifier,
)

TERRAINS = ("low-grass", "rocky", "tall-grass")
HELDOUT_SEED_OFFSET = 1_000_000
# Bumped when what a part's rollouts record changes (a cache of another version is collected
# again): terrains 2 = feature rows with the accelerometer and the heading-free quaternion;
# course 4 = also each segment's heightfield on its own terrain's grid (float32) + the
# scoring mask (clear of transitions, short of the finish line); terrains 3, course 5 = also
# the CPG's joint references at each row (`Episode.extra["targets"]`); terrains 4, course 6 =
# the drivers run in their own env (action filter, attitude input: `_drivers`), and the key
# holds their file hashes.
DATA_VERSION = {"terrains": 4, "course": 6, "course-train": 6}


@dataclass(frozen=True)
class ClassifierConfig:
    terrains: tuple[str, ...] = TERRAINS  # the labels, in output order
    episodes: int = bounded(24, ge=1, le=2000)  # training episodes per terrain (drivers take turns)
    heldout_episodes: int = bounded(8, ge=1, le=2000)  # held-out episodes per terrain (each physics)
    nominal_episodes: int = bounded(12, ge=0, le=2000)  # extra training episodes, nominal physics
    course_episodes: int = bounded(10, ge=0, le=1000)  # held-out course episodes (detection delay)
    course_train_episodes: int = bounded(40, ge=0, le=1000)  # training course episodes (randomized):
    # what a real boundary looks like (blended ground, the drag ramp) and the course's own grass
    course: str = "course"  # the course spec (hexpipe.terrain.course): course[:SEQUENCE[:SEGMENT_M]]
    course_episode_s: float = bounded(0.0, ge=0, le=3600)  # 0: long enough for the whole course
    seed: int = bounded(0, ge=0, lt=2**31)
    episode_s: float = bounded(20.0, ge=2, le=600)  # [s] per episode
    window: int = bounded(100, ge=4, le=500)  # rows = policy ticks (100 = two gait cycles at 60
    # cpm; measured on one rollout set: 50 -> 100 rows lifted randomized held-out low / tall
    # grass from 94 / 95 % to 96 / 98 %, the low <-> tall-grass confusion is per-window noise)
    stride: int = bounded(5, ge=1, le=500)  # training windows every `stride` ticks
    splice_ratio: float = bounded(0.5, ge=0, le=10)  # synthetic terrain changes per pure window
    splice_min_new_frac: float = bounded(0.4, gt=0, lt=1)  # new terrain share that flips the label
    epochs: int = bounded(40, ge=1, le=1000)
    batch_size: int = bounded(256, ge=1, le=65536)
    lr: float = bounded(2e-3, gt=0, le=1)
    width: int = bounded(48, ge=4, le=512)  # conv channels
    stem_stride: int = bounded(2, ge=1, le=4)  # stride of the first conv (kernel 5): 4 halves
    # the multiply-adds of a call (the latency goal, docs/benchmarks.md)
    demean: bool = True  # subtract each window's mean inside the graph
    dropout: float = bounded(0.3, ge=0, lt=1)
    torch_threads: int = bounded(1, ge=1, le=64)
    # consistent windows before a switch (the runtime default, in the ONNX metadata); 0: the
    # choice of the sweep over the held-out course episodes (`hysteresis_sweep`; 5 without any)
    hysteresis: int = bounded(0, ge=0, le=500)
    sensors: str = "robot"  # sensor preset of the simulated robot (robot | train)
    policies_dir: str = "models"  # drivers: <dir>/<terrain>/policy.onnx (+ the open-loop CPG)


def _drivers(cfg: ClassifierConfig, say) -> tuple[dict, dict]:
    """({name: driver}, env): the open-loop CPG and each terrain's policy in policies_dir, and
    the env that runs them as the robot will (`runtime.policy_set`: their action filter and
    shared attitude input, the settings `hexpipe eval --policies` uses too)."""
    from hexpipe.control.action_mapping import HeadingHold
    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.runtime.policy_set import base_env, shared_observation

    found: dict = {}
    for t, path in _driver_files(cfg).items():
        if path is not None:
            found[t] = OnnxPolicy(path)
        else:
            say(f"note: no policy for {t} in {cfg.policies_dir}; not used as a driver")
    policies, spec = shared_observation(found) if found else ({}, None)
    drivers: dict = {"open-loop": None, **{f"policy:{t}": HeadingHold.wrap(p, spec.action_mapping)
                                           for t, p in policies.items()}}
    return drivers, base_env(policies, spec)


def driver_mappings(drivers: dict) -> dict:
    """{driver name: its CPG joint mapping} when the policies' mappings differ (a per-terrain
    gait shape), else {}: each policy drives with the gait it trained with, as the switcher runs
    it (`runtime.policy_set.joint_mappings`); the open-loop CPG keeps the env's own."""
    from hexpipe.runtime.policy_set import joint_mappings

    return joint_mappings({n: d for n, d in drivers.items() if d is not None})


def driver_rates(drivers: dict) -> dict:
    """{driver name: its nominal gait rate [cycles/min]} when the policies trained at different
    ones (a low-grass policy on a slower gait), else {}: each policy drives at its own N0, as
    the switcher runs it (`runtime.policy_set.nominal_rates`); the open-loop CPG keeps the
    env's own."""
    from hexpipe.runtime.policy_set import nominal_rates

    return nominal_rates({n: d for n, d in drivers.items() if d is not None})


def drivers_key(cfg: ClassifierConfig) -> dict:
    """What the rollouts depend on besides the config: each driver's file hash (its ONNX
    metadata carries the env it runs in), so a cache of other drivers is collected again."""
    from hexpipe.hashing import sha256_file

    key = {"policies_sha256": {t: sha256_file(p) for t, p in _driver_files(cfg).items()
                               if p is not None}}
    rates = _file_rates(cfg)
    if rates:  # since 2026-12-24 such a set drives at its own rates: older caches did not
        key["driver_rates_cpm"] = rates
    return key


def _file_rates(cfg: ClassifierConfig) -> dict:
    """{terrain: nominal rate [cycles/min]} of the driver files when they differ, else {}."""
    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.runtime.policy_set import nominal_rates

    return nominal_rates({t: OnnxPolicy(p) for t, p in _driver_files(cfg).items()
                          if p is not None})


def _driver_files(cfg: ClassifierConfig) -> dict:
    """{terrain: its policy file in policies_dir, or None} (`runtime.terrain.policy_file`)."""
    from hexpipe.runtime.terrain import policy_file

    return {t: policy_file(Path(cfg.policies_dir), t) for t in cfg.terrains}


SPLITS = ("train", "train-nominal", "heldout", "heldout-nominal", "heldout-course",
          "train-course")


def _advance(bar, task, progress: bool, say, every: int = 10) -> None:
    """One rollout done: the bar on a terminal; without one (nohup, CI) a plain line every
    `every` rollouts and at the last, as `hexpipe train` prints one per evaluation."""
    bar.advance(task)
    if not progress:
        t = bar.tasks[task]
        if t.completed % every == 0 or t.completed == t.total:
            say(f"collected {int(t.completed)}/{int(t.total)} rollouts ({t.description}), "
                f"{t.elapsed or 0.0:.0f} s")


def collect(cfg: ClassifierConfig, progress: bool = True, say=print,
            parts: tuple[str, ...] = ("terrains", "course")) -> dict[str, list]:
    """{split: [Episode]}, every driver on every terrain. Splits: train (randomized physics),
    train-nominal (nominal physics, the eval's), heldout and heldout-nominal (other episode
    seeds, the eval terrain seeds): part "terrains"; heldout-course: part "course"."""
    from rich.progress import Progress

    from hexpipe.classify.dataset import Episode, env_config, rollout
    from hexpipe.sim.env import HexapodCPGEnv
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE

    drivers, base = _drivers(cfg, say)
    maps = driver_mappings(drivers)
    rates = driver_rates(drivers)
    names = list(drivers)
    plan = [("train", cfg.episodes, True, 0),
            ("train-nominal", cfg.nominal_episodes, False, 2 * HELDOUT_SEED_OFFSET),
            ("heldout", cfg.heldout_episodes, True, HELDOUT_SEED_OFFSET),
            ("heldout-nominal", cfg.heldout_episodes, False, 3 * HELDOUT_SEED_OFFSET)]
    if "terrains" not in parts:
        plan = []
    n_course = cfg.course_episodes if "course" in parts else 0
    n_course_train = cfg.course_train_episodes if "course-train" in parts else 0
    total = len(cfg.terrains) * sum(n for _, n, _, _ in plan) + n_course + n_course_train
    out: dict[str, list] = {name: [] for name in SPLITS}
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("collecting rollouts", total=total)
        for li, terrain in enumerate(cfg.terrains if plan else ()):
            for split, n, randomized, offset in plan:
                if n == 0:
                    continue
                env = HexapodCPGEnv(config=env_config(terrain, cfg.episode_s, cfg.sensors,
                                                      randomized, base))
                try:
                    for k in range(n):
                        driver = names[k % len(names)]
                        seed = cfg.seed + k + offset
                        held = split.startswith("heldout")
                        tseed = EVAL_TERRAIN_SEED_BASE + cfg.seed + k if held else None
                        if split == "train-nominal":  # nominal physics, still new heightfields
                            tseed = 100_000 + cfg.seed + k
                        bar.update(task, description=f"{split} {terrain} ({driver})")
                        tg: list = []
                        feats, labels, fell = rollout(env, drivers[driver], seed, li,
                                                      terrain_seed=tseed, targets=tg,
                                                      joint_mapping=maps.get(driver),
                                                      nominal_rate_cpm=rates.get(driver))
                        out[split].append(Episode(terrain, driver, seed, feats, labels, fell,
                                                  {"targets": np.asarray(tg, np.float32)}))
                        _advance(bar, task, progress, say)
                finally:
                    env.close()
        if n_course:
            _collect_course(cfg, drivers, names, out["heldout-course"], bar, task, base=base,
                            progress=progress, say=say, maps=maps, rates=rates)
        if n_course_train:
            _collect_course(cfg, drivers, names, out["train-course"], bar, task, train=True,
                            base=base, progress=progress, say=say, maps=maps, rates=rates)
    return out


def _collect_course(cfg: ClassifierConfig, drivers: dict, names: list, out: list, bar,
                    task, train: bool = False, base: dict | None = None,
                    progress: bool = True, say=print, maps: dict | None = None,
                    rates: dict | None = None) -> None:
    """Held-out course episodes (nominal physics, the eval's terrain seeds), labelled per step
    by the terrain under the torso (`info["terrain_label"]`)."""
    from hexpipe.analysis.course import FINISH_MARGIN_M
    from hexpipe.classify.dataset import Episode, env_config, rollout
    from hexpipe.sim.env import HexapodCPGEnv
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE
    from hexpipe.terrain.course import layout, parse_course_spec

    if cfg.course_episode_s:
        episode_s = cfg.course_episode_s
    else:  # as `hexpipe eval` on a course: reach the middle of the last segment at 0.1 m/s, x 1.25
        lay = layout(parse_course_spec(cfg.course))
        episode_s = float(round(1.25 * (lay.begin_m[-1] + (lay.end_m[-1] - lay.begin_m[-1]) / 2)
                                / 0.1))
    labels = list(cfg.terrains)

    def label_fn(info: dict) -> int:
        name = info.get("terrain_label")
        if name not in labels:
            raise HexpipeError(f"course {cfg.course} has terrain {name!r}, which is not one of "
                               f"the classifier's labels {labels}")
        return labels.index(name)

    env = HexapodCPGEnv(config=env_config(cfg.course, episode_s, cfg.sensors, train, base))
    n = cfg.course_train_episodes if train else cfg.course_episodes
    try:
        for k in range(n):
            driver = names[k % len(names)]
            bar.update(task, description=f"{'train' if train else 'heldout'} course ({driver})")
            seed = cfg.seed + k + (4 * HELDOUT_SEED_OFFSET if train else 0)
            xs: list = []
            tg: list = []
            feats, lab, fell = rollout(env, drivers[driver], seed, -1,
                                       terrain_seed=None if train
                                       else EVAL_TERRAIN_SEED_BASE + cfg.seed + k,
                                       label_fn=label_fn, positions=xs, targets=tg,
                                       joint_mapping=(maps or {}).get(driver),
                                       nominal_rate_cpm=(rates or {}).get(driver))
            lay = env.unwrapped.robot.course
            # scored windows: clear of the transitions and short of the finish line (beyond it
            # the course eval stops; a robot walking on would fall off the heightfield's edge)
            clear = lay.clear_of_transitions(np.asarray(xs)) & (
                np.asarray(xs) < lay.end_m[-1] - FINISH_MARGIN_M)
            out.append(Episode(cfg.course, driver, seed, feats, lab, fell,
                               {"clear": clear.astype(np.int8),
                                "targets": np.asarray(tg, np.float32)}))
            _advance(bar, task, progress, say)
    finally:
        env.close()


def course_delays(clf: TerrainClassifier, episodes: list, hysteresis: int, dt_s: float,
                  decided: list | None = None) -> list[dict]:
    """Detection delay at each boundary of held-out course streams: from the first tick on a
    new segment's terrain to the first tick the active label (hysteresis included) is it.
    `decided`: each episode's per-tick decisions (`stream_active`), reused when given."""
    out = []
    for i, ep in enumerate(episodes):
        initial = clf.labels[int(ep.labels[0])]
        if decided is None:
            _, active = stream_active(clf, ep.features, hysteresis, initial=initial)
        else:
            active = active_labels(decided[i], clf.labels, hysteresis, initial)
        out += [{**d, "driver": ep.driver, "seed": ep.seed}
                for d in boundary_delays(ep.labels, active, clf.labels, dt_s)]
    return out


def boundary_delays(labels: np.ndarray, active: list, names, dt_s: float) -> list[dict]:
    """Each boundary of one labelled stream (`labels`: per-tick terrain index) and the delay
    from its first tick to the first tick the `active` label (per tick, a name) is the new
    terrain, up to the next segment (None: never); a return to the previous terrain is a
    wobble on the line, not a new segment."""
    out, seq = [], [int(labels[0])]
    for k in range(1, len(labels)):
        lab = int(labels[k])
        if lab != seq[-1] and (len(seq) < 2 or lab != seq[-2]):  # a new segment, not a wobble
            seq.append(lab)
            nxt = next((j for j in range(k + 1, len(labels))
                        if int(labels[j]) not in (lab, seq[-2])), len(labels))
            hit = next((j for j in range(k, nxt) if active[j] == names[lab]), None)
            out.append({"from": names[seq[-2]], "to": names[lab], "tick": k,
                        "delay_s": None if hit is None else (hit - k + 1) * dt_s})
    return out


def load_or_collect(cfg: ClassifierConfig, data: Path | None, progress: bool, say
                    ) -> dict[str, list]:
    """Collected episodes: each part (the single terrains; the course) from its cache file
    (`data`, and `data` with suffix .course.npz) when that holds the same collection settings,
    else collected now (and saved there when `data` is given)."""
    out: dict[str, list] = {name: [] for name in SPLITS}
    for part, keys in PART_KEYS.items():
        if (part == "course" and cfg.course_episodes == 0) or (
                part == "course-train" and cfg.course_train_episodes == 0):
            continue
        path = None if data is None else (Path(data) if part == "terrains" else
                                          Path(data).with_suffix(f".{part}.npz"))
        key = {**{k: v for k, v in to_dict(cfg).items() if k in keys},
               "data_version": DATA_VERSION[part], **drivers_key(cfg)}
        got = _load_part(path, key, say)
        if got is None:
            got = collect(cfg, progress, say, parts=(part,))
            if path is not None:
                _save_part(path, key, got)
        for split, eps in got.items():
            out[split].extend(eps)
    return out


def _load_part(path: Path | None, key: dict, say) -> dict[str, list] | None:
    if path is None or not path.is_file():
        return None
    from hexpipe.classify.dataset import Episode

    with np.load(path, allow_pickle=False) as z:
        saved = json.loads(str(z["meta"]))
        if saved["key"] != key:
            say(f"{path} holds rollouts of other settings; collecting again")
            return None
        out: dict[str, list] = {name: [] for name in SPLITS}
        for k, e in enumerate(saved["episodes"]):
            extra = {name: z[f"{c}{k}"] for c, name in EXTRA_KEYS.items()
                     if f"{c}{k}" in z.files}
            out[e["split"]].append(Episode(e["terrain"], e["driver"], e["seed"], z[f"f{k}"],
                                           z[f"l{k}"], e["fell"], extra))
    say(f"using the rollouts in {path}")
    return out


EXTRA_KEYS = {"c": "clear", "q": "targets"}  # cache array prefix -> Episode.extra key


def _save_part(path: Path, key: dict, got: dict[str, list]) -> None:
    arrays, eps = {}, []
    for split, episodes in got.items():
        for e in episodes:
            k = len(eps)
            arrays[f"f{k}"], arrays[f"l{k}"] = e.features, e.labels
            for c, name in EXTRA_KEYS.items():
                if name in e.extra:
                    arrays[f"{c}{k}"] = e.extra[name]
            eps.append({"split": split, "terrain": e.terrain, "driver": e.driver,
                        "seed": e.seed, "fell": bool(e.fell)})
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, meta=jsonio.dumps({"key": key, "episodes": eps}), **arrays)


# (not policies_dir: `drivers_key` pins the driver files by hash, wherever they lie)
_COMMON_KEYS = ("terrains", "seed", "sensors")
PART_KEYS = {"terrains": (*_COMMON_KEYS, "episodes", "heldout_episodes", "nominal_episodes",
                          "episode_s"),
             "course": (*_COMMON_KEYS, "course_episodes", "course", "course_episode_s"),
             "course-train": (*_COMMON_KEYS, "course_train_episodes", "course",
                              "course_episode_s")}


def _train_net(cfg: ClassifierConfig, x: np.ndarray, y: np.ndarray, rng: np.random.Generator,
               progress: bool, say=print):
    import torch
    from rich.progress import Progress

    from hexpipe.classify.model import build_net

    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(int(rng.integers(2**31)))
    flat = x.reshape(-1, N_FEATURES)
    mean = flat.mean(axis=0)
    std = np.maximum(flat.std(axis=0), 1e-3)
    net = build_net(N_FEATURES, cfg.window, len(cfg.terrains), mean, std, cfg.width,
                    demean=cfg.demean, dropout=cfg.dropout, stem_stride=cfg.stem_stride)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    # balance the classes: each label weighs the same in the loss
    counts = np.bincount(y, minlength=len(cfg.terrains)).astype(np.float64)
    weight = torch.as_tensor(counts.sum() / np.maximum(counts, 1) / len(counts),
                             dtype=torch.float32)
    loss_fn = torch.nn.CrossEntropyLoss(weight=weight)
    history = []
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("training", total=cfg.epochs)
        for epoch in range(cfg.epochs):
            net.train()
            order = torch.from_numpy(rng.permutation(len(x)))
            total, correct, n = 0.0, 0, 0
            for start in range(0, len(x), cfg.batch_size):
                idx = order[start:start + cfg.batch_size]
                logits = net.logits(xt[idx])
                loss = loss_fn(logits, yt[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item() * len(idx)
                correct += int((logits.argmax(1) == yt[idx]).sum())
                n += len(idx)
            sched.step()
            history.append({"epoch": epoch + 1, "loss": total / n, "train_accuracy": correct / n})
            bar.update(task, advance=1, description=f"training (loss {total / n:.3f})")
            if not progress and ((epoch + 1) % 5 == 0 or epoch + 1 == cfg.epochs):
                say(f"epoch {epoch + 1}/{cfg.epochs}: loss {total / n:.3f}, train accuracy "
                    f"{correct / n * 100:.1f} %")
    net.eval()
    return net, history


def predict(clf: TerrainClassifier, xs: np.ndarray) -> np.ndarray:
    """Labels (indices) for windows (N, W, F), one ONNX call each (what the robot does)."""
    return np.array([int(np.argmax(clf(w[None]))) for w in xs], dtype=np.int64)


def active_labels(decided: list, labels, hysteresis: int, initial: str) -> list:
    """The active label per tick that `SwitchLogic(hysteresis)` makes of these decisions."""
    logic = SwitchLogic(labels, hysteresis, initial)
    active = []
    for label in decided:
        if label is not None:
            logic.update(label)
        active.append(logic.active)
    return active


HYSTERESIS_CHOICES = (3, 5, 8, 12, 16, 20, 25)


def hysteresis_sweep(clf: TerrainClassifier, episodes: list, dt_s: float,
                     choices=HYSTERESIS_CHOICES) -> dict:
    """Each hysteresis on the held-out course streams (one classifier pass per episode):
    boundary delays, switches and spurious switches (switches beyond one per segment reached).
    `chosen`: `choose_hysteresis` (HYSTERESIS_RULE): a late boundary costs one late switch,
    flapping costs at every stray run of wrong windows."""
    decided = [stream_active(clf, ep.features, 1, clf.labels[int(ep.labels[0])])[0]
               for ep in episodes]
    rows = []
    for h in choices:
        delays = course_delays(clf, episodes, h, dt_s, decided)
        switches = 0
        for i, ep in enumerate(episodes):
            act = active_labels(decided[i], clf.labels, h, clf.labels[int(ep.labels[0])])
            switches += sum(1 for a, b in zip(act, act[1:]) if a != b)
        found = [d["delay_s"] for d in delays if d["delay_s"] is not None]
        rows.append({"hysteresis": h, "boundaries": len(delays),
                     "missed": len(delays) - len(found),
                     "within_1s": int(sum(d <= 1.0 for d in found)),
                     "mean_s": float(np.mean(found)) if found else None,
                     "max_s": float(np.max(found)) if found else None,
                     "switches": switches, "spurious_switches": max(0, switches - len(delays))})
    if not rows or not episodes:
        return {"rows": rows, "chosen": None}
    return {"rows": rows, "chosen": choose_hysteresis(rows, len(episodes)),
            "rule": HYSTERESIS_RULE}


HYSTERESIS_RULE = ("of the choices that miss no boundary and make at most one spurious switch "
                   "per episode, the one with the most boundaries within 1 s, then the shorter; "
                   "if none is that calm, the fewest spurious switches")


def choose_hysteresis(rows: list[dict], n_episodes: int) -> int:
    """The sweep's pick (HYSTERESIS_RULE). Flapping is bounded first: the rule before
    2026-12-20 ranked the delay first and chose hysteresis 3 with 102 spurious switches on 10
    course episodes (8: 5), and in closed loop that classifier switched 93 times for 18
    boundaries (docs/switching.md)."""
    calm = [r for r in rows if not r["missed"] and r["spurious_switches"] <= n_episodes]
    if calm:
        return max(calm, key=lambda r: (r["within_1s"], -r["hysteresis"]))["hysteresis"]
    return min(rows, key=lambda r: (r["missed"], r["spurious_switches"],
                                    r["hysteresis"]))["hysteresis"]


def stream_active(clf: TerrainClassifier, rows: np.ndarray, hysteresis: int,
                  initial: str | None = None) -> tuple[list, list]:
    """Feed rows (T, F) through the runtime's ring + classifier + hysteresis; per tick the
    decided label (None until the window fills) and the active label."""
    ring = FeatureRing(clf.window, clf.n_features)
    logic = SwitchLogic(clf.labels, hysteresis, initial)
    decided, active = [], []
    for row in rows:
        ring.push(row)
        label = None
        if ring.full:
            label = clf.labels[int(np.argmax(clf(ring.window())))]
            logic.update(label)
        decided.append(label)
        active.append(logic.active)
    return decided, active


def detection_delays(clf: TerrainClassifier, held: list, hysteresis: int, dt_s: float,
                     rng: np.random.Generator, lead_s: float = 6.0, tail_s: float = 6.0
                     ) -> list[dict]:
    """Synthetic boundaries between held-out streams of every ordered terrain pair."""
    from hexpipe.classify.dataset import Episode  # noqa: F401 (type of `held`)

    lead, tail = int(lead_s / dt_s), int(tail_s / dt_s)
    ph = PHASE_SLICE
    out = []
    labels = list(clf.labels)
    by = {t: [e for e in held if e.terrain == t and len(e.features) >= max(lead, tail + 61)]
          for t in labels}
    for a in labels:
        for b in labels:
            if a == b:
                continue
            for ea, eb in zip(by[a], rng.permutation(by[b]).tolist()):
                i = len(ea.features) - 1  # join after the last row of ea
                cand = np.arange(60, len(eb.features) - tail)
                j = int(cand[np.argmax(eb.features[cand, ph] @ ea.features[i, ph])])
                # the row after ea's end should continue its phase: match the *next* phase
                rows = np.concatenate([ea.features[i - lead + 1:i + 1],
                                       eb.features[j + 1:j + 1 + tail]])
                _, active = stream_active(clf, rows, hysteresis, initial=a)
                after = np.array(active[lead:])
                hit = np.flatnonzero(after == b)
                delay = float((hit[0] + 1) * dt_s) if len(hit) else None
                wrong_before = int(sum(1 for s in active[:lead] if s != a))
                out.append({"from": a, "to": b, "delay_s": delay,
                            "ticks_wrong_before_boundary": wrong_before,
                            "from_seed": ea.seed, "to_seed": eb.seed})
    return out


def plot_confusion(conf: np.ndarray, labels: list[str], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frac = conf / np.maximum(conf.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(4.8, 4.2), dpi=120)
    ax.imshow(frac, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(labels)):
        for j in range(len(labels)):
            ax.text(j, i, f"{frac[i, j] * 100:.1f}%\n({conf[i, j]})", ha="center", va="center",
                    color="white" if frac[i, j] > 0.5 else "black", fontsize=8)
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true terrain")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def heldout_scores(clf: TerrainClassifier, episodes: list, window: int) -> dict:
    """Accuracy per terrain and the confusion matrix over every window (stride 1) fully inside
    one terrain of a held-out episode (on a course: every row with one label and the whole robot
    clear of the blended transitions, `CourseLayout.clear_of_transitions`)."""
    L = len(clf.labels)
    conf = np.zeros((L, L), dtype=np.int64)
    for ep in episodes:
        xh, yh = windows(ep.features, ep.labels, window, 1, clear=ep.extra.get("clear"))
        if len(xh):
            np.add.at(conf, (yh, predict(clf, xh)), 1)
    per = {t: float(conf[i, i] / max(conf[i].sum(), 1)) for i, t in enumerate(clf.labels)}
    return {"accuracy_per_terrain": per, "accuracy": float(np.trace(conf) / max(conf.sum(), 1)),
            "windows": int(conf.sum()), "confusion": conf.tolist(),
            "episodes": [{"terrain": e.terrain, "driver": e.driver, "seed": e.seed,
                          "ticks": len(e.features), "fell": e.fell} for e in episodes]}


def training_windows(cfg: ClassifierConfig, train_eps: list, course_eps: list,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(x, y, real windows, synthetic ones): every label-pure window of the training episodes
    (stride `cfg.stride`), the windows across the training courses' real boundaries
    (`boundary_windows`), and `splice_ratio` x as many synthetic terrain changes."""
    xs, ys = [], []
    for ep in train_eps:
        x, y = windows(ep.features, ep.labels, cfg.window, cfg.stride)
        xs.append(x)
        ys.append(y)
    n_pure = sum(len(v) for v in ys)
    for ep in course_eps:
        x, y = boundary_windows(ep.features, ep.labels, cfg.window, cfg.stride,
                                cfg.splice_min_new_frac)
        xs.append(x)
        ys.append(y)
    xs_s, ys_s = spliced_windows(train_eps, cfg.window, int(cfg.splice_ratio * n_pure), rng,
                                 cfg.splice_min_new_frac)
    n_real = sum(len(v) for v in ys)
    return (np.concatenate([*xs, xs_s]), np.concatenate([*ys, ys_s]), n_real, len(ys_s))


def run(cfg: ClassifierConfig, out: Path, progress: bool = True, say=print,
        data: Path | None = None) -> dict:
    from hexpipe.atomic import write_text_atomic
    from hexpipe.classify.model import export_onnx
    from hexpipe.sim.env_config import EnvConfig
    from hexpipe.terrain.names import resolve_name

    terrains = tuple(resolve_name(t) for t in cfg.terrains)
    if len(set(terrains)) != len(terrains) or len(terrains) < 2:
        raise HexpipeError(f"train-classifier needs >= 2 distinct terrains, got {list(terrains)}")
    if cfg.sensors not in ("robot", "train"):
        raise HexpipeError(f"sensors = {cfg.sensors!r} is not allowed; use 'robot' or 'train'")
    if cfg.episode_s * 50 < 2 * cfg.window:
        raise HexpipeError(f"episode_s = {cfg.episode_s} s is too short for windows of "
                           f"{cfg.window} ticks; use >= {2 * cfg.window / 50:g} s")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dt_s = EnvConfig().control.policy_dt_s
    t0 = time.perf_counter()
    rng = np.random.default_rng(cfg.seed)
    splits = load_or_collect(cfg, data, progress, say)
    train_eps = splits["train"] + splits["train-nominal"] + splits["train-course"]
    held_eps, held_nom = splits["heldout"], splits["heldout-nominal"]
    t_collect = time.perf_counter() - t0
    x, y, n_real, n_spliced = training_windows(cfg, train_eps, splits["train-course"], rng)
    say(f"{len(train_eps)} training episodes -> {n_real} windows + {n_spliced} synthetic "
        f"terrain changes ({t_collect:.0f} s of collection)")
    net, history = _train_net(cfg, x, y, rng, progress, say)
    meta = {"labels": list(terrains), "window": cfg.window, "n_features": N_FEATURES,
            "features": list(FEATURE_NAMES), "rate_hz": 1.0 / dt_s,
            "window_s": cfg.window * dt_s, "hysteresis": cfg.hysteresis or 5,
            "input": "window [1, W, F] float32, oldest row first (raw features; the graph "
                     "standardises them)",
            "output": "probs [1, L] (softmax), labels order",
            "model": "cnn1d" + ("-demean" if cfg.demean else "")
                     + (f"-stem{cfg.stem_stride}" if cfg.stem_stride != 2 else ""),
            "sensors": cfg.sensors}
    onnx_path = out / "classifier.onnx"
    export = export_onnx(net, onnx_path, cfg.window, N_FEATURES, meta)
    clf = TerrainClassifier(onnx_path)
    # parity torch vs onnx on some training windows
    import torch

    with torch.no_grad():
        probe = x[:: max(1, len(x) // 200)]
        ref = net(torch.from_numpy(probe)).numpy()
    got = np.stack([clf(w[None]) for w in probe])
    parity = float(np.abs(ref - got).max())
    # held-out scores (pure windows, every tick: the runtime classifies every tick)
    rand = heldout_scores(clf, held_eps, cfg.window)
    nom = heldout_scores(clf, held_nom, cfg.window)
    conf = np.array(nom["confusion"]) + np.array(rand["confusion"])
    per = {t: float(conf[i, i] / max(conf[i].sum(), 1)) for i, t in enumerate(terrains)}
    course = splits["heldout-course"]
    sweep = hysteresis_sweep(clf, course, dt_s) if course else {"rows": [], "chosen": None}
    hyst = cfg.hysteresis or sweep["chosen"] or 5
    if hyst != meta["hysteresis"]:
        from hexpipe.classify.model import set_metadata

        meta["hysteresis"] = hyst
        set_metadata(onnx_path, meta)
        clf = TerrainClassifier(onnx_path)
    side_s = max(min(6.0, cfg.episode_s / 2 - 1.5), 2 * cfg.window * dt_s)
    delays = detection_delays(clf, held_eps + held_nom, hyst, dt_s, rng, side_s, side_s)
    course_scores = heldout_scores(clf, course, cfg.window) if course else None
    cdelays = course_delays(clf, course, hyst, dt_s) if course else []

    def delay_summary(rows: list[dict], source: str) -> dict:
        vals = np.array([d["delay_s"] for d in rows if d["delay_s"] is not None])
        return {"source": source, "hysteresis": hyst, "n": len(rows),
                "missed": sum(1 for d in rows if d["delay_s"] is None),
                "mean_s": float(vals.mean()) if len(vals) else None,
                "p95_s": float(np.percentile(vals, 95)) if len(vals) else None,
                "max_s": float(vals.max()) if len(vals) else None,
                "within_1s": int((vals <= 1.0).sum()), "per_boundary": rows}

    synthetic = delay_summary(delays, "synthetic boundaries between held-out single-terrain "
                                      "streams (phase-matched joins)")
    on_course = delay_summary(cdelays, f"held-out {cfg.course} episodes (nominal physics, "
                                       "eval terrain seeds), drivers taking turns")
    metrics = {
        "labels": list(terrains),
        "heldout_accuracy_per_terrain": per,
        "heldout_accuracy": float(np.trace(conf) / max(conf.sum(), 1)),
        "heldout_windows": int(conf.sum()),
        "confusion": conf.tolist(),
        "confusion_note": "rows: true terrain, columns: predicted; every window of length "
                          f"{cfg.window} fully inside one held-out episode, stride 1; both "
                          "held-out sets (randomized and nominal physics) together",
        "heldout_randomized": rand, "heldout_nominal": nom,
        "heldout_course": course_scores,
        "detection_delay": on_course if cdelays else synthetic,
        "detection_delay_synthetic": synthetic,
        "hysteresis": hyst, "hysteresis_sweep": sweep,
        "train_episodes": len(train_eps), "train_windows": int(len(x)),
        "falls_train": sum(e.fell for e in train_eps),
        "history": history, "onnx_parity_max_abs": parity, "export": export,
        "collect_s": t_collect, "total_s": time.perf_counter() - t0,
        "drivers": sorted({e.driver for e in train_eps}),
        "policy_commit_note": "drivers are the policies in policies_dir at training time",
        **drivers_key(cfg),
    }
    write_text_atomic(out / "metrics.json", jsonio.dumps(metrics, indent=2, default=float))
    dump_yaml({"classifier": to_dict(cfg), "metadata": meta}, out / "config.yaml")
    plot_confusion(conf, list(terrains), out / "confusion.png",
                   f"held-out windows ({cfg.window} ticks), accuracy "
                   f"{metrics['heldout_accuracy'] * 100:.1f}%")
    return metrics
