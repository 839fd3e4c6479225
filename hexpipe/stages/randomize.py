"""Stage `hexpipe randomize`: sample N physical parameter sets to files training and the robot
simulator load by name (`hexpipe run --backend sim --params data/randomization/set_007.yaml`)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import yaml

from hexpipe import jsonio
from hexpipe.atomic import check_output, write_text_atomic
from hexpipe.config import from_dict, load_yaml, to_dict
from hexpipe.errors import HexpipeError
from hexpipe.sim.randomization import RandomizationConfig, sample_params


def run(config: Path | None, n: int, out: Path, seed: int = 0, force: bool = False) -> Path:
    """Write N sets + index.json into `out`. An existing `out` with files is refused unless
    `force`; even then only this command's own files (set_*.yaml, index.json) are replaced,
    nothing else in the folder is touched, and the folder keeps its mode."""
    if n < 1:
        raise HexpipeError(f"--n must be >= 1, got {n}")
    if not 0 <= seed < 2**32:
        raise HexpipeError(f"--seed = {seed} is out of range; allowed: 0 .. 2^32-1")
    data = load_yaml(config) if config is not None else {}
    data = data.get("randomization", data)  # accept a bare section or a full env config
    cfg = from_dict(RandomizationConfig, {**data, "enabled": True}, str(config or "defaults"))
    rng = np.random.default_rng(seed)
    out = Path(out)
    check_output(out, force, "--out", kind="dir")
    index = {"seed": seed, "n": n, "config": to_dict(cfg), "sets": []}
    files: dict[str, str] = {}
    for k in range(n):
        name = f"set_{k:03d}"
        files[f"{name}.yaml"] = yaml.safe_dump(to_dict(
            {"name": name, "seed": seed, "index": k, "params": sample_params(cfg, rng).to_dict()}),
            sort_keys=False)
        index["sets"].append(f"{name}.yaml")
    files["index.json"] = jsonio.dumps(index, indent=2)
    stale = _own_files(out) - set(files)
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            write_text_atomic(out / name, text)
        for name in stale:  # sets of an earlier, larger run in this folder (ours: index.json)
            (out / name).unlink(missing_ok=True)
    except OSError as exc:
        raise HexpipeError(f"cannot write to '{out}': {exc.strerror}; choose a writable --out") from None
    return out


def _own_files(out: Path) -> set[str]:
    """Files an earlier `hexpipe randomize` wrote into `out` (listed in its index.json)."""
    try:
        sets = json.loads((out / "index.json").read_text()).get("sets", [])
    except (OSError, ValueError, AttributeError):
        return set()
    return {s for s in sets if isinstance(s, str) and _SET_NAME.fullmatch(s)}


_SET_NAME = re.compile(r"set_\d{3,}\.yaml")


def load_params(path: Path) -> dict:
    """One parameter set written by `run` (the file's `params` mapping)."""
    data = load_yaml(path)
    if "params" not in data or not isinstance(data["params"], dict):
        raise HexpipeError(f"'{path}' is not a parameter set from `hexpipe randomize` "
                           "(no 'params' mapping)")
    return data["params"]
