"""Write models/README.md from the shipped models' own files (metrics, configs, run summaries).
Usage: .venv/bin/python scripts/models_readme.py [--runs runs]"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from hexpipe.analysis import acceptance

ROWS = [("mean_episode_reward", "reward (20 s)", "{:.1f}"),
        ("mean_forward_speed", "forward speed [m/s]", "{:.3f}"),
        ("max_lateral_deviation_m", "max lateral deviation, first 2 m [m]", "{:.3f}"),
        ("max_lateral_deviation_episode_m", "max lateral deviation, episode [m]", "{:.3f}"),
        ("falls", "falls", "{:d}"),
        ("time_to_target_speed_s", "time to v_tar +-10 %, walking start [s]", "{:.2f}"),
        ("vertical_accel_std", "vertical accel std [m/s^2]", "{:.3f}"),
        ("roll_angular_accel_std", "roll ang. accel std [rad/s^2]", "{:.2f}"),
        ("pitch_angular_accel_std", "pitch ang. accel std [rad/s^2]", "{:.2f}"),
        ("cost_of_transport", "cost of transport", "{:.2f}")]


# The paper's numbers (Wang et al. 2025): max lateral deviation over 2 m (Figs. 19-21) and time
# to the target speed from standstill (Fig. 15); one definition in hexpipe.analysis.acceptance.
PAPER_LATERAL_M = acceptance.PAPER_LATERAL_M
PAPER_TIME_TO_TARGET_S = acceptance.PAPER_TIME_TO_TARGET_S


def shipping_lines(cfg: dict) -> list[str]:
    """What was set on the model after training (scripts/set_action_filter.py,
    scripts/set_heading_gain.py, scripts/set_start_gate.py)."""
    ship = cfg.get("shipping") or {}
    lines = []
    if "filter_alpha" in ship:  # else nothing set after training (or trained with its filter)
        lines.append(f"- shipped with action filter alpha {ship['filter_alpha']} (trained with "
                     f"{ship['trained_filter_alpha']}; `scripts/set_action_filter.py`, "
                     "docs/method.md \"Action filter\")")
    in_loop = ((cfg.get("env") or {}).get("action_mapping") or {}).get("heading_gain")
    if ship.get("heading_gain") and in_loop:  # the trainer ran it (learn.wrappers)
        lines.append(f"- shipped with a heading hold on a1, gain {ship['heading_gain']} / rad "
                     "(in the training loop, `learn.wrappers.HeadingHoldInLoop`; docs/method.md "
                     "\"Heading hold\")")
    elif ship.get("heading_gain"):
        lines.append(f"- shipped with a heading hold on a1, gain {ship['heading_gain']} / rad "
                     "(set after training; `scripts/set_heading_gain.py`, docs/method.md "
                     "\"Heading hold\")")
    if ship.get("start_gate_radius"):
        lines.append(f"- shipped with a start gate at {ship['start_gate_radius']} R: from "
                     "standstill the CPG runs open loop until every hip reaches it, then the "
                     "filter starts at the policy's action (set after training; "
                     "`scripts/set_start_gate.py`, docs/method.md \"Low grass from standstill\")")
    if ship.get("algo_why"):  # issue 11 item 3: which algorithm ships, and why
        lines.append(f"- algorithm: {ship['algo_why']}")
    return lines


def filter_in_the_loop(cfg: dict) -> str:
    """", action filter A in the loop" for a policy that trained with its action filter."""
    if "filter_alpha" in (cfg.get("shipping") or {}):  # set after training: shipping_lines
        return ""
    alpha = (cfg["resolved_env"].get("action_mapping") or {}).get("filter_alpha", 1.0)
    return f", action filter {alpha} in the loop" if alpha != 1.0 else ""


def reproducing_config(cfg: dict) -> Path | None:
    """The committed configs/*.yaml that, with the model's terrain, seed, steps and
    --init-from, resolves to exactly the model's training config; None if none does (a
    file that is not a training config, e.g. a sweep's, resolves to nothing)."""
    from hexpipe.config import load_yaml, merge, to_dict
    from hexpipe.errors import HexpipeError
    from hexpipe.learn.config import TrainConfig
    from hexpipe.learn.trainer import resolve_train_config

    defaults = to_dict(TrainConfig())
    trained = {k: v for k, v in cfg.items()
               if k not in ("resolved_env", "hexpipe_version", "shipping")}
    extra = {k: cfg[k] for k in ("init_from", "init_from_sha256") if cfg.get(k)}
    for path in sorted(Path("configs").glob("*.yaml")):
        try:
            got = to_dict(resolve_train_config(
                {"terrain": cfg["terrain"], "steps": cfg["steps"], "seed": cfg["seed"],
                 "algo": None, "controller": None}, merge(load_yaml(path), extra)))
        except (HexpipeError, TypeError, ValueError):  # not a training config
            continue
        # fields newer than the model, at their defaults (init_from, keep_snapshots, ...)
        got = {k: v for k, v in got.items() if k in trained or v != defaults.get(k)}
        if yaml.safe_dump(got) == yaml.safe_dump(trained):
            return path
    return None


def selection_lines(cfg: dict, pol: dict) -> list[str]:
    """Which terrain seeds chose the checkpoint, and how many of the metrics' seeds are among
    them (the trainer's periodic eval used the eval seeds until 2026-12-20)."""
    from hexpipe.analysis.rollout import validation_seeds

    ship = cfg.get("shipping") or {}
    seeds = [e["terrain_seed"] for e in pol.get("per_episode", []) if "terrain_seed" in e]
    if "checkpoint_env_steps" in ship:  # a snapshot picked after training, not the trainer's best
        first, last = ship["checkpoint_chosen_on_terrain_seeds"]
        shared = sum(1 for s in seeds if first <= s <= last)
        return [f"- checkpoint: the {ship['checkpoint_env_steps']}-step snapshot, chosen on terrain "
                f"seeds {first}-{last} ({ship['checkpoint_chosen_by']}); {shared} of the "
                f"{len(seeds)} terrain seeds below are among them"]
    chosen = validation_seeds(cfg)
    if not chosen:
        return []
    shared = sum(1 for s in seeds if s in chosen)
    return [f"- checkpoint chosen on terrain seeds {chosen[0]}-{chosen[-1]} (the training's periodic "
            f"evaluation); {shared} of the {len(seeds)} terrain seeds below are among them"
            + (" (so those rows are not fully held out: `hexpipe eval --seed 10` scores fresh "
               "ground only)" if shared else "")]


def gait_shape(env: dict) -> str:
    """The model's CPG joint mapping where it differs from the default (JointMapping's)."""
    from dataclasses import asdict

    from hexpipe.cpg.mapping import JointMapping

    default = asdict(JointMapping())
    mapping = (env.get("cpg") or {}).get("mapping", {})
    return "".join(f", {label} {mapping[key]} rad"
                   for key, label in (("hip_amp_rad", "hip stroke"), ("knee_lift_rad", "knee lift"))
                   if mapping.get(key, default[key]) != default[key])


def wall_from_evaluations(model: Path) -> str:
    """The training wall time from the model's evaluations.csv (its last eval row)."""
    import csv

    path = model / "evaluations.csv"
    rows = list(csv.DictReader(path.open())) if path.is_file() else []
    if not rows:
        return "- wall time: see the run's summary.json"
    last = rows[-1]
    return (f"- wall time on 2 cores: {float(last['wall_s']) / 60:.0f} min to "
            f"{int(last['env_steps'])} env steps (evaluations.csv; the 2 cores were shared with "
            "other training runs)")


def load_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def standing_cell(m: dict) -> str:
    """"1.36 (10/10)": the time from standstill and the episodes that got there."""
    key = "time_to_target_speed_s"
    return (f"{fmt(m.get(key), '{:.2f}')} ({m.get(key + '_n', m.get('episodes'))}"
            f"/{m.get('episodes')})")


def standing60_cell(st60: dict) -> str:
    """The time from standstill over 60 terrain seeds, and the means of its six sets of 10 (the
    first is standing_metrics.json's): how far one 10-seed mean is from the whole."""
    times = [e.get("time_to_target_speed_s") for e in st60["per_episode"]]
    sets = []
    for k in range(0, len(times), 10):
        got = [t for t in times[k:k + 10] if t is not None]
        sets.append(fmt(sum(got) / len(got), "{:.2f}") if got else "-")
    settled = sum(t is not None for t in times)
    return (f"{fmt(st60.get('time_to_target_speed_s'), '{:.2f}')} ({settled}/{len(times)}; "
            f"{' / '.join(sets)})")


def standing60_row(st60: dict, tuned60: dict | None = None) -> str:
    """The 60-seed standing row: the policy, no open-loop cell, the tuned CPG's if given."""
    seeds = [e["terrain_seed"] for e in st60["per_episode"]]
    return (f"| time to v_tar +-10 %, from standstill, {len(seeds)} terrain seeds {min(seeds)}-"
            f"{max(seeds)} [s] (episodes that got there; each 10 seeds' mean) | "
            f"{standing60_cell(st60)} | - |"
            + (f" {standing60_cell(tuned60)} |" if tuned60 else ""))


def tuned_lines(model: Path, tuned_cfg: dict | None) -> list[str]:
    """How the baseline "tuned CPG + hold" was made (tuned_cpg.yaml's search record)."""
    if not tuned_cfg:
        return []
    t = tuned_cfg["tuned_cpg"]
    first, last = t["terrain_seeds"]
    tried = ", ".join(f"{r:g}: {v:.3f}" for r, v in t["tried"])
    return [f"- tuned CPG + hold (the column below; nothing learned): the open-loop CPG at "
            f"{t['rate_cpm']:g} cycles/min (nominal {t['nominal_rate_cpm']:g}) behind the model's "
            f"own heading hold and filter, the rate searched on terrain seeds {first}-{last} "
            f"(walking start, robot sensing; cycles/min: m/s {tried}; "
            f"`scripts/tune_cpg_rate.py`); rerun: `hexpipe eval --open-loop --hold --config "
            f"models/{model.name}/tuned_cpg.yaml --terrain {model.name} --episodes 10 --sensing "
            "robot`"]


def own_rate_lines(model: Path, pol: dict) -> list[str]:
    """For a model trained on another gait rate than the nominal one: its own CPG open loop
    (open_loop_own_rate_metrics.json) beside the policy; not issue 11's baseline."""
    own = load_json(model / "open_loop_own_rate_metrics.json")
    ol_cfg = model / "open_loop.yaml"
    if not own or not ol_cfg.is_file():
        return []
    rates = yaml.safe_load(ol_cfg.read_text())["open_loop"]
    walk = acceptance.check_walking(model.name, pol, own)
    keep = ("stability no worse than open-loop", "lateral below open-loop", "reward above open-loop")
    stab = " / ".join(f"{own[k]:.3f}" if k == "vertical_accel_std" else f"{own[k]:.2f}"
                      for k in acceptance.STABILITY)
    return [f"- the policy's CPG runs at {rates['model_rate_cpm']:g} cycles/min (`cpg.rate_cpm`, "
            f"trained there); the open-loop column is the gait at its nominal "
            f"{rates['nominal_rate_cpm']:g} (`open_loop.yaml`). Its own CPG open loop "
            f"(`hexpipe eval --open-loop --config models/{model.name}/config.yaml --terrain "
            f"{model.name} --episodes 10 --sensing robot`, open_loop_own_rate_metrics.json): "
            f"reward {own['mean_episode_reward']:.1f}, {own['mean_forward_speed']:.3f} m/s, "
            f"lateral (2 m) {own['max_lateral_deviation_m']:.3f} m, vertical / roll / pitch "
            f"{stab}; against it (not issue 11's baseline) the policy's "
            + "; ".join(f"{name}: **{'yes' if walk[name] else 'no'}**" for name in keep)]


def fmt(value, pattern):
    if value is None:
        return "-"
    return pattern.format(int(value)) if pattern == "{:d}" else pattern.format(value)


def classifier_section(folder: Path) -> list[str]:
    """The terrain classifier's lines (models/classifier: metrics.json, config.yaml)."""
    m = load_json(folder / "metrics.json")
    if not m:
        return []
    from hexpipe.classify.train import ClassifierConfig
    from hexpipe.config import to_dict

    # a key the file lacks (an older classifier) is the ClassifierConfig default
    cfg = {**to_dict(ClassifierConfig()),
           **yaml.safe_load((folder / "config.yaml").read_text())["classifier"]}
    d = m["detection_delay"]
    pct = lambda acc: " / ".join(f"{acc[t] * 100:.1f} %" for t in m["labels"])  # noqa: E731
    return ["## classifier", "",
            "![held-out confusion matrix](classifier/confusion.png)", "",
            f"The blind terrain classifier for policy switching (`hexpipe run --policies models "
            f"--classifier models/classifier/classifier.onnx`; docs/switching.md): a 1-D CNN "
            f"({m['export']['parameters']} parameters, width {cfg['width']}, first-conv stride "
            f"{cfg['stem_stride']}) over the last {cfg['window']} policy ticks of 53 "
            f"features, ONNX opset {m['export']['opset']}. Rollouts: {m['train_episodes']} "
            f"training episodes, drivers {', '.join(m['drivers'])} in their own env (action "
            f"filter, attitude input), robot sensing.", "",
            "| held-out set | " + " / ".join(m["labels"]) + " |", "|---|---|",
            f"| randomized physics | {pct(m['heldout_randomized']['accuracy_per_terrain'])} |",
            f"| nominal physics | {pct(m['heldout_nominal']['accuracy_per_terrain'])} |",
            f"| course, windows clear of the transitions | "
            f"{pct(m['heldout_course']['accuracy_per_terrain'])} |", "",
            f"Detection delay after a boundary ({d['n']} boundaries of {cfg['course_episodes']} "
            f"held-out course episodes, hysteresis {m['hysteresis']}): mean {d['mean_s']:.2f} s, "
            f"p95 {d['p95_s']:.2f} s, max {d['max_s']:.2f} s, {d['within_1s']} of {d['n']} within "
            f"1 s, {d['missed']} missed. Retrain: `hexpipe train-classifier --out "
            f"models/classifier --window {cfg['window']} --width {cfg['width']} --epochs "
            f"{cfg['epochs']} --stem-stride "
            f"{cfg['stem_stride']} --splice-min-new-frac "
            f"{cfg['splice_min_new_frac']:g}"
            + (f" --hysteresis {cfg['hysteresis']}" if cfg["hysteresis"] else "")
            + " --force`.", ""]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=Path, default=Path("runs"))
    args = parser.parse_args()
    Path("models/README.md").write_text(render(args.runs))
    print("wrote models/README.md")


def render(runs: Path) -> str:
    """models/README.md's text from models/ (run summaries from `runs` where a run there
    trained a shipped model with the same config)."""
    out = ["# Shipped policies", "",
           "One CPG+SAC policy per terrain, trained with `hexpipe train --config "
           "configs/shipped.yaml` on this project's 2-core, no-GPU machine under the robot's own "
           "sensing (joints read round-robin on the LX bus, the `train` sensor preset, the "
           "attitude filter's orientation -- `attitude heading_free`: yaw removed; "
           "`attitude heading_relative`: on a gyro whose bias was averaged at standstill before "
           "the walk, yaw from the walk's start heading -- and the IMU + leg-odometry body "
           "velocity). Each folder "
           "holds `policy.zip` (SB3, the best deterministic eval checkpoint), `config.yaml` (the "
           "resolved training config: everything needed to reproduce it from the seed), "
           "`metrics.json` (`hexpipe eval --episodes 10 --sensing robot`: 10 held-out terrain "
           "seeds, 20 s episodes, nominal physics, the robot's sensing: LX bus round-robin, "
           "estimated velocity, the JetHexa's sensor preset), `standing_metrics.json` (the same "
           "with `--start standing`: from standstill, the CPG at rest), "
           "`standing60_metrics.json` (the standing start on 60 terrain seeds, 900000-900059: a "
           "10-seed mean of the time from standstill moves by about +-0.1 s with the seeds), "
           "`open_loop_metrics.json` / `open_loop_standing_metrics.json` (the open-loop CPG on "
           "the same seeds, sensing and reward weights, the gait at its nominal rate, the "
           "tripod's 60 cycles/min: the paper's baseline and issue 11's; `--config "
           "<model>/config.yaml`, or `--config <model>/open_loop.yaml` for a model trained on "
           "another `cpg.rate_cpm`, whose own CPG's open loop is "
           "`open_loop_own_rate_metrics.json`: `scripts/open_loop_config.py`), "
           "`fresh_metrics.json` / `open_loop_fresh_metrics.json` (the walking start on 10 more "
           "terrain seeds, `--seed 10`, none of which chose the checkpoint), "
           "`tuned_cpg_metrics.json` / `tuned_cpg_standing_metrics.json` / "
           "`tuned_cpg_standing60_metrics.json` (the baseline \"tuned "
           "CPG + hold, nothing learned\": the open-loop CPG at the gait rate that walks v_tar, "
           "searched on other seeds and kept in `tuned_cpg.yaml`, behind the model's own heading "
           "hold: `bash scripts/ship_tuned_cpg.sh <terrain>`; `tuned_cpg.onnx` is the same "
           "controller as a policy file for `hexpipe run` / `hexpipe deploy --policy`), "
           "`learning_curve.png`, `evaluations.csv`, and `policy.onnx` (`hexpipe export`, parity "
           "checked) for the robot.", "",
           "Ship a run: `bash scripts/ship_model.sh runs/<run> <terrain>`; regenerate the clips "
           "(`walk.gif`): `MUJOCO_GL=egl .venv/bin/python scripts/model_clips.py`, then this page: "
           "`.venv/bin/python scripts/models_readme.py`. Time to v_tar: the first time the "
           "forward speed (centred mean over one actual gait cycle of the CPG: the policy sets the "
           "gait rate) is within 10 % of v_tar and "
           "stays there for 1 s; the paper's own reading (\"needs 1.2 s to accelerate to the target "
           "speed\", then oscillating near it) is the first time that mean reaches 90 % of v_tar. "
           "At ~0.1 m/s a 20 s episode travels about 2 m, so the first-2-m lateral deviation "
           "covers about the paper's 2 m corridor.", ""]
    for model in sorted(p for p in Path("models").iterdir()
                        if (p / "metrics.json").is_file() and (p / "policy.zip").is_file()):
        cfg = yaml.safe_load((model / "config.yaml").read_text())
        pol = json.loads((model / "metrics.json").read_text())
        ol = json.loads((model / "open_loop_metrics.json").read_text())
        pol_st = load_json(model / "standing_metrics.json")
        ol_st = load_json(model / "open_loop_standing_metrics.json")
        st60 = load_json(model / "standing60_metrics.json")
        fresh = load_json(model / "fresh_metrics.json")  # seeds that chose nothing
        ol_fresh = load_json(model / "open_loop_fresh_metrics.json")
        # the baseline "tuned CPG + heading hold, nothing learned" (scripts/ship_tuned_cpg.sh)
        tuned = load_json(model / "tuned_cpg_metrics.json")
        tuned_st = load_json(model / "tuned_cpg_standing_metrics.json")
        tuned_cfg = (yaml.safe_load((model / "tuned_cpg.yaml").read_text())
                     if tuned and (model / "tuned_cpg.yaml").is_file() else None)
        if tuned_cfg is None:
            tuned = tuned_st = {}
        run, summary = None, {}
        for candidate in runs.glob(f"{model.name}-*"):
            if (candidate / "summary.json").is_file() and \
                    yaml.safe_load((candidate / "config.yaml").read_text()) == cfg:
                summary = json.loads((candidate / "summary.json").read_text())
                run = candidate
        env = cfg.get("resolved_env", {})
        vel = env.get("sensors", {}).get("lin_vel_source", "true")
        source = reproducing_config(cfg)
        cmd = (f"hexpipe train --terrain {cfg['terrain']} --seed {cfg['seed']} --steps "
               f"{cfg['steps']} --config {source or f'models/{model.name}/config.yaml'}")
        kept = "" if source else (" (an earlier configs/shipped.yaml; kept because the "
                                  "policy retrained under today's was not better)")
        if cfg.get("init_from"):
            cmd += f" --init-from <the policy with sha256 {cfg['init_from_sha256'][:12]}...>"
        bus = env.get("sensors", {}).get("bus", "ideal")
        preset = env.get("sensors", {}).get("preset", "train")
        lam = env.get("reward", {})
        out += [f"## {model.name}", ""]
        if (model / "walk.gif").is_file():  # scripts/model_clips.py
            out += [f"![{model.name} policy walking]({model.name}/walk.gif)", "",
                    f"`{model.name}/walk.gif`: the policy on held-out terrain seed 900000, "
                    "robot sensing, walking start (`scripts/model_clips.py`; any episode: "
                    "`hexpipe eval ... --video walk.mp4`).", ""]
        out += [
                f"- trained with: `{cmd}`{kept} ({cfg['algo'].upper()} + {cfg['controller']}, seed "
                f"{cfg['seed']}, {cfg['steps']} env steps, domain randomization "
                f"{'on' if env.get('randomization', {}).get('enabled') else 'off'}, body velocity "
                f"from {'the IMU + leg-odometry estimator' if vel == 'estimated' else 'ground truth + noise'}, "
                f"bus {bus}, sensor preset {preset}, attitude "
                f"{env.get('sensors', {}).get('attitude_obs', 'quat')}, lambda_v "
                f"{lam.get('lambda_v')}, r_v speed scale {lam.get('speed_scale_mps', 1.0)} m/s, "
                f"lambda_theta {lam.get('lambda_theta')}, speed window "
                f"{lam.get('speed_window_s', 0.0)} s, lambda_action_rate "
                f"{lam.get('lambda_action_rate', 0.0)}"
                + (f", lambda_body_rate {lam['lambda_body_rate']}" if lam.get("lambda_body_rate")
                   else "")
                + gait_shape(env) + ", standing starts "
                f"{env.get('standing_start_prob', 0.0)}{filter_in_the_loop(cfg)})",
                *shipping_lines(cfg), *selection_lines(cfg, pol),
                f"- wall time on 2 cores: {summary.get('wall_s', float('nan')) / 60:.0f} min"
                f" (run `{run}`; the 2 cores were shared with other training runs)" if summary else
                wall_from_evaluations(model), *tuned_lines(model, tuned_cfg),
                *own_rate_lines(model, pol), "",
                "| metric | policy | open-loop CPG |" + (" tuned CPG + hold |" if tuned else "")
                + (" policy, fresh seeds | open-loop, fresh seeds |" if fresh else ""),
                "|---|---|---|" + ("---|" if tuned else "") + ("---|---|" if fresh else "")]
        for key, label, pattern in ROWS:
            out.append(f"| {label} | {fmt(pol.get(key), pattern)} | {fmt(ol.get(key), pattern)} |"
                       + (f" {fmt(tuned.get(key), pattern)} |" if tuned else "")
                       + (f" {fmt(fresh.get(key), pattern)} | {fmt(ol_fresh.get(key), pattern)} |"
                          if fresh else ""))
        key = "time_to_target_speed_s"
        if pol_st:
            out.append("| time to v_tar +-10 %, from standstill [s] (episodes that got there) | "
                       + " | ".join(standing_cell(m) for m in
                                    [pol_st, ol_st] + ([tuned_st] if tuned_st else [])) + " |")
            first = "time_to_reach_target_speed_s"
            if first in pol_st:
                out.append("| time to first reach 90 % of v_tar, from standstill [s] (the paper's "
                           f"reading of Fig. 15) | {fmt(pol_st.get(first), '{:.2f}')} | "
                           f"{fmt(ol_st.get(first), '{:.2f}')} |"
                           + (f" {fmt(tuned_st.get(first), '{:.2f}')} |" if tuned_st else ""))
        if st60:
            tuned60 = load_json(model / "tuned_cpg_standing60_metrics.json") if tuned else {}
            out.append(standing60_row(st60, tuned60) + (" - |" if tuned and not tuned60 else ""))
        paper = (f"paper: lateral {PAPER_LATERAL_M.get(model.name)} m over 2 m, "
                 f"{PAPER_TIME_TO_TARGET_S.get(model.name)} s from standstill")
        checks = (acceptance.check_targets(model.name, pol, pol_st, ol).items()
                  if pol_st else [])
        out += ["", f"Acceptance (issue 11's targets, hexpipe.analysis.acceptance; {paper}): "
                + "; ".join(f"{name}: **{'yes' if ok else 'no'}**" for name, ok in checks)
                + ".", ""]
        if pol_st and tuned and tuned_st:  # what the learned layer adds
            versus = acceptance.check_against_baseline(pol, pol_st, tuned, tuned_st,
                                                       float(env.get("v_tar_mps", 0.1)))
            out += ["Against the tuned CPG + hold (nothing learned; not one of issue 11's "
                    "targets: what the learned layer adds), the policy's "
                    + "; ".join(f"{name}: **{'yes' if ok else 'no'}**"
                                for name, ok in versus.items()) + ".", ""]
        if fresh and ol_fresh:  # the walking-start targets on the fresh seeds
            seeds = [e["terrain_seed"] for e in fresh["per_episode"]]
            walk = acceptance.check_walking(model.name, fresh, ol_fresh)
            out += [f"The same walking-start targets on the fresh terrain seeds {min(seeds)}-"
                    f"{max(seeds)} (`hexpipe eval ... --seed 10`; none of them chose the "
                    "checkpoint): " + "; ".join(f"{name}: **{'yes' if ok else 'no'}**"
                                                for name, ok in walk.items()) + ".", ""]
    out += classifier_section(Path("models/classifier"))
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    main()
