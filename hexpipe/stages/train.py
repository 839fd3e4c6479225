"""Stage `hexpipe train`: resolve the config, pick the run directory, train."""

from __future__ import annotations

from pathlib import Path

from hexpipe.errors import HexpipeError


def run(terrain: str | None, steps: int | None, seed: int | None, algo: str | None,
        controller: str | None, config_path: Path | None, out: Path | None,
        resume: Path | None, progress: bool = True, params: Path | None = None,
        init_from: Path | None = None) -> dict:
    from hexpipe.learn.trainer import Trainer, default_run_dir, resolve_train_config

    if resume is not None:
        if any(v is not None for v in (terrain, steps, seed, algo, controller, config_path,
                                       params, init_from)):
            raise HexpipeError("--resume continues a run with its own config.yaml; "
                               "don't combine it with other training options")
        return Trainer.from_run_dir(resume).run(progress=progress)
    from hexpipe.config import load_yaml

    file_cfg = load_yaml(config_path) if config_path is not None else None
    if params is not None:
        file_cfg = params_centre_config(file_cfg, params)
    if init_from is not None:
        from hexpipe.config import merge
        from hexpipe.hashing import sha256_file
        from hexpipe.learn.trainer import init_source

        src = init_source(init_from)
        file_cfg = merge(file_cfg or {}, {"init_from": str(src),
                                          "init_from_sha256": sha256_file(src)})
    cfg = resolve_train_config({"terrain": terrain, "steps": steps, "seed": seed, "algo": algo,
                                "controller": controller}, file_cfg)
    run_dir = Path(out) if out is not None else default_run_dir(cfg)
    if (run_dir / "checkpoint" / "model.zip").exists():
        raise HexpipeError(f"'{run_dir}' already holds a run; use --resume {run_dir} to "
                           "continue it or choose another --out")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HexpipeError(f"cannot create run directory '{run_dir}': {exc.strerror}") from None
    return Trainer(cfg, run_dir).run(progress=progress)


def params_centre_config(file_cfg: dict | None, params: Path) -> dict:
    """`--params FILE`: domain randomization centred on that parameter set (a calibration.yaml
    or any `hexpipe randomize` set), written into the run's config as
    `env.randomization.center` (+ `center_source`); see hexpipe.sim.randomization."""
    from hexpipe.config import merge
    from hexpipe.sim.params import load_params

    centre = load_params(params).to_dict()
    return merge(file_cfg or {}, {"env": {"randomization": {"center": centre,
                                                            "center_source": str(params)}}})
