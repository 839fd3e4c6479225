"""What every evaluation (single terrain, course, switched) sets up the same way: the env config
an episode runs under and the output folder."""

from __future__ import annotations

from pathlib import Path

from hexpipe.errors import HexpipeError


def eval_env_config(base_env: dict, terrain: str, episode_s: float, sensors: dict | None = None):
    """`base_env` (a policy's resolved env, or a config's env section) on `terrain` for
    `episode_s` with nominal physics (randomization off: held-out seeds vary only the terrain),
    `sensors` merged over its sensor section when given. Returns the resolved EnvConfig."""
    from hexpipe.config import merge
    from hexpipe.sim.env import resolve_config

    base = {k: v for k, v in base_env.items() if k != "terrain"}
    overrides: dict = {"terrain": terrain, "episode_s": episode_s,
                       "randomization": {"enabled": False}}
    if sensors is not None:
        overrides["sensors"] = sensors
    return resolve_config(merge(base, overrides))


def make_out_dir(out: Path | str | None, default: Path) -> Path:
    """`out` (or `default`) created; an unusable path is one line."""
    out = Path(out) if out is not None else default
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HexpipeError(f"cannot create output directory '{out}': {exc.strerror}") from None
    return out
