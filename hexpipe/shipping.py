"""Settings put on a trained model after training (scripts/set_action_filter.py,
set_heading_gain.py, set_start_gate.py): each writes models/<terrain>/config.yaml's
`resolved_env` -- what `hexpipe eval` and `hexpipe export` (-> the ONNX PolicySpec -> `hexpipe
run`) read -- and records what it set under `shipping:`, so the file still says how the policy
was trained. The shared parts: reading a model's trained config and the scripts' command line."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from hexpipe.config import load_yaml
from hexpipe.errors import HexpipeError


def load_model_config(model: Path) -> tuple[Path, dict, dict]:
    """(path, config, resolved_env) of a model folder a `hexpipe train` run shipped; one line if
    it is not one."""
    path = Path(model) / "config.yaml"
    config = load_yaml(path)
    env = config.get("resolved_env")
    if not isinstance(env, dict):
        raise HexpipeError(f"{path} has no resolved_env: ship a run trained by `hexpipe train`")
    return path, config, env


def setting_main(doc: str, value: str, setter: Callable[[Path, float, str], dict],
                 why: str) -> None:
    """`script MODEL VALUE [--why TEXT]`: runs setter(model, value, why), prints what it
    recorded; a HexpipeError is one line on stderr and exit status 1."""
    parser = argparse.ArgumentParser(description=doc,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", type=Path)
    parser.add_argument(value, type=float)
    parser.add_argument("--why", default=why)
    args = parser.parse_args()
    try:
        print(setter(args.model, getattr(args, value), args.why))
    except HexpipeError as exc:
        raise SystemExit(f"error: {exc}") from None
