"""Tune the open-loop CPG's gait rate for a shipped model's terrain: the baseline "tuned CPG +
heading hold, nothing learned" that models/README.md puts beside each policy (docs/method.md "A
tuned CPG with the heading hold").

The open-loop CPG (action 0) behind the model's own heading hold, action filter, sensing and
reward weights is evaluated on screening terrain seeds (default 900040-900049: none of the
models/README.md rows' 900000-900019), walking start, robot sensing; the rate is searched
(hexpipe.analysis.rate_search) until the mean forward speed is within 0.002 m/s of v_tar.
Writes <model>/tuned_cpg.yaml: the model's resolved env with that `cpg.rate_cpm` (what `hexpipe
eval --open-loop --hold --config <model>/tuned_cpg.yaml` reads) and the search under
`tuned_cpg:`. scripts/ship_model.sh then evaluates it on the rows' seeds.
  PYTHONPATH=. .venv/bin/python scripts/tune_cpg_rate.py models/low-grass
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from hexpipe.analysis.rate_search import config_at_rate, env_rate_cpm, tune_rate
from hexpipe.config import dump_yaml
from hexpipe.errors import HexpipeError
from hexpipe.shipping import load_model_config
from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE

SCREEN_SEED = 40  # `hexpipe eval --seed 40`: terrain seeds 900040.. (the rows use 900000-900019)


def tune(model: Path, seed: int = SCREEN_SEED, episodes: int = 10, progress: bool = True) -> dict:
    from hexpipe.stages import eval as eval_stage

    _, config, env = load_model_config(model)
    if not (env.get("action_mapping") or {}).get("heading_gain"):
        raise HexpipeError(f"{model} ships no heading hold (action_mapping.heading_gain); the "
                           "tuned baseline is the CPG behind the model's own hold")
    nominal = env_rate_cpm(env)
    with tempfile.TemporaryDirectory() as tmp:
        def measure(rate_cpm: float) -> float:
            path = dump_yaml(config_at_rate(config, rate_cpm), Path(tmp) / f"{rate_cpm:g}.yaml")
            metrics = eval_stage.run(config["terrain"], None, True, episodes=episodes, seed=seed,
                                     out=Path(tmp) / f"eval-{rate_cpm:g}", progress=progress,
                                     sensing="robot", config=path, hold=True)
            print(f"{config['terrain']}: {rate_cpm:g} cycles/min -> "
                  f"{metrics['mean_forward_speed']:.4f} m/s")
            return metrics["mean_forward_speed"]

        search = tune_rate(measure, nominal, float(env.get("v_tar_mps", 0.1)))
    out = config_at_rate(config, search["rate_cpm"])
    first = EVAL_TERRAIN_SEED_BASE + seed
    out["tuned_cpg"] = {**search, "nominal_rate_cpm": nominal, "seed": seed,
                        "episodes": episodes, "terrain_seeds": [first, first + episodes - 1],
                        "start": "walking", "sensing": "robot", "heading_hold": True,
                        "by": "scripts/tune_cpg_rate.py"}
    dump_yaml(out, Path(model) / "tuned_cpg.yaml")
    return out["tuned_cpg"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", type=Path)
    parser.add_argument("--seed", type=int, default=SCREEN_SEED)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    try:
        print(tune(args.model, args.seed, args.episodes))
    except HexpipeError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
