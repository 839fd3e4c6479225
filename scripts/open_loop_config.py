"""The config of a shipped model's open-loop baseline (scripts/ship_model.sh's open_loop_*
rows): the paper's open-loop CPG, i.e. the gait preset at its own nominal rate (the tripod's 60
cycles/min), with the model's terrain, sensing, reward weights and filter.

For a model trained on the gait's nominal rate that is the model's config.yaml itself (printed
as is: nothing written). A model trained on another `cpg.rate_cpm` (e.g. session 15's low-grass
fine-tune on the 52-cycle gait, docs/method.md "Low grass on the 52-cycle gait") gets
<model>/open_loop.yaml: its resolved env with only the rate set back to the nominal one, so every
model's acceptance compares with the same open-loop gait (issue 11's baseline: 0.121 m/s on low
grass). Its own CPG run open loop is scored too (open_loop_own_rate_metrics.json) and shown in
models/README.md. Prints the config path to evaluate.
  PYTHONPATH=. .venv/bin/python scripts/open_loop_config.py models/low-grass
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hexpipe.analysis.rate_search import config_at_rate, env_rate_cpm, gait_nominal_rate_cpm
from hexpipe.config import dump_yaml
from hexpipe.shipping import load_model_config

OPEN_LOOP_FILE = "open_loop.yaml"


def open_loop_config(model: Path) -> Path:
    """The config path for the model's open-loop rows (writes open_loop.yaml where needed)."""
    path, config, env = load_model_config(model)
    nominal = gait_nominal_rate_cpm(env)
    own = env_rate_cpm(env)
    out = Path(model) / OPEN_LOOP_FILE
    if own == nominal:
        out.unlink(missing_ok=True)  # a reshipped model at the nominal rate needs none
        return Path(path)
    cfg = config_at_rate(config, nominal)
    cfg["open_loop"] = {"nominal_rate_cpm": nominal, "model_rate_cpm": own,
                        "by": "scripts/open_loop_config.py"}
    return dump_yaml(cfg, out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    print(open_loop_config(ap.parse_args().model))


if __name__ == "__main__":
    main()
