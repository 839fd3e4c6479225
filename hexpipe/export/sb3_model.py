"""Find, validate and load a trained SB3 policy (SAC or PPO) for export.

A MODEL is either a model directory (`models/rocky/`: `policy.zip` + `config.yaml`, optionally
`vecnormalize.pkl`; a `hexpipe train` run directory works too: its best_model.zip, else
model.zip) or an SB3 zip on its own (then a `config.yaml` beside it is used if present).
Every failure a user can cause (missing file, corrupt zip, a zip that is not SB3, a policy of the
wrong size) becomes a one-line `HexpipeError`. torch / SB3 are imported only inside functions.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hexpipe.errors import HexpipeError

POLICY_ZIP = "policy.zip"
# In a model directory: policy.zip (models/<terrain>/), else a `hexpipe train` run directory's
# best deterministic-eval model, else its final model.
MODEL_ZIPS = (POLICY_ZIP, "best_model.zip", "model.zip")
CONFIG_YAML = "config.yaml"
VECNORMALIZE_PKL = "vecnormalize.pkl"
SUPPORTED_ALGOS = ("SAC", "PPO", "A2C", "CrossQ")


@dataclass
class ModelFiles:
    """Where the pieces of one trained model live."""

    policy_zip: Path
    config_yaml: Path | None  # None: no config.yaml found, defaults apply
    vecnormalize_pkl: Path | None  # None: the policy sees raw observations


def resolve_model_files(model_path: str | Path) -> ModelFiles:
    """Map MODEL (a directory or a zip) to its files; raise HexpipeError if something is missing."""
    path = Path(model_path)
    if not path.exists():
        raise HexpipeError(f"model {path} does not exist; pass a model directory "
                           f"(with {POLICY_ZIP}) or an SB3 .zip")
    if path.is_dir():
        found = [path / name for name in MODEL_ZIPS if (path / name).is_file()]
        if not found:
            raise HexpipeError(f"model directory {path} has no {POLICY_ZIP} (nor a training "
                               f"run's {' / '.join(MODEL_ZIPS[1:])}); train one with "
                               "`hexpipe train` or pass the SB3 .zip itself")
        policy = found[0]
        folder = path
    else:
        policy = path
        folder = path.parent
    config = folder / CONFIG_YAML
    vecnorm = folder / VECNORMALIZE_PKL
    return ModelFiles(policy_zip=policy,
                      config_yaml=config if config.is_file() else None,
                      vecnormalize_pkl=vecnorm if vecnorm.is_file() else None)


def load_config(config_yaml: Path | None) -> dict:
    """The model's config.yaml as a dict ({} when absent); a YAML error is a user error."""
    if config_yaml is None:
        return {}
    try:
        data = yaml.safe_load(config_yaml.read_text())
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise HexpipeError(f"{config_yaml} is not valid YAML ({first}); fix or remove it") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise HexpipeError(f"{config_yaml} must be a mapping with `env:` and `train:` sections")
    return data


