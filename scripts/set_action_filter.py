"""Set a shipped model's action filter (`action_mapping.filter_alpha`) after training.

The filter sits between the policy and the CPG (docs/method.md "Action filter"), so it can be
set on a trained policy: this writes it into models/<terrain>/config.yaml's `resolved_env` -- the
env every consumer of the model reads (`hexpipe eval`, `hexpipe export` -> the ONNX PolicySpec ->
the robot runtime) -- and records the change under `shipping:` (the alpha the policy trained with,
the alpha it ships with), so the file still says how the policy was trained. Re-evaluate and
re-export afterwards:
  PYTHONPATH=. python scripts/set_action_filter.py models/rocky 0.2
  bash scripts/ship_model.sh - rocky
  hexpipe export models/rocky --out models/rocky/policy.onnx --terrain rocky
"""

from __future__ import annotations

from pathlib import Path

from hexpipe.config import dump_yaml
from hexpipe.control.action_mapping import with_filter_alpha
from hexpipe.errors import HexpipeError
from hexpipe.shipping import load_model_config, setting_main


def set_filter(model: Path, alpha: float, why: str) -> dict:
    path, config, env = load_model_config(model)
    shipping = dict(config.get("shipping") or {})
    shipping.setdefault("trained_filter_alpha",
                        float((env.get("action_mapping") or {}).get("filter_alpha", 1.0)))
    try:
        config = with_filter_alpha(config, alpha)
    except ValueError as exc:
        raise HexpipeError(f"{exc}; give an alpha > 0 and <= 1") from None
    shipping["filter_alpha"] = float(alpha)
    shipping["why"] = why
    config["shipping"] = shipping
    dump_yaml(config, path)
    return shipping


def main() -> None:
    setting_main(__doc__, "alpha", set_filter,
                 "set after training: docs/method.md \"Action filter\"")


if __name__ == "__main__":
    main()
