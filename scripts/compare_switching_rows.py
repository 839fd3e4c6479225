"""Does a candidate policy set switch as well as the reference set? Its switched reward against
the reference's, paired by terrain seed, with a non-inferiority rule fixed on the command line.

Inputs, several per side pooled in the order given (e.g. two seed ranges):
- a `row.json` of scripts/switching_report.py (`<runs>/<terrain>/switched/row.json`), or a
  compact row with the same keys (`terrain_seeds`, `episode_rewards`, `falls`, `reward`: the
  reward weights), such as the committed docs/decisions/*/ rows;
- a `metrics.json` of `hexpipe eval` (its `per_episode` list).

The two sides must run the same terrain seeds (each seed once) scored with the same reward
weights.
The gain is mean(candidate) / mean(reference) - 1 [%], its interval the paired percentile
bootstrap of `analysis.course.paired_gain_ci` (the switching report's).

The rule (why non-inferiority: a candidate set is judged on whether it keeps the switched
reward, docs/method.md "Fifth round", session 19): the candidate **holds** iff the interval's
low end is above -margin and it falls no more often than the reference plus `--max-extra-falls`;
it is **better** iff it holds and the low end is above 0.

    PYTHONPATH=. python scripts/compare_switching_rows.py --candidate C.json [--candidate ...] \
        --reference R.json [--reference ...] [--margin-pct 5] [--max-extra-falls 0] [--out F]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

from hexpipe.analysis.course import paired_gain_ci


def load_row(path: Path) -> dict:
    """(terrain seeds, episode rewards, falls, reward config) of one row or metrics file."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SystemExit(f"{path}: no such file; give a switching report's row.json or an "
                         "eval's metrics.json") from None
    except OSError as err:
        raise SystemExit(f"{path}: cannot read it ({err.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise SystemExit(f"{path}: not JSON ({err})") from None
    try:
        return _row_fields(path, data)
    except (KeyError, TypeError, ValueError) as err:
        raise SystemExit(f"{path}: an episode entry is incomplete ({type(err).__name__}: "
                         f"{err}); give a switching report's row.json or an eval's "
                         "metrics.json") from None


def _row_fields(path: Path, data) -> dict:
    if isinstance(data, dict) and "episode_rewards" in data and "terrain_seeds" in data:
        seeds, rewards, falls = data["terrain_seeds"], data["episode_rewards"], data["falls"]
        reward = data.get("reward")
    elif isinstance(data, dict) and isinstance(data.get("per_episode"), list):
        per = data["per_episode"]
        seeds = [e.get("terrain_seed") for e in per]
        rewards = [e["mean_episode_reward"] for e in per]
        falls = sum(int(e["falls"]) for e in per)
        reward = (data.get("config") or {}).get("reward")
    else:
        raise SystemExit(f"{path}: neither a switching row (terrain_seeds, episode_rewards) nor "
                         "an eval's metrics.json (per_episode)")
    if None in seeds or len(seeds) != len(rewards):
        raise SystemExit(f"{path}: every episode needs its terrain seed and reward")
    if not isinstance(reward, dict):
        raise SystemExit(f"{path}: no reward weights in it; cannot tell what it was scored with")
    return {"path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "terrain_seeds": [int(s) for s in seeds],
            "episode_rewards": [float(r) for r in rewards], "falls": int(falls),
            "reward": reward}


def pool(rows: list[dict], side: str) -> dict:
    """One side's rows as one series, sorted by terrain seed; each seed at most once."""
    by_seed: dict[int, float] = {}
    for row in rows:
        for seed, reward in zip(row["terrain_seeds"], row["episode_rewards"]):
            if seed in by_seed:
                raise SystemExit(f"{side}: terrain seed {seed} appears twice ({row['path']}); "
                                 "give each seed range once")
            by_seed[seed] = reward
    weights = {json.dumps(r["reward"], sort_keys=True) for r in rows}
    if len(weights) > 1:
        raise SystemExit(f"{side}: rows scored with different reward weights: {sorted(weights)}")
    seeds = sorted(by_seed)
    return {"terrain_seeds": seeds, "rewards": np.array([by_seed[s] for s in seeds]),
            "falls": sum(r["falls"] for r in rows), "reward": rows[0]["reward"]}


def compare(candidate: dict, reference: dict, margin_pct: float, max_extra_falls: int) -> dict:
    """The numbers and the verdict of the rule (module docstring)."""
    if candidate["terrain_seeds"] != reference["terrain_seeds"]:
        only_c = sorted(set(candidate["terrain_seeds"]) - set(reference["terrain_seeds"]))
        only_r = sorted(set(reference["terrain_seeds"]) - set(candidate["terrain_seeds"]))
        raise SystemExit(f"the sides are not paired: {len(only_c)} terrain seeds only in the "
                         f"candidate (e.g. {only_c[:3]}), {len(only_r)} only in the reference "
                         f"(e.g. {only_r[:3]}); evaluate both on the same seeds")
    if candidate["reward"] != reference["reward"]:
        raise SystemExit(f"the sides were scored with different reward weights "
                         f"({candidate['reward']} and {reference['reward']}); score both with "
                         "the same --config")
    a, b = candidate["rewards"], reference["rewards"]
    if len(a) < 2:
        raise SystemExit(f"{len(a)} paired episode: a paired interval needs at least 2")
    gain = float((a.mean() / b.mean() - 1.0) * 100.0)
    low, high = paired_gain_ci(a, b)
    falls_ok = candidate["falls"] <= reference["falls"] + max_extra_falls
    holds = bool(low > -margin_pct and falls_ok)
    return {"episodes": len(a), "terrain_seeds": [candidate["terrain_seeds"][0],
                                                  candidate["terrain_seeds"][-1]],
            "candidate_mean_reward": float(a.mean()), "reference_mean_reward": float(b.mean()),
            "candidate_falls": candidate["falls"], "reference_falls": reference["falls"],
            "gain_pct": gain, "gain_ci95_pct": [low, high],
            "reward": candidate["reward"],
            "rule": {"margin_pct": margin_pct, "max_extra_falls": max_extra_falls},
            "holds": holds, "better": bool(holds and low > 0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--candidate", type=Path, action="append", required=True)
    ap.add_argument("--reference", type=Path, action="append", required=True)
    ap.add_argument("--margin-pct", type=float, default=5.0,
                    help="the largest loss the candidate may show [%%] (interval low end)")
    ap.add_argument("--max-extra-falls", type=int, default=0)
    ap.add_argument("--out", type=Path, help="write the verdict and its inputs as JSON")
    args = ap.parse_args()
    if not 0 <= args.margin_pct < 100:
        raise SystemExit(f"--margin-pct {args.margin_pct}: give 0 <= margin < 100")
    if args.max_extra_falls < 0:
        raise SystemExit(f"--max-extra-falls {args.max_extra_falls}: give 0 or more")
    cand_rows = [load_row(p) for p in args.candidate]
    ref_rows = [load_row(p) for p in args.reference]
    result = compare(pool(cand_rows, "candidate"), pool(ref_rows, "reference"),
                     args.margin_pct, args.max_extra_falls)
    low, high = result["gain_ci95_pct"]
    verdict = ("better" if result["better"] else "holds" if result["holds"] else "does not hold")
    print(f"{result['episodes']} paired episodes, terrain seeds {result['terrain_seeds'][0]}-"
          f"{result['terrain_seeds'][1]}: candidate {result['candidate_mean_reward']:.0f} "
          f"(falls: {result['candidate_falls']}), reference {result['reference_mean_reward']:.0f} "
          f"(falls: {result['reference_falls']}), gain {result['gain_pct']:+.1f} % "
          f"({low:+.1f} .. {high:+.1f}): {verdict} (margin {args.margin_pct:g} %, "
          f"extra falls <= {args.max_extra_falls})")
    if args.out:
        result["inputs"] = {"candidate": [{k: r[k] for k in ("path", "sha256")} for r in cand_rows],
                            "reference": [{k: r[k] for k in ("path", "sha256")} for r in ref_rows]}
        args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
