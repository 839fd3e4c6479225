"""Write docs/switching.md: switched per-terrain policies vs each single shipped policy vs the
open-loop CPG, on held-out terrain seeds, with the path plot coloured by the active policy.

    PYTHONPATH=. python scripts/switching_report.py [--terrain course] [--episodes 10]
        [--episode-s 20] [--seed 0] [--out docs] [--runs runs/switching-report]

Every row is `hexpipe eval` (stages.eval / stages.switching_eval) on the same seeds (episode
seeds S..S+N-1 for `--seed S`, terrain seeds EVAL_TERRAIN_SEED_BASE + S + k), nominal physics, the robot's sensor
preset for every row (the classifier was trained on it), and ONE reward for every row: `--config`
(default configs/shipped.yaml, the shipped policies' training reward), whose env reward and
v_tar_mps score each controller (each keeps its own observation). `--terrain` may be given
several times (e.g. the three single terrains when there is no course). `--oracle` adds the row
"switched (oracle)": the sim's ground-truth terrain picks the policy (`hexpipe eval --policies
models --classifier C --oracle`), an upper bound for what a classifier can reach with these
policies; on a course every row's per-segment reward is tabled too.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
LABELS = ("low-grass", "rocky", "tall-grass")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", action="append", default=None)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--episode-s", type=float, default=None,
                    help="default: 20 s, or on a course the time to its finish line at 1.25 x "
                         "the target speed (every controller up to it walks the whole episode)")
    ap.add_argument("--jobs", type=int, default=1, help="rows evaluated in parallel")
    ap.add_argument("--table-episodes", type=int, default=None, help="the table over each row's "
                    "first N episodes (seeds S..S+N-1 for --seed S) only")
    ap.add_argument("--seed", type=int, default=0,
                    help="first episode seed (terrain seed 900000 + seed): rows on seeds the "
                         "report's 0..N-1 have not seen, e.g. --seed 60 --out DIR --runs DIR")
    ap.add_argument("--chunks", type=int, default=1, help="split the switched row's seeds over "
                    "this many processes (merged into one row)")
    ap.add_argument("--rows", default=None, help="evaluate only these rows (comma-separated: "
                    "switched, low-grass, rocky, tall-grass, open-loop); the others are read "
                    "from their earlier runs")
    ap.add_argument("--policies", type=Path, default=ROOT / "models")
    ap.add_argument("--classifier", type=Path,
                    default=ROOT / "models" / "classifier" / "classifier.onnx")
    ap.add_argument("--sensors", default="robot")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "shipped.yaml",
                    help="the reward every row is scored with (its env reward, v_tar_mps)")
    ap.add_argument("--hysteresis", type=int, default=None,
                    help="switched row: consistent decisions before a switch (default: the "
                         "classifier's metadata)")
    ap.add_argument("--hysteresis-rows", default="", help="extra switched rows at these "
                    "hysteresis values (comma-separated, e.g. 5,8): the closed-loop cost of "
                    "flapping against the delay")
    ap.add_argument("--oracle", action="store_true", help="add the switched (oracle) row: "
                    "ground-truth terrain instead of the classifier")
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "switching-report")
    args = ap.parse_args()
    if args.classifier.is_dir():  # the folder train-classifier wrote: hash its file for reuse
        args.classifier = args.classifier / "classifier.onnx"
    terrains = args.terrain or ["course"]
    extra = [f"switched-h{int(h)}" for h in args.hysteresis_rows.split(",") if h.strip()]
    all_rows = ["switched", *extra, *(["oracle"] if args.oracle else []), *LABELS,
                "open-loop"]
    wanted = args.rows.split(",") if args.rows else all_rows
    jobs = [(t, row) for t in terrains for row in all_rows]
    todo = []
    for t, r in jobs:
        if r not in wanted:
            continue
        if r == "switched" and args.chunks > 1:  # seeds split over processes, merged below
            todo += [(t, r, s0, n) for s0, n in _chunks(args)]
        else:
            todo.append((t, r, args.seed, args.episodes))
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        list(pool.map(_run_row, [(args, *job) for job in todo]))
    for t in terrains:
        if "switched" in wanted and args.chunks > 1:
            _merge_switched_chunks(args, t)
    # every row's result is saved beside its run: rows evaluated earlier are reused
    results = []
    for t, r in jobs:
        saved = args.runs / t.replace(":", "_") / _dir(r) / "row.json"
        if not saved.is_file():
            raise SystemExit(f"row {r} on {t} has not been evaluated; run with --rows {r}")
        res = json.loads(saved.read_text())
        if res.get("reward_config") != str(args.config):
            raise SystemExit(f"row {r} on {t} was scored with reward config "
                             f"{res.get('reward_config')}, not {args.config}; run with --rows {r}")
        if res.get("seed", 0) != args.seed:  # rows written before --seed ran seeds 0..
            raise SystemExit(f"row {r} on {t} ran from seed {res.get('seed', 0)}, not "
                             f"{args.seed}; run with --rows {r} (or another --runs)")
        results.append(res)
    if args.table_episodes:  # every row on the same first N seeds
        results = [_first_episodes(args, t, r, res, args.table_episodes)
                   for (t, r), res in zip(jobs, results)]
    rows: dict[str, list[dict]] = {t: [] for t in terrains}
    plots = {}
    for (terrain, row), res in zip(jobs, results):
        rows[terrain].append(res)
        if row == "switched":
            plots[terrain] = args.runs / terrain.replace(":", "_") / "switched" / (
                "path_active.png" if (args.runs / terrain.replace(":", "_") / "switched"
                                      / "path_active.png").is_file() else "path.png")
    args.out.mkdir(parents=True, exist_ok=True)
    for terrain, src in plots.items():
        shutil.copyfile(src, args.out / f"switching_path_{_slug(terrain)}.png")
    (args.out / "switching_results.json").write_text(json.dumps(rows, indent=1) + "\n")
    _write_md(args, rows, terrains)


def _first_episodes(args, terrain: str, row: str, res: dict, n: int) -> dict:
    """`res` with reward / speed / falls recomputed over the row's first `n` episodes."""
    base = args.runs / terrain.replace(":", "_") / _dir(row)
    files = sorted(base.glob("chunk-*/metrics.json"), key=lambda p: int(p.parent.name[6:])) \
        if row == "switched" and (base / "chunk-0").is_dir() else [base / "metrics.json"]
    per = [e for f in files for e in json.loads(f.read_text())["per_episode"]][:n]
    if len(per) < n:
        raise SystemExit(f"row {row} on {terrain} has only {len(per)} episodes (< {n})")
    segments = [e["segments"] for e in per if e.get("segments")]
    if segments:
        from hexpipe.analysis.course import aggregate_segments

        res = {**res, "per_segment": aggregate_segments(segments) if len(segments) == n
               else None}
    return {**res, "mean_reward": float(np.mean([e["mean_episode_reward"] for e in per])),
            "episode_rewards": [float(e["mean_episode_reward"]) for e in per],
            "speed": float(np.mean([e["mean_forward_speed"] for e in per])),
            "falls": int(sum(e["falls"] for e in per)), "episodes": n,
            "finished": int(sum(bool(e.get("finished")) for e in per)),
            "terrain_seeds": [e["terrain_seed"] for e in per]}


