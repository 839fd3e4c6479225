"""Set a shipped model's start gate (`action_mapping.start_gate_radius`) after training.

From a standing start the CPG then runs open loop until every hip oscillator reaches
start_gate_radius x R, and the action filter starts at the policy's action of that period
(control.action_mapping.ActionFilter; docs/method.md "Low grass from standstill"). It is for a
policy trained without the action filter in its loop, which never learned what to command
while the gait grows. It writes the gate into models/<terrain>/config.yaml's `resolved_env` --
what `hexpipe eval` and `hexpipe export` (-> the ONNX PolicySpec -> `hexpipe run`) read -- and
records it under `shipping:`. Walking starts are not affected. Re-evaluate and re-export:
  PYTHONPATH=. python scripts/set_start_gate.py models/low-grass 0.9
  bash scripts/ship_model.sh - low-grass
  hexpipe export models/low-grass --out models/low-grass/policy.onnx --terrain low-grass
"""

from __future__ import annotations

from pathlib import Path

from hexpipe.config import dump_yaml
from hexpipe.control.action_mapping import ActionFilter
from hexpipe.errors import HexpipeError
from hexpipe.shipping import load_model_config, setting_main


def set_gate(model: Path, radius: float, why: str) -> dict:
    path, config, env = load_model_config(model)
    try:
        ActionFilter(1.0, radius)  # the range check
    except ValueError:
        raise HexpipeError(f"start gate radius {radius} is out of range; give 0 (off) up to "
                           "but not including 1 (a fraction of the limit-cycle radius R)") from None
    mapping = {**(env.get("action_mapping") or {}), "start_gate_radius": float(radius)}
    shipping = {**(config.get("shipping") or {}), "start_gate_radius": float(radius),
                "start_gate_why": why}
    config = {**config, "resolved_env": {**env, "action_mapping": mapping}, "shipping": shipping}
    dump_yaml(config, path)
    return shipping


def main() -> None:
    setting_main(__doc__, "radius", set_gate,
                 "set after training: docs/method.md \"Low grass from standstill\"")


if __name__ == "__main__":
    main()
