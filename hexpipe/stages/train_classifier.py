"""Stage `hexpipe train-classifier`: the blind terrain classifier (hexpipe.classify.train)."""

from __future__ import annotations

from pathlib import Path

from hexpipe.atomic import check_output


def run(out: Path, overrides: dict, force: bool = False, progress: bool = True,
        say=print, data: Path | None = None) -> dict:
    from hexpipe.classify.train import ClassifierConfig
    from hexpipe.classify.train import run as train_run
    from hexpipe.config import from_dict

    cfg = from_dict(ClassifierConfig, overrides, "train-classifier")
    check_output(out, force, "--out", kind="dir")
    return train_run(cfg, Path(out), progress=progress, say=say, data=data)
