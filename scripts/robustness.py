"""Robustness matrix of the shipped policies -> docs/robustness.json + docs/robustness.md.

Each shipped policy (models/<terrain>/) runs `hexpipe eval`'s episodes (held-out terrain seeds,
deterministic policy) in every cell: ideal and robot sensing at nominal physics, each
randomization range (configs' `RandomizationConfig`) at its low and its high end with the rest
nominal (robot sensing), 2x the default push, and +1 / +3 ticks of action latency. The open-loop
CPG runs the same cells for reference, and so does the baseline "tuned CPG + hold, nothing
learned" where the model folder has one (tuned_cpg.yaml: scripts/ship_tuned_cpg.sh).

Usage: .venv/bin/python scripts/robustness.py [--episodes 3] [--episode-s 20] [--models models]
       .venv/bin/python scripts/robustness.py --render   # docs/robustness.md from the JSON
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
TERRAINS = ("low-grass", "rocky", "tall-grass")


def cells() -> list[tuple[str, str, dict]]:
    """(cell name, sensing, PhysicalParams overrides) in table order."""
    from hexpipe.sim.randomization import RandomizationConfig

    r = RandomizationConfig()
    out = [("nominal, ideal sensing", "ideal", {}), ("nominal, robot sensing", "robot", {})]
    scalar = ("friction", "torso_mass_scale", "damping_scale", "frictionloss_scale",
              "torque_scale", "sensor_noise_scale")
    per_joint = ("link_mass_scale", "kp_scale")
    for name in scalar + per_joint:
        lo, hi = getattr(r, name)
        for end, value in (("low", lo), ("high", hi)):
            v = (float(value),) * 18 if name in per_joint else float(value)
            out.append((f"{name} {end} ({value:g})", "robot", {name: v}))
    c = r.torso_com_offset_m
    out += [(f"torso CoM offset (+{c:g}, +{c:g}) m", "robot", {"torso_com_offset_m": (c, c)}),
            (f"torso CoM offset (-{c:g}, -{c:g}) m", "robot",
             {"torso_com_offset_m": (-c, -c)})]
    b = r.gyro_bias_radps
    out += [(f"gyro bias +{b:g} rad/s (all axes)", "robot", {"gyro_bias_radps": (b,) * 3}),
            (f"gyro bias -{b:g} rad/s (all axes)", "robot", {"gyro_bias_radps": (-b,) * 3})]
    lat = r.obs_latency_steps[1]
    out.append((f"observation latency {lat} tick (range high end)", "robot",
                {"obs_latency_steps": lat}))
    interval = sum(r.push_interval_s) / 2
    out.append((f"2x default push ({2 * r.push_force_n:g} N, every {interval:g} s)", "robot",
                {"push_force_n": 2 * r.push_force_n, "push_interval_s": interval,
                 "push_duration_s": r.push_duration_s}))
    out += [("action latency +1 tick", "robot", {"action_latency_steps": 1}),
            ("action latency +3 ticks", "robot", {"action_latency_steps": 3})]
    return out


def run(models: Path, episodes: int, episode_s: float, open_loop: bool = True,
        terrains: tuple[str, ...] = TERRAINS, on_terrain=None) -> dict:
    from hexpipe.hashing import sha256_file
    from hexpipe.stages import eval as stage

    result = {"episodes": episodes, "episode_s": episode_s, "open_loop": open_loop,
              "terrains": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for terrain in terrains:
            model = models / terrain
            if not (model / "policy.zip").is_file():
                continue
            tuned = model / "tuned_cpg.yaml"
            rows = []
            for name, sensing, overrides in cells():
                params = None
                if overrides:
                    params = tmp / "params.yaml"
                    params.write_text(yaml.safe_dump({k: list(v) if isinstance(v, tuple) else v
                                                      for k, v in overrides.items()}))
                row = {"cell": name, "sensing": sensing, "params": overrides}
                # (who, policy, the open loop's config, behind its heading hold)
                runs = [("policy", model, None, False)]
                if open_loop:  # the gait at its nominal rate, as models/README.md's column
                    # (scripts/open_loop_config.py: open_loop.yaml where the model's CPG
                    # runs another rate)
                    ol_cfg = model / "open_loop.yaml"
                    runs.append(("open_loop", None,
                                 ol_cfg if ol_cfg.is_file() else model / "config.yaml", False))
                    if tuned.is_file():
                        runs.append(("tuned_cpg", None, tuned, True))
                row["open_loop"] = {}
                for who, policy, config, hold in runs:
                    m = stage.run(terrain, policy, policy is None, episodes=episodes,
                                  out=tmp / "eval", episode_s=episode_s, progress=False,
                                  params=params, sensing=sensing, config=config, hold=hold)
                    row[who] = {k: m.get(k) for k in ("mean_forward_speed", "falls",
                                                      "max_lateral_deviation_m",
                                                      "max_lateral_deviation_episode_m")}
                rows.append(row)
                print(f"{terrain:10s} {name:45s} policy {row['policy']['mean_forward_speed']:.3f}"
                      f" m/s falls {row['policy']['falls']}", flush=True)
            result["terrains"][terrain] = {"policy_sha256": sha256_file(model / "policy.zip"),
                                           "rows": rows}
            if open_loop and tuned.is_file():
                result["terrains"][terrain]["tuned_cpg"] = {
                    "sha256": sha256_file(tuned),
                    "rate_cpm": yaml.safe_load(tuned.read_text())["tuned_cpg"]["rate_cpm"]}
            if on_terrain is not None:  # e.g. write what is done so far
                on_terrain(result)
    return result


def render(data: dict) -> str:
    lines = ["# Robustness matrix of the shipped policies", "",
             "Generated by `scripts/robustness.py` (do not edit; `--render` rewrites it from "
             "docs/robustness.json). Each cell: the policy in models/<terrain>/ and, in "
             "brackets, the open-loop CPG (the gait at its nominal rate, as in models/README.md; "
             "\"-\" where the run skipped it) and, after the "
             "semicolon, the baseline \"tuned CPG + hold, nothing learned\" (the open-loop CPG "
             "at the rate models/<terrain>/tuned_cpg.yaml records, behind the model's heading "
             "hold; models/README.md), over "
             f"{data['episodes']} held-out terrain seeds x {data['episode_s']:g} s "
             "(`hexpipe eval` episodes, deterministic policy); speed = mean forward speed "
             "[m/s], falls summed, lateral = max lateral deviation over the first 2 m [m]. "
             "Parameter cells change one randomization range to its end, the rest nominal, "
             "under the robot's sensing (LX bus round-robin, estimated velocity, robot "
             "sensor preset).", ""]
    for terrain, block in data["terrains"].items():
        pol = [r["policy"] for r in block["rows"]]
        speeds = [p["mean_forward_speed"] for p in pol if p.get("mean_forward_speed") is not None]
        lat = [(p.get("max_lateral_deviation_m") or 0.0, r["cell"])
               for p, r in zip(pol, block["rows"])]
        summary = (f"Policy over all cells: speed {min(speeds):.3f}-{max(speeds):.3f} m/s, "
                   f"{sum(p.get('falls') or 0 for p in pol)} falls, largest lateral deviation "
                   f"{max(lat)[0]:.3f} m ({max(lat)[1]})." if speeds else "")
        tuned = [r["tuned_cpg"] for r in block["rows"] if "tuned_cpg" in r]
        if tuned:
            t_speeds = [t["mean_forward_speed"] for t in tuned]
            t_lat = [(t.get("max_lateral_deviation_m") or 0.0, r["cell"])
                     for t, r in zip(tuned, block["rows"])]
            summary += (f" Tuned CPG + hold ({block['tuned_cpg']['rate_cpm']:g} cycles/min): "
                        f"speed {min(t_speeds):.3f}-{max(t_speeds):.3f} m/s, "
                        f"{sum(t.get('falls') or 0 for t in tuned)} falls, largest lateral "
                        f"deviation {max(t_lat)[0]:.3f} m ({max(t_lat)[1]}).")
        head = "policy (open loop; tuned CPG + hold)" if tuned else "policy (open loop)"
        lines += [f"## {terrain}", "", summary, "",
                  f"| cell | speed [m/s]: {head} | falls | lateral (2 m) [m] |",
                  "|---|---|---|---|"]
        for row in block["rows"]:
            p, o, t = row["policy"], row["open_loop"], row.get("tuned_cpg")

            def f(key, pattern, p=p, o=o, t=t):
                a, b = p.get(key), o.get(key)
                fa = "-" if a is None else pattern.format(a)
                fb = "-" if b is None else pattern.format(b)
                if t is None:
                    return f"{fa} ({fb})"
                c = t.get(key)
                return f"{fa} ({fb}; {'-' if c is None else pattern.format(c)})"

            lines.append(f"| {row['cell']} | {f('mean_forward_speed', '{:.3f}')} | "
                         f"{f('falls', '{:d}')} | {f('max_lateral_deviation_m', '{:.3f}')} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def merged(previous: dict | None, fresh: dict) -> dict:
    """`fresh` plus the terrains of `previous` it did not run (`--terrains rocky` re-runs one
    policy and keeps the others' rows), when both used the same episodes, length and open-loop
    setting; otherwise `fresh` alone (one table, one protocol)."""
    same = previous and all(previous.get(k) == fresh.get(k)
                            for k in ("episodes", "episode_s", "open_loop"))
    if not same:
        return fresh
    both = {**previous.get("terrains", {}), **fresh.get("terrains", {})}
    return {**fresh, "terrains": {t: both[t] for t in TERRAINS if t in both}}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--episode-s", type=float, default=20.0)
    parser.add_argument("--models", type=Path, default=ROOT / "models")
    parser.add_argument("--render", action="store_true", help="only rewrite the markdown")
    parser.add_argument("--terrains", nargs="+", default=list(TERRAINS), choices=TERRAINS)
    parser.add_argument("--no-open-loop", action="store_true",
                        help="policies only (half the time; no open-loop reference column)")
    args = parser.parse_args()
    js, md = ROOT / "docs" / "robustness.json", ROOT / "docs" / "robustness.md"
    if args.render:
        data = json.loads(js.read_text())
    else:
        if args.episodes < 1 or args.episode_s <= 0:
            raise SystemExit("error: --episodes must be >= 1 and --episode-s > 0")
        start = time.perf_counter()
        previous = json.loads(js.read_text()) if js.is_file() else None

        def save(partial: dict) -> None:
            partial["wall_s"] = round(time.perf_counter() - start, 1)
            partial = merged(previous, partial)
            js.write_text(json.dumps(partial, indent=1) + "\n")
            md.write_text(render(partial))

        data = run(args.models, args.episodes, args.episode_s, open_loop=not args.no_open_loop,
                   terrains=tuple(args.terrains), on_terrain=save)
        save(data)
        data = merged(previous, data)
    md.write_text(render(data))
    print(f"wrote {md}")


if __name__ == "__main__":
    main()
