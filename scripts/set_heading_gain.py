"""Set a shipped model's heading hold (`action_mapping.heading_gain`) after training.

The hold adds -heading_gain * yaw to the policy's a1 (docs/method.md "Heading hold";
control.action_mapping.HeadingHold), so it can be set on a trained policy: this writes it into
models/<terrain>/config.yaml's `resolved_env` -- what `hexpipe eval` and `hexpipe export` (-> the
ONNX PolicySpec -> `hexpipe run` on the robot) read -- and records it under `shipping:`. The
open-loop CPG is not affected (it has no policy). Re-evaluate and re-export afterwards:
  PYTHONPATH=. python scripts/set_heading_gain.py models/rocky 0.5
  bash scripts/ship_model.sh - rocky
  hexpipe export models/rocky --out models/rocky/policy.onnx --terrain rocky
"""

from __future__ import annotations

from pathlib import Path

from hexpipe.config import dump_yaml
from hexpipe.control.action_mapping import HEADING_GAIN_MAX, with_heading_gain
from hexpipe.errors import HexpipeError
from hexpipe.shipping import load_model_config, setting_main


def set_gain(model: Path, gain: float, why: str) -> dict:
    path, config, env = load_model_config(model)
    try:
        held = with_heading_gain(config, gain)  # the range check
    except ValueError:
        raise HexpipeError(f"heading gain {gain} is out of range; give 0 .. "
                           f"{HEADING_GAIN_MAX:g} [1/rad]") from None
    if gain > 0 and (env.get("sensors") or {}).get("attitude_obs") == "heading_free":
        raise HexpipeError(f"{model} observes no heading (attitude_obs heading_free); a heading "
                           "hold needs heading_relative or quat")
    shipping = {**(config.get("shipping") or {}), "heading_gain": float(gain),
                "heading_gain_why": why}
    config = {**held, "shipping": shipping}
    dump_yaml(config, path)
    return shipping


def main() -> None:
    setting_main(__doc__, "gain", set_gain, "set after training: docs/method.md \"Heading hold\"")


if __name__ == "__main__":
    main()