def _dir(row: str) -> str:
    return (row if row in ("switched", "oracle", "open-loop") or row.startswith("switched-h")
            else f"single-{row}")


def _run_row(job) -> dict:
    args, terrain, row, seed, episodes = job
    res = _eval_row(args, terrain, row, seed, episodes)
    if row == "switched" and args.chunks > 1:
        return res  # merged by _merge_switched_chunks
    res["seed"] = args.seed  # the row's first episode seed: a later report checks it
    out = args.runs / terrain.replace(":", "_") / _dir(row) / "row.json"
    out.write_text(json.dumps(res, indent=1) + "\n")
    return res


def _chunks(args) -> list[tuple[int, int]]:
    """(first seed, episodes) of each process the switched row's seeds are split over."""
    size = -(-args.episodes // args.chunks)
    end = args.seed + args.episodes
    return [(s0, min(size, end - s0)) for s0 in range(args.seed, end, size)]


def _merge_switched_chunks(args, terrain: str) -> None:
    """One switched row from the chunks' metrics.json (episodes of seeds --seed.. in order;
    chunks of other seeds or episode counts left in the folder are not this row's)."""
    base = args.runs / terrain.replace(":", "_") / "switched"
    starts = {s0 for s0, _ in _chunks(args)}
    chunks = sorted((p for p in base.glob("chunk-*/metrics.json")
                     if int(p.parent.name[6:]) in starts), key=lambda p: int(p.parent.name[6:]))
    ms = [json.loads(p.read_text()) for p in chunks]
    per = [e for m in ms for e in m["per_episode"]]
    conf = sum(np.array(m["classifier"]["confusion"]) for m in ms)
    pure_n = sum(m["classifier"]["pure_windows"] for m in ms)
    pure_hits = sum(m["classifier"]["accuracy_pure"] * m["classifier"]["pure_windows"]
                    for m in ms)
    per_terrain = {}
    for lab in LABELS:  # pure-window accuracy per terrain, weighted by each chunk's windows
        vals = [(m["classifier"]["accuracy_pure_per_terrain"].get(lab),
                 m["classifier"].get("pure_windows_per_terrain", {}).get(lab, 0)) for m in ms]
        tot = sum(w for v, w in vals if v is not None)
        per_terrain[lab] = (sum(v * w for v, w in vals if v is not None) / tot) if tot else None
    delays = [b["delay_s"] for m in ms for eb in m["boundaries"] for b in eb]
    found = [d for d in delays if d is not None]
    segments = [e["segments"] for e in per if e.get("segments")]
    per_segment = None
    if segments and len(segments) == len(per):
        from hexpipe.analysis.course import aggregate_segments

        per_segment = aggregate_segments(segments)
    row = {"name": _switched_name(ms[0]),
           "per_segment": per_segment,
           "mean_reward": float(np.mean([e["mean_episode_reward"] for e in per])),
           "episode_rewards": [float(e["mean_episode_reward"]) for e in per],
           "terrain_seeds": [e.get("terrain_seed") for e in per],
           "speed": float(np.mean([e["mean_forward_speed"] for e in per])),
           "falls": int(sum(e["falls"] for e in per)), "episodes": len(per),
           "finished": int(sum(bool(e.get("finished")) for e in per)),
           "accuracy": float(np.trace(conf) / max(conf.sum(), 1)),
           "accuracy_pure": float(pure_hits / max(pure_n, 1)),
           "accuracy_pure_per_terrain": per_terrain, "confusion": conf.tolist(),
           "switches": int(sum(m["n_switches"] for m in ms)),
           "delay": {"n": len(delays), "missed": len(delays) - len(found),
                     "mean": float(np.mean(found)) if found else None,
                     "max": float(np.max(found)) if found else None,
                     "within_1s": int(sum(d <= 1.0 for d in found))},
           "reward_config": ms[0].get("reward_config"),
           "reward": (ms[0].get("config") or {}).get("reward"), "seed": args.seed,
           "chunks": [str(p.parent.relative_to(ROOT)) if p.parent.is_relative_to(ROOT)
                      else p.parent.name for p in chunks]}
    (base / "row.json").write_text(json.dumps(row, indent=1) + "\n")
    last = chunks[-1].parent
    for name in ("path_active.png", "path.png"):
        if (last / name).is_file():
            shutil.copyfile(last / name, base / name)
            break


def _eval_row(args, terrain: str, row: str, seed: int = 0, episodes: int | None = None
              ) -> dict:
    from hexpipe.stages import eval as eval_stage
    from hexpipe.stages import switching_eval

    runs = args.runs / terrain.replace(":", "_")
    common = dict(episodes=args.episodes, seed=args.seed, episode_s=args.episode_s,
                  progress=False, sensors=args.sensors, config=args.config)
    if row == "switched":
        out = runs / "switched"
        if args.chunks > 1:
            out = out / f"chunk-{seed}"
            common.update(seed=seed, episodes=episodes)
            done, stamp = out / "metrics.json", out / "inputs.json"
            key = _inputs_key(args, seed, episodes)
            if done.is_file() and stamp.is_file() and json.loads(stamp.read_text()) == key:
                return {}  # this chunk ran before on the same inputs: reused by the merge
        m = switching_eval.run(terrain, args.policies, args.classifier, out=out,
                               hysteresis=args.hysteresis, **common)
        if args.chunks > 1:
            stamp.write_text(json.dumps(key, indent=1) + "\n")
        return _row(_switched_name(m), m, m["classifier"])
    if row.startswith("switched-h"):
        h = int(row[len("switched-h"):])
        m = switching_eval.run(terrain, args.policies, args.classifier, out=runs / row,
                               hysteresis=h, **common)
        return _row(_switched_name(m), m, m["classifier"])
    if row == "oracle":
        m = switching_eval.run(terrain, args.policies, args.classifier, out=runs / "oracle",
                               oracle=True, **common)
        return _row("switched (oracle: true terrain)", m, m["classifier"])
    policy = None if row == "open-loop" else args.policies / row / "policy.onnx"
    out = runs / _dir(row)
    if not _is_course(terrain):  # a single terrain's --config is a whole env section: the
        common["config"] = _scoring_config(args.config, policy, out)  # policy's own + reward
    m = eval_stage.run(terrain, policy, policy is None, out=out, **common)
    m["reward_config"] = str(args.config)
    return _row("open-loop CPG" if policy is None else f"single: {row} policy", m)


def _switched_name(m: dict) -> str:
    """The switched row's name, with the hysteresis its eval ran (metrics.json "switching")."""
    hyst = (m.get("switching") or {}).get("hysteresis")
    return "switched (classifier" + (f", hysteresis {hyst})" if hyst else ")")


def _inputs_key(args, seed: int, episodes: int) -> dict:
    """What a switched chunk's result depends on: a chunk is reused only when all of it is the
    same (a retrained classifier or reshipped policy runs it again)."""
    from hexpipe.hashing import sha256_file
    from hexpipe.runtime.terrain import policy_file

    files = {"classifier": Path(args.classifier), "config": Path(args.config),
             **{lab: policy_file(Path(args.policies), lab) for lab in LABELS}}
    return {"seed": seed, "episodes": episodes, "episode_s": args.episode_s,
            "sensors": args.sensors, "hysteresis": args.hysteresis,
            **{f"{k}_sha256": sha256_file(v) if v is not None and v.is_file() else None
               for k, v in files.items()}}


def _is_course(terrain: str) -> bool:
    from hexpipe.stages.eval_course import is_course_terrain

    return is_course_terrain(terrain)


def _scoring_config(config: Path, policy: Path | None, out: Path) -> Path:
    """A config whose env is the policy's own (its observation, sensing) with the reward of
    `config`: what a single-terrain `hexpipe eval --config` takes as its whole env section."""
    from hexpipe.analysis.rollout import load_policy
    from hexpipe.config import dump_yaml
    from hexpipe.stages.eval_course import reward_of_config

    env = {k: v for k, v in load_policy(policy).env_config.items() if k != "terrain"}
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scoring_config.yaml"
    dump_yaml({"env": {**env, **reward_of_config(config)}}, path)
    return path


def _row(name: str, m: dict, clf: dict | None = None) -> dict:
    per = m["per_episode"]
    row = {"name": name, "mean_reward": m["mean_episode_reward"],
           "episode_rewards": [float(e["mean_episode_reward"]) for e in per],
           "terrain_seeds": [e.get("terrain_seed") for e in per],
           "speed": m["mean_forward_speed"], "falls": int(sum(e["falls"] for e in per)),
           "episodes": len(per), "finished": int(sum(bool(e.get("finished")) for e in per)),
           "reward_config": m.get("reward_config"),
           "reward": (m.get("config") or {}).get("reward"),
           "per_segment": m.get("per_segment")}
    if clf is not None:
        row.update(accuracy=clf["accuracy"], accuracy_pure=clf["accuracy_pure"],
                   accuracy_pure_per_terrain=clf.get("accuracy_pure_per_terrain"),
                   confusion=clf["confusion"], switches=m["n_switches"],
                   delay=m["boundary_delay_s"])
    return row


def _classifier_recipe(classifier: Path) -> dict:
    """What HOW says of the classifier's training, from its config.yaml (beside the ONNX; a
    key it lacks is the `ClassifierConfig` default)."""
    from hexpipe.classify.train import ClassifierConfig
    from hexpipe.config import to_dict

    cfg = to_dict(ClassifierConfig())
    path = classifier.parent / "config.yaml"
    if path.is_file():
        cfg.update(yaml.safe_load(path.read_text()).get("classifier") or {})
    frac = float(cfg["splice_min_new_frac"])
    if int(cfg["hysteresis"]) > 0:
        text = (f"The hysteresis in the metadata ({int(cfg['hysteresis'])}) was set at training "
                "(`--hysteresis`), chosen in closed loop on validation course seeds "
                "(docs/switch_rule_study.md); `hysteresis_sweep` in metrics.json is the offline "
                "trade, and the `hysteresis N` rows show it in closed loop.")
    else:
        text = ("The hysteresis in the metadata is chosen on held-out course episodes "
                "(`hysteresis_sweep`: of the choices with at most one spurious switch per "
                "episode and no boundary missed, the most boundaries within 1 s); the "
                "`hysteresis N` rows show the trade in closed loop.")
    return {"new_pct": f"{100 * frac:g}", "hysteresis_text": text}


HOW = """## How it works

- **Features** (`hexpipe/runtime/terrain.py`, the same code in training and on the robot): each
  policy tick one row of 53 numbers: the policy's 46-number observation (after the robot's
  sensing: bus round-robin joint reads, IMU through its DLPF, the attitude filter, the
  leg-odometry estimator; its quaternion made heading-free), sin/cos of the CPG's gait phase
  (LF hip), the previous action and the accelerometer (the sharpest blind cue for the ground).
  A ring buffer keeps the last `window` rows contiguous (oldest first), so the classifier's
  input is a view, not a copy.
- **Classifier** (`hexpipe train-classifier`, `hexpipe/classify/`): a 1-D CNN over the window
  (3 strided convolutions, flatten, linear, softmax; the training set's feature mean/std inside
  the graph), ONNX opset 13 with metadata `hexpipe.classifier` (labels, window, rate, feature
  layout, hysteresis). Data: sim rollouts on low-grass / rocky / tall-grass, randomized and
  nominal physics, the robot's sensor preset; drivers: every shipped policy and the open-loop
  CPG on every terrain (so the classifier cannot learn "who drives" instead of "which ground"),
  plus training courses (randomized physics, new heightfields: every label-pure window and the
  windows across their real boundaries) and synthetic terrain changes (the tail of one
  terrain's stream joined phase-matched to the head of another's); a window across a change is
  labelled by the new terrain once it fills {new_pct} % of the window. {hysteresis_text}
- **Accuracy on a course** counts windows fully inside one terrain: every row on one segment
  and the whole robot (torso x +- 0.2 m) clear of the 0.5 m blended transition bands.
  Scores in `models/classifier/metrics.json` come from the exported ONNX through the runtime
  classes.
- **Oracle row** (`--oracle`): the same switcher and cross-fade, but the sim's ground-truth
  terrain under the torso decides (window 1, hysteresis 1): what switching these policies can
  reach with a perfect classifier. The per-segment table shows which expert wins where.
- **95 % CI** (`analysis.course.paired_gain_ci`): the gain over the best single row, from a
  percentile bootstrap that resamples the episodes (terrain seeds) jointly for both rows. A
  few episodes carry most of it (a single policy that stalls on one seed loses half that
  episode's reward), so ten episodes leave an interval tens of percent wide: read one row's
  gain against a 10 % threshold with it.
- **Switching** (`PolicySwitcher`): classify every tick; the active policy changes after
  `hysteresis` consecutive decisions for another terrain (default from the classifier's
  metadata); the action cross-fades linearly from the old policy to the new over `blend_ticks`
  (10 = 0.2 s). The CPG is never reset: only the action source changes, and with it the gait
  shape where the policies trained with different joint mappings (a per-terrain hip stroke or
  knee lift: the shipped rocky policy lifts its knees 0.55 rad): the CPG runs the active
  policy's mapping, cross-faded over the same ticks, and its nominal gait rate (the N0 that a0
  scales) where they trained at different ones (the shipped low-grass policy walks a 52-cycle
  gait, the others 60; the classifier's rollouts drive each at its own). Every decision
  is on `/hexpipe/terrain` (label, probabilities, active policy, switched, blend weight).
- **Policy set**: `--policies DIR` needs `DIR/<label>/policy.onnx` (or `DIR/<label>.onnx`, the
  bundle layout) for every label the classifier can output, all with one oscillator network
  (gait, Hopf parameters; the rate may differ), loop rate and action mapping; anything else is
  refused in one line. `hexpipe deploy --policies DIR
  --classifier FILE` ships `policies/<label>.onnx` + `classifier.onnx` in one bundle (manifest,
  `runtime.yaml` `switching:` section, runner command with `--policies/--classifier`).
"""


def _num(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def _rel(path: Path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def _slug(terrain: str) -> str:
    return terrain.replace(":", "_").replace(",", "-")


def _commit(*paths: Path) -> str:
    """The last commit of `paths`, "+ uncommitted changes" when the working tree differs (a
    report generated before its files were committed names the commit it started from)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args, "--", *map(str, paths)], cwd=ROOT,
                              capture_output=True, text=True, check=True).stdout.strip()

    try:
        dirty = git("status", "--porcelain")
        return git("log", "-1", "--format=%h") + (" + uncommitted changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "?"


def _gain_ci_text(row: dict, best: dict | None) -> str:
    """The 95 % interval of `row`'s gain over the best single row, paired over the episodes
    (`analysis.course.paired_gain_ci`); "-" for the best row itself or rows that do not share
    its terrain seeds (e.g. rows read from an older report)."""
    from hexpipe.analysis.course import paired_gain_ci

    if best is None or row is best:
        return "-"
    a, b = row.get("episode_rewards"), best.get("episode_rewards")
    if not a or not b or len(a) != len(b) or len(a) < 2 or (
            row.get("terrain_seeds") != best.get("terrain_seeds")):
        return "-"
    lo, hi = paired_gain_ci(a, b)
    return f"{lo:+.1f} .. {hi:+.1f} %"


def _seed_range(args) -> str:
    """The terrain seeds every row ran: EVAL_TERRAIN_SEED_BASE + --seed + k."""
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE

    first = EVAL_TERRAIN_SEED_BASE + getattr(args, "seed", 0)
    return f"{first}-{first + (args.table_episodes or args.episodes) - 1}"


def _write_md(args, rows: dict, terrains: list[str]) -> None:
    lines = ["# Policy switching: a blind terrain classifier picks the per-terrain policy", "",
             "Generated by `PYTHONPATH=. python scripts/switching_report.py "
             + " ".join(f"--terrain {t}" for t in terrains)
             + f" --episodes {args.episodes}"
             + (f" --seed {args.seed}" if getattr(args, "seed", 0) else "")
             + (f" --episode-s {args.episode_s:g}" if args.episode_s else "")
             + (f" --hysteresis-rows {args.hysteresis_rows}"
                if getattr(args, "hysteresis_rows", "") else "")
             + (" --oracle" if getattr(args, "oracle", False) else "") + "` "
             "(do not edit by hand).", "",
             f"Policies: `models/<terrain>/policy.onnx` at commit "
             f"{_commit(*(args.policies / lab for lab in LABELS))}; "
             f"classifier: `models/classifier/classifier.onnx` at commit "
             f"{_commit(args.classifier)}. Every row: the same "
             f"{args.table_episodes or args.episodes} held-out "
             f"terrain seeds ({_seed_range(args)}), nominal physics, the robot's sensor preset "
             f"(`--sensors {args.sensors}`), one reward for every row: "
             f"`{_rel(args.config)}`'s env reward (each controller keeps its own observation), "
             + (f"{args.episode_s:g} s episodes." if args.episode_s else
                "the `hexpipe eval` default episodes (the time to the finish line at 1.25 x the "
                "target speed: equal durations for every controller up to that speed).")
             + " Rows (each with `--sensors robot --config "
             + _rel(args.config) + "`): `hexpipe eval --terrain T --policies models --classifier "
               "models/classifier/classifier.onnx`, `hexpipe eval --terrain T --policy "
               "models/<terrain>/policy.onnx`, `hexpipe eval --terrain T --open-loop`.", ""]
    lines += HOW.format(**_classifier_recipe(args.classifier)).splitlines() + [""]
    for terrain in terrains:
        singles = [r for r in rows[terrain] if "accuracy" not in r]
        best = max(singles, key=lambda r: r["mean_reward"], default=None)
        base = best["mean_reward"] if best else float("nan")  # the best single or open loop
        lines += [f"## {terrain}", "",
                  "| controller | mean reward | vs best single | 95 % CI (paired bootstrap) | "
                  "speed [m/s] | falls | finished | "
                  "classifier accuracy (pure windows) | switches | boundary delay mean / max [s] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows[terrain]:
            rel = (r["mean_reward"] / base - 1) * 100 if base and base == base else float("nan")
            ci = _gain_ci_text(r, best)
            acc = sw = dl = ""
            if "accuracy" in r:
                acc = f"{r['accuracy'] * 100:.1f}% ({r['accuracy_pure'] * 100:.1f}%)"
                sw = str(r["switches"])
                d = r["delay"]
                dl = ("-" if not d["n"] else
                      f"{d['mean']:.2f} / {d['max']:.2f} ({d['missed']} missed of {d['n']})"
                      if d["mean"] is not None else f"all {d['n']} missed")
            lines.append(f"| {r['name']} | {r['mean_reward']:.1f} | {rel:+.1f}% | {ci} | "
                         f"{r['speed']:.3f} | {r['falls']}/{r['episodes']} | "
                         f"{r.get('finished', 0)}/{r['episodes']} | {acc} | {sw} | "
                         f"{dl} |")
        segs = [r for r in rows[terrain] if r.get("per_segment")]
        if segs:
            first = segs[0]["per_segment"]
            lines += ["", "Per segment (means over the episodes that reached it): reward "
                      "summed over the segment / per second / speed [m/s] (falls):", "",
                      "| controller | " + " | ".join(f"{s['index']}: {s['label']}"
                                                     for s in first) + " |",
                      "|---|" + "---|" * len(first)]
            for r in segs:
                cells = [f"{_num(s['reward'], '.0f')} / {_num(s['reward_per_s'], '.1f')} / "
                         f"{_num(s['mean_forward_speed'], '.3f')} ({s['falls']})"
                         if s["reached"] else "not reached" for s in r["per_segment"]]
                lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
        lines += ["", f"![paths on {terrain} coloured by the active policy]"
                      f"(switching_path_{_slug(terrain)}.png)", ""]
    lines += ["Raw numbers: `docs/switching_results.json`; per run: "
              "`runs/switching-report/<terrain>/<row>/metrics.json`.", ""]
    (args.out / "switching.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