def sb3_algorithm_name(policy_zip: Path) -> str:
    """Which SB3 algorithm saved this zip ("SAC", "PPO", ...), read without unpickling anything.

    SB3 zips hold a JSON `data` entry and a `policy.pth` state dict. The algorithm is not stored
    by name, so it is told from the policy class's module and from algorithm-only fields.
    """
    if not zipfile.is_zipfile(policy_zip) or not _ends_with_zip_directory(policy_zip):
        # The second check: a truncated SB3 zip can still "open" through the directory of a
        # torch .pth archive nested inside it, and would then look like some other zip.
        raise HexpipeError(f"{policy_zip} is not a zip file (corrupt or truncated?); "
                           "pass the policy.zip that SB3's model.save() wrote")
    try:
        with zipfile.ZipFile(policy_zip) as archive:
            names = set(archive.namelist())
            if "data" not in names or "policy.pth" not in names:
                raise HexpipeError(f"{policy_zip} is a zip but not a Stable-Baselines3 model "
                                   "(no `data` / `policy.pth` inside); pass an SB3 SAC or PPO zip")
            data = json.loads(archive.read("data").decode())
    except (zipfile.BadZipFile, OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise HexpipeError(f"{policy_zip} could not be read as an SB3 model ({exc}); "
                           "re-save it with model.save()") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if ".sac." in module or module.endswith(".sac"):
        return "SAC"
    if ".crossq." in module or module.endswith(".crossq"):
        return "CrossQ"  # sb3-contrib
    if ".td3." in module or ".ddpg." in module or ".dqn." in module:
        raise HexpipeError(f"{policy_zip} holds a {module.split('.')[-2].upper()} policy; "
                           "hexpipe export supports SAC and PPO")
    if "clip_range" in data or "n_epochs" in data:
        return "PPO"
    if "common.policies" in module:
        return "A2C"
    raise HexpipeError(f"{policy_zip}: unknown SB3 policy class module {module!r}; "
                       "hexpipe export supports SAC and PPO")


def _ends_with_zip_directory(path: Path) -> bool:
    """True if the file ends with a zip end-of-central-directory record (+ its comment)."""
    eocd_size, max_comment = 22, 0xFFFF
    size = path.stat().st_size
    with open(path, "rb") as fh:
        fh.seek(max(0, size - eocd_size - max_comment))
        tail = fh.read()
    pos = tail.rfind(b"PK\x05\x06")
    if pos < 0 or pos + eocd_size > len(tail):
        return False
    comment_len = int.from_bytes(tail[pos + 20:pos + 22], "little")
    return pos + eocd_size + comment_len == len(tail)


def load_sb3_model(path: str | Path) -> Any:
    """Load an SB3 SAC / PPO model on the CPU from a model directory or a zip.

    Returns the SB3 algorithm object (`model.policy`, `model.predict(...)` work as usual).
    Training-only state is replaced on load (replay buffer of size 1, constant schedules) so a
    1M-transition buffer is not allocated and pickled schedules from another Python need not
    deserialize: inference does not use either.
    """
    files = resolve_model_files(path)
    algo = sb3_algorithm_name(files.policy_zip)
    if algo == "CrossQ":
        try:
            import sb3_contrib as sb3  # heavy: only here
        except ImportError:
            raise HexpipeError(f"{files.policy_zip} is a CrossQ model, which needs sb3-contrib: "
                               "pip install 'hexpipe[train]'") from None
    else:
        import stable_baselines3 as sb3  # heavy: only here

    cls = getattr(sb3, algo)
    custom: dict[str, Any] = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0}
    if algo in ("SAC", "CrossQ"):
        custom["buffer_size"] = 1
    if algo == "PPO":
        custom["clip_range"] = 0.2
        custom["clip_range_vf"] = None
    try:
        model = cls.load(files.policy_zip, device="cpu", custom_objects=custom)
    except HexpipeError:
        raise
    except Exception as exc:  # noqa: BLE001 - SB3 raises many kinds; the user needs one line
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise HexpipeError(f"{files.policy_zip} could not be loaded as an SB3 {algo} model "
                           f"({type(exc).__name__}: {reason[:200]})") from None
    return model


def load_obs_normalization(vecnormalize_pkl: Path | None) -> dict | None:
    """Observation normalization of a VecNormalize wrapper, as plain arrays (or None).

    Returns {"mean", "var", "epsilon", "clip_obs"} so the normalization can be folded into the
    exported graph: obs_n = clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs).
    """
    if vecnormalize_pkl is None:
        return None
    import numpy as np

    try:
        with open(vecnormalize_pkl, "rb") as fh:
            vecnorm = pickle.load(fh)  # the user's own training artifact
    except Exception as exc:  # noqa: BLE001 - unpickling fails in many ways
        raise HexpipeError(f"{vecnormalize_pkl} could not be read ({type(exc).__name__}); "
                           "re-save it with VecNormalize.save() or remove it") from None
    if not getattr(vecnorm, "norm_obs", False):
        return None
    rms = getattr(vecnorm, "obs_rms", None)
    if rms is None or isinstance(rms, dict):
        raise HexpipeError(f"{vecnormalize_pkl}: only Box observations are supported")
    return {"mean": np.asarray(rms.mean, dtype=np.float64),
            "var": np.asarray(rms.var, dtype=np.float64),
            "epsilon": float(vecnorm.epsilon), "clip_obs": float(vecnorm.clip_obs)}
