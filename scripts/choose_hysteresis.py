"""Choose a classifier's switching hysteresis in closed loop, by the rule of docs/method.md
(session 10, applied again at later retrains): on validation course seeds that no switching
report uses (terrain seeds 900100.., `--seed 100`), the calmest hysteresis whose mean boundary
delay is at most MAX_DELAY_S on every course, with no boundary missed.

Each cell is `hexpipe eval --terrain COURSE --policies P --classifier C --episodes N --seed S
--sensors robot --config configs/shipped.yaml --hysteresis H` (stages.switching_eval.run). Run it
before a switching set's test seeds, and ship the choice in the classifier's metadata
(`hexpipe train-classifier --hysteresis H --data <its rollout cache>` retrains it to the same
weights). Writes OUT/choice.json (every cell, the rule, the choice) and each cell's eval under
OUT/<course>/h<H>/.

    PYTHONPATH=. python scripts/choose_hysteresis.py --policies models \\
        --classifier models/classifier [--hysteresis 5,8,12] [--jobs 2] [--out DIR]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hexpipe import jsonio
from hexpipe.atomic import write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
COURSES = ("course", "course:low-grass,rocky,tall-grass:1")  # the switching report's two
MAX_DELAY_S = 1.0  # issue 14: a switch within about a second of the boundary
RULE = ("the calmest (largest) hysteresis whose mean boundary delay is <= {max_delay_s} s on "
        "every course, with no boundary missed")


def parse_hysteresis(text: str) -> list[int]:
    try:
        values = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise SystemExit(f"--hysteresis {text!r}: give whole numbers separated by commas, "
                         "e.g. 5,8,12") from None
    if not values or values[0] < 1:
        raise SystemExit(f"--hysteresis {text!r}: give at least one value, each >= 1")
    return values


def cell_row(course: str, hysteresis: int, metrics: dict) -> dict:
    """One cell of the table from a switched eval's metrics.json."""
    delay = metrics["boundary_delay_s"]
    return {"course": course, "hysteresis": hysteresis,
            "reward": metrics["mean_episode_reward"], "falls": metrics["falls"],
            "switches": metrics["n_switches"], "boundaries": delay["n"],
            "missed": delay["missed"], "delay_mean_s": delay["mean"], "delay_max_s": delay["max"]}


def passes(row: dict, max_delay_s: float) -> bool:
    # a cell whose episodes crossed no boundary cannot show a delay, so it cannot pass
    return (row["boundaries"] > 0 and row["missed"] == 0 and row["delay_mean_s"] is not None
            and row["delay_mean_s"] <= max_delay_s)


def choose(rows: list[dict], max_delay_s: float = MAX_DELAY_S) -> int | None:
    """The rule: the largest hysteresis that passes on every course it ran on; None if none."""
    by_h: dict[int, list[dict]] = {}
    for row in rows:
        by_h.setdefault(row["hysteresis"], []).append(row)
    ok = [h for h, cells in by_h.items() if all(passes(c, max_delay_s) for c in cells)]
    return max(ok) if ok else None


def _cell(job: tuple) -> dict:
    from hexpipe.stages import switching_eval

    course, h, args = job
    out = args.out / course.replace(":", "_") / f"h{h}"
    metrics = switching_eval.run(course, args.policies, args.classifier, episodes=args.episodes,
                                 seed=args.seed, out=out, episode_s=args.episode_s,
                                 progress=False, sensors="robot", hysteresis=h,
                                 config=args.config)
    row = cell_row(course, h, metrics)
    mean = "-" if row["delay_mean_s"] is None else f"{row['delay_mean_s']:.2f}"
    print(f"{course} h{h}: reward {row['reward']:.0f}, falls {row['falls']}, switches "
          f"{row['switches']}, delay mean {mean} s, missed {row['missed']} of "
          f"{row['boundaries']}", flush=True)
    return row


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", type=Path, default=ROOT / "models")
    ap.add_argument("--classifier", type=Path, default=ROOT / "models" / "classifier")
    ap.add_argument("--hysteresis", default="5,8,12")
    ap.add_argument("--course", action="append", default=None,
                    help=f"default: {', '.join(COURSES)}")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=100,
                    help="first episode seed; terrain seeds 900000 + seed onward (validation: "
                         "the switching report tests on 0..39 and the fresh check on 60..179)")
    ap.add_argument("--episode-s", type=float, default=None,
                    help="default: each course's time to its finish line")
    ap.add_argument("--max-delay-s", type=float, default=MAX_DELAY_S)
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "shipped.yaml")
    ap.add_argument("--jobs", type=int, default=1, help="cells evaluated in parallel")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "hysteresis-choice")
    args = ap.parse_args(argv)
    values = parse_hysteresis(args.hysteresis)
    if args.episodes < 1 or args.jobs < 1:
        raise SystemExit("--episodes and --jobs must be >= 1")
    from hexpipe.errors import HexpipeError
    from hexpipe.runtime.terrain import TerrainClassifier

    try:  # a folder means its classifier.onnx; a missing file is one line, before any rollout
        args.classifier = TerrainClassifier(args.classifier).path
    except HexpipeError as e:
        raise SystemExit(str(e)) from None
    if not args.policies.is_dir():
        raise SystemExit(f"--policies {args.policies} is not a folder of <terrain>/policy.onnx")
    jobs = [(c, h, args) for c in (args.course or COURSES) for h in values]
    if args.jobs > 1:
        with ProcessPoolExecutor(min(args.jobs, len(jobs))) as pool:
            rows = list(pool.map(_cell, jobs))
    else:
        rows = [_cell(j) for j in jobs]
    chosen = choose(rows, args.max_delay_s)
    result = {"rule": RULE.format(max_delay_s=args.max_delay_s), "chosen": chosen,
              "hysteresis": values, "courses": list(args.course or COURSES),
              "episodes": args.episodes, "seed": args.seed,
              "policies": str(args.policies), "classifier": str(args.classifier),
              "config": str(args.config), "rows": rows}
    write_text_atomic(args.out / "choice.json", jsonio.dumps(result, indent=1) + "\n")
    if chosen is None:
        raise SystemExit(f"no hysteresis in {values} passes ({result['rule']}); try smaller "
                         f"values, or see {args.out / 'choice.json'}")
    print(f"chosen: hysteresis {chosen} ({result['rule']}); {args.out / 'choice.json'}")
    return result


if __name__ == "__main__":
    main()
