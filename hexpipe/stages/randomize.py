"""Stage `hexpipe randomize`: sample N physical parameter sets to files training and the robot
simulator load by name (`hexpipe run --backend sim --params data/randomization/set_007.yaml`)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from hexpipe.config import dump_yaml, from_dict, load_yaml, to_dict
from hexpipe.errors import HexpipeError
from hexpipe.sim.randomization import RandomizationConfig, sample_params


def run(config: Path | None, n: int, out: Path, seed: int = 0) -> Path:
    if n < 1:
        raise HexpipeError(f"--n must be >= 1, got {n}")
    data = load_yaml(config) if config is not None else {}
    data = data.get("randomization", data)  # accept a bare section or a full env config
    cfg = from_dict(RandomizationConfig, {**data, "enabled": True}, str(config or "defaults"))
    rng = np.random.default_rng(seed)
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".randomize-", dir=out.parent))
    except OSError as exc:
        raise HexpipeError(f"cannot write to '{out}': {exc.strerror}; choose a writable --out") from None
    index = {"seed": seed, "n": n, "config": to_dict(cfg), "sets": []}
    for k in range(n):
        name = f"set_{k:03d}"
        dump_yaml({"name": name, "seed": seed, "index": k, "params": sample_params(cfg, rng).to_dict()},
                  tmp / f"{name}.yaml")
        index["sets"].append(f"{name}.yaml")
    (tmp / "index.json").write_text(json.dumps(index, indent=2))
    if out.exists():
        shutil.rmtree(out)
    tmp.replace(out)
    return out


def load_params(path: Path) -> dict:
    """One parameter set written by `run` (the file's `params` mapping)."""
    data = load_yaml(path)
    if "params" not in data or not isinstance(data["params"], dict):
        raise HexpipeError(f"'{path}' is not a parameter set from `hexpipe randomize` "
                           "(no 'params' mapping)")
    return data["params"]
