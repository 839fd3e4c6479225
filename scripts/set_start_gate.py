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

import argparse
from pathlib import Path

from hexpipe.config import dump_yaml, load_yaml
from hexpipe.control.action_mapping import ActionFilter
from hexpipe.errors import HexpipeError


def set_gate(model: Path, radius: float, why: str) -> dict:
    path = model / "config.yaml"
    config = load_yaml(path)
    env = config.get("resolved_env")
    if not isinstance(env, dict):
        raise HexpipeError(f"{path} has no resolved_env: ship a run trained by `hexpipe train`")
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
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", type=Path)
    parser.add_argument("radius", type=float)
    parser.add_argument("--why", default="set after training: docs/method.md \"Low grass from "
                                         "standstill\"")
    args = parser.parse_args()
    try:
        print(set_gate(args.model, args.radius, args.why))
    except HexpipeError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
