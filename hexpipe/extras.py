"""Which optional extra provides which import, and the one-line error when it is missing.

The base install (`pip install hexpipe`) is the on-robot runtime. Simulation, training and log
tooling are extras (pyproject.toml):
    sim    mujoco, gymnasium, scipy, pillow, matplotlib, plotly   build-terrain preview, eval,
           imageio, imageio-ffmpeg (--video)    run --backend sim, compare + logs, demo + logs
    train  torch, stable-baselines3, tensorboard, onnx   train, export
    logs   rosbags, mcap-ros2-support, matplotlib, plotly, jsonschema   ROS bags, plots, export-log
    all    sim + train + logs;  dev  pytest, ruff, build
"""

from __future__ import annotations

import importlib
import importlib.util

from hexpipe.errors import HexpipeError

# top-level import name -> (extra, pip distribution name)
PROVIDERS = {
    "mujoco": ("sim", "mujoco"),
    "gymnasium": ("sim", "gymnasium"),
    "scipy": ("sim", "scipy"),
    "PIL": ("sim", "pillow"),
    "imageio": ("sim", "imageio"),  # --video
    "imageio_ffmpeg": ("sim", "imageio-ffmpeg"),
    "torch": ("train", "torch"),
    "stable_baselines3": ("train", "stable-baselines3"),
    "tensorboard": ("train", "tensorboard"),
    "onnx": ("train", "onnx"),
    "rosbags": ("logs", "rosbags"),
    "mcap_ros2": ("logs", "mcap-ros2-support"),
    "matplotlib": ("sim", "matplotlib"),  # also in logs
    "plotly": ("sim", "plotly"),  # also in logs
    "jsonschema": ("logs", "jsonschema"),
}


class MissingExtra(HexpipeError):
    """An optional dependency is not installed; the message names the extra to install."""


def message(module: str, extra: str | None = None) -> str:
    top = module.split(".")[0]
    found_extra, dist = PROVIDERS.get(top, (extra or "all", top))
    extra = extra or found_extra
    return (f"this needs the '{extra}' extra ({dist} is not installed): "
            f"pip install 'hexpipe[{extra}]'")


def require(extra: str, *modules: str) -> None:
    """Raise MissingExtra (one line: which extra to install) unless every module imports."""
    for module in modules:
        if importlib.util.find_spec(module.split(".")[0]) is None:
            raise MissingExtra(message(module, extra))


def from_import_error(exc: ImportError) -> MissingExtra | None:
    """The one-line MissingExtra for an ImportError of a known optional package, else None."""
    name = getattr(exc, "name", None) or ""
    if name.split(".")[0] not in PROVIDERS:
        return None
    return MissingExtra(message(name))
