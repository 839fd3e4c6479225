"""Assemble a release bundle: everything the robot needs, content-addressed by its manifest.

Layout (all listed in MANIFEST.sha256, `sha256sum -c` format, sorted):
  policy.onnx                 the policy (exported with parity on the fly from a model dir)
  runtime.yaml                rates, gait, calibration file, runner command (the resolved config)
  servo_calibration.yaml      when one is known (hiwonder default or --calibration)
  wheels/hexpipe-*.whl        this hexpipe, plus requirements-robot.txt (its base requirements)
  runner.sh, runner.argv      the on-robot runner and the command it runs, one argument a line
  check_engine_parity.py      robot-side check of a TensorRT engine against parity/
  parity/                     seeded observations (raw float32) and the ONNX outputs for them
  policies/<terrain>.onnx     with a classifier (policy switching): one policy per label
  classifier.onnx             the terrain classifier; policy.onnx is then its first label's
  bundle.json                 what made it (versions, source names); no times, no host paths
  wheelhouse/                 with `deploy --setup`: every wheel of the base install for the
                              robot's Python/platform (hexpipe.deploy.wheelhouse)
The release name is the first 16 hex digits of sha256(MANIFEST.sha256): the same inputs give
the same name, which is what makes a redeploy a no-op. Bundles never carry keys or secrets:
every file (and every wheel member) is scanned for private-key blocks before the manifest.
"""

from __future__ import annotations

import copy
import json
import re
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hexpipe import __version__, jsonio
from hexpipe.deploy import wheel as wheel_mod
from hexpipe.errors import HexpipeError
from hexpipe.hashing import sha256_file

MANIFEST = "MANIFEST.sha256"
RELEASE_NAME_LEN = 16
N_PARITY_SAMPLES = 3
PARITY_SEED = 0
ENGINE_ATOL = 2e-2  # fp16 engine vs fp32 ONNX on actions in [-1, 1]
DEFAULT_RUNNER_COMMAND = ["hexpipe", "run", "--backend", "hiwonder",
                          "--policy", "{release}/policy.onnx",
                          "--record", "{logs}/run-{time}.mcap"]
SWITCHING_RUNNER_COMMAND = ["hexpipe", "run", "--backend", "hiwonder",
                            "--policies", "{release}/policies",
                            "--classifier", "{release}/classifier.onnx",
                            "--record", "{logs}/run-{time}.mcap"]
# A PEM/OpenSSH private key block (header then key text) or a PuTTY key file.
_SECRET_RE = re.compile(rb"-----BEGIN [A-Z0-9 ]*PRIVATE KEY-----\r?\n[A-Za-z0-9+/=:, \r\n-]{20}"
                        rb"|PuTTY-User-Key-File-\d: ")
_SECRET_KEYS = ("password", "passwd", "secret", "token", "private_key", "api_key", "passphrase")


@dataclass(frozen=True)
class Bundle:
    """A built bundle on the local disk."""

    path: Path
    manifest_sha256: str  # sha256 of MANIFEST.sha256: the bundle's identity

    @property
    def name(self) -> str:
        """The release directory name on the robot."""
        return self.manifest_sha256[:RELEASE_NAME_LEN]

    def files(self) -> list[str]:
        return [line.split("  ", 1)[1] for line in
                (self.path / MANIFEST).read_text().splitlines() if line]


def write_manifest(root: Path) -> str:
    """Write root/MANIFEST.sha256 over every other file; return the manifest's own sha256."""
    lines = []
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        rel = path.relative_to(root).as_posix()
        if rel == MANIFEST:
            continue
        if any(c in rel for c in "\n\\") or rel.startswith("-"):
            raise HexpipeError(f"bundle file name {rel!r} cannot go in a manifest; rename it")
        lines.append(f"{sha256_file(path)}  {rel}\n")
    (root / MANIFEST).write_text("".join(lines))
    return sha256_file(root / MANIFEST)


def check_no_secrets(root: Path) -> None:
    """Refuse a bundle holding a private key anywhere (plain files and wheel members)."""
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        if path.relative_to(root).parts[0] == "wheelhouse":
            continue  # third-party wheels pip downloaded (hash-checked); nothing of ours
        blobs = [(path.relative_to(root).as_posix(), path.read_bytes())]
        if path.suffix == ".whl":
            with zipfile.ZipFile(path) as zf:
                blobs += [(f"{blobs[0][0]}:{n}", zf.read(n)) for n in zf.namelist()]
        for name, data in blobs:
            if _SECRET_RE.search(data):
                raise HexpipeError(f"{name} contains a private key; keys never go into a "
                                   "bundle: remove it (ssh keys stay in ~/.ssh on each side)")


def check_config_has_no_secrets(config: Any, where: str = "runtime config") -> None:
    """Refuse config keys that name secrets (passwords, tokens, keys)."""
    if isinstance(config, dict):
        for key, value in config.items():
            if any(word in str(key).lower() for word in _SECRET_KEYS):
                raise HexpipeError(f"{where} has a key {key!r}; secrets never go into a "
                                   "bundle: remove it and keep it on the robot")
            check_config_has_no_secrets(value, where)
    elif isinstance(config, list):
        for value in config:
            check_config_has_no_secrets(value, where)


def deep_merge(base: dict, override: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def default_calibration_path() -> Path | None:
    """The servo calibration the hiwonder backend ships, if it ships one."""
    folder = Path(__file__).resolve().parent.parent / "runtime" / "hiwonder"
    found = sorted(p for p in folder.glob("*.yaml") if "calib" in p.name) if folder.is_dir() else []
    return found[0] if found else None


def resolve_policy(policy: Path, work_dir: Path) -> tuple[Path, dict | None]:
    """policy.onnx as given, or exported (with parity) from a model dir into work_dir."""
    policy = Path(policy)
    if policy.is_file() and policy.suffix == ".onnx":
        return policy, None
    if policy.is_dir() or policy.suffix == ".zip":
        try:
            from hexpipe.export.onnx_export import export_onnx
        except ImportError as exc:
            raise HexpipeError("this hexpipe cannot export ONNX (hexpipe.export is missing); "
                               "export first and pass --policy policy.onnx") from exc
        out = Path(work_dir) / "policy.onnx"
        out.parent.mkdir(parents=True, exist_ok=True)
        report = export_onnx(policy, out, check_parity=True)
        return out, report
    raise HexpipeError(f"--policy {policy} is neither a policy.onnx nor a model directory; "
                       "pass one of them")


def inspect_onnx(path: Path) -> dict:
    """Input/output names and shapes and the decoded hexpipe.* metadata of an ONNX model."""
    import onnx

    try:
        model = onnx.load(str(path))
        onnx.checker.check_model(model)
    except Exception as exc:  # noqa: BLE001 - onnx raises many exception types for bad files
        raise HexpipeError(f"{path} is not a valid ONNX model ({str(exc)[:120]}); "
                           "re-export it with `hexpipe export`") from None

    def shape(value_info) -> list[int]:
        return [d.dim_value if d.dim_value > 0 else 1 for d in
                value_info.type.tensor_type.shape.dim]

    initializers = {init.name for init in model.graph.initializer}
    inputs = [i for i in model.graph.input if i.name not in initializers]
    if len(inputs) != 1 or not model.graph.output:
        raise HexpipeError(f"{path} should have one input and an output; export it with "
                           "`hexpipe export`")
    meta: dict[str, Any] = {}
    for prop in model.metadata_props:
        try:
            meta[prop.key] = json.loads(prop.value)
        except ValueError:
            meta[prop.key] = prop.value
    return {"input_name": inputs[0].name, "input_shape": shape(inputs[0]),
            "output_name": model.graph.output[0].name,
            "output_shape": shape(model.graph.output[0]), "metadata": meta}


def write_parity_samples(policy: Path, info: dict, out_dir: Path) -> None:
    """Seeded observations as raw float32 (for trtexec --loadInputs) and the ONNX outputs."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(policy), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(PARITY_SEED)
    out_dir.mkdir(parents=True, exist_ok=True)
    samples = []
    for i in range(N_PARITY_SAMPLES):
        obs = rng.normal(0.0, 0.5, size=info["input_shape"]).astype("<f4")
        (out_dir / f"input_{i}.bin").write_bytes(obs.tobytes())
        action = session.run([info["output_name"]], {info["input_name"]: obs})[0]
        samples.append({"input": f"parity/input_{i}.bin",
                        "output": [round(float(v), 7) for v in np.ravel(action)]})
    expected = {"input_name": info["input_name"], "input_shape": info["input_shape"],
                "output_name": info["output_name"], "atol": ENGINE_ATOL, "seed": PARITY_SEED,
                "samples": samples}
    (out_dir / "expected.json").write_text(jsonio.dumps(expected, indent=1, sort_keys=True) + "\n")


def _spec_part(meta: dict, key: str):
    """One part of the policy contract, or None for a graph without hexpipe metadata."""
    from hexpipe.control.policy_spec import SPEC_KEY, PolicySpec

    if SPEC_KEY not in meta and "hexpipe.control" not in meta:
        return None
    try:
        return PolicySpec.from_metadata(meta).to_dict()[key]
    except Exception:  # noqa: BLE001 - a partial legacy record: keep what it has
        return meta.get(f"hexpipe.{key}")


def runtime_config(info: dict, calibration_name: str | None, overrides: dict | None,
                   switching: dict | None = None) -> dict:
    """runtime.yaml: rates and gait from the policy's metadata, calibration, runner command
    (with `switching`: the policy set, the classifier and the switching runner command)."""
    meta = info["metadata"]
    config = {
        "hexpipe_version": __version__,
        "policy": {"file": "policy.onnx", "input": info["input_name"],
                   "input_shape": info["input_shape"], "output": info["output_name"],
                   "output_shape": info["output_shape"]},
        # Control periods travel inside the policy; copied here for the record only.
        "rates_s": _spec_part(meta, "control"),
        "gait": _spec_part(meta, "cpg"),
        "servo_calibration": calibration_name,
        "runner": {
            # {release}: the live release dir, {logs}: DIR/logs, {time}: UTC start stamp.
            "command": list(DEFAULT_RUNNER_COMMAND if switching is None
                            else SWITCHING_RUNNER_COMMAND),
        },
    }
    if switching is not None:
        config["switching"] = switching
    if overrides:
        check_config_has_no_secrets(overrides)
        config = deep_merge(config, overrides)
    command = config["runner"]["command"]
    if (not isinstance(command, list) or not command
            or not all(isinstance(a, str) and a and "\n" not in a for a in command)):
        raise HexpipeError("runtime config runner.command must be a non-empty list of "
                           "one-line strings, e.g. [hexpipe, run, --backend, hiwonder]")
    return config


def build_bundle(policy: Path, out_root: Path, wheel_cache: Path, *,
                 calibration: Path | None = None, runtime_overrides: dict | None = None,
                 wheel: Path | None = None, wheelhouse: Path | None = None,
                 policies: Path | None = None, classifier: Path | None = None) -> Bundle:
    """Build the bundle for `policy` under `out_root/bundle-<name>/` and return it.

    `calibration` defaults to the hiwonder package's file when there is one; `wheel` to the
    cached build of this source tree. `wheelhouse` (hexpipe.deploy.wheelhouse) goes in as
    `wheelhouse/` for `deploy --setup`. An already built identical bundle is reused.
    `policies` + `classifier`: policy switching; every label of the classifier needs
    `policies/<label>/policy.onnx` (checked as `hexpipe run` on the robot will), and `policy`
    is replaced by the first label's.
    """
    out_root = Path(out_root)
    if (policies is None) != (classifier is None):
        raise HexpipeError("policy switching needs both --policies DIR and --classifier FILE")
    if classifier is not None:
        policy = switching_policy(Path(policies), Path(classifier))
    out_root.mkdir(parents=True, exist_ok=True)
    calibration = calibration if calibration is not None else default_calibration_path()
    if calibration is not None and not Path(calibration).is_file():
        raise HexpipeError(f"calibration file {calibration} does not exist; pass an existing "
                           "servo calibration YAML")
    with tempfile.TemporaryDirectory(dir=out_root, prefix=".staging-") as tmp:
        stage = Path(tmp) / "bundle"
        stage.mkdir()
        policy_path, _ = resolve_policy(policy, Path(tmp) / "export")
        info = inspect_onnx(policy_path)
        from hexpipe.runtime.policy import check_policy_contract

        check_policy_contract(policy, info["input_shape"], info["output_shape"],
                              info["metadata"])
        shutil.copyfile(policy_path, stage / "policy.onnx")
        write_parity_samples(stage / "policy.onnx", info, stage / "parity")
        switching = None
        if classifier is not None:
            switching = _stage_switching(stage, Path(policies), Path(classifier))

        cal_name = None
        if calibration is not None:
            cal_name = "servo_calibration.yaml"
            shutil.copyfile(calibration, stage / cal_name)
        config = runtime_config(info, cal_name, runtime_overrides, switching)
        (stage / "runtime.yaml").write_text(
            "# Resolved runtime config of this release (written by hexpipe deploy).\n"
            + yaml.safe_dump(config, sort_keys=False))
        (stage / "runner.argv").write_text("".join(a + "\n" for a in config["runner"]["command"]))

        whl = Path(wheel) if wheel is not None else wheel_mod.build_wheel(wheel_cache)
        if not whl.is_file() or whl.suffix != ".whl":
            raise HexpipeError(f"wheel {whl} does not exist; pass a built hexpipe .whl")
        (stage / "wheels").mkdir()
        shutil.copyfile(whl, stage / "wheels" / whl.name)
        reqs = wheel_mod.extra_requirements(whl)
        (stage / "requirements-robot.txt").write_text(
            "# the base install (the robot runtime); offline: hexpipe deploy --setup\n"
            "# python3 -m venv venv && venv/bin/pip install wheels/*.whl\n"
            + "".join(r + "\n" for r in reqs))

        if wheelhouse is not None:
            shutil.copytree(wheelhouse, stage / "wheelhouse")
        scripts = Path(__file__).resolve().parent / "scripts"
        for name in ("runner.sh", "check_engine_parity.py"):
            shutil.copyfile(scripts / name, stage / name)
        (stage / "runner.sh").chmod(0o755)
        (stage / "bundle.json").write_text(jsonio.dumps({
            "hexpipe_version": __version__,
            "policy_source": Path(policy).name,
            "wheel": whl.name,
            "calibration_source": Path(calibration).name if calibration else None,
            "source_sha256": info["metadata"].get("hexpipe.source_sha256"),
            **({"switching": switching} if switching else {}),
        }, indent=1, sort_keys=True) + "\n")

        check_no_secrets(stage)
        manifest_sha = write_manifest(stage)
        bundle = Bundle(out_root / f"bundle-{manifest_sha[:RELEASE_NAME_LEN]}", manifest_sha)
        if bundle.path.is_dir() and verify_local(bundle.path):
            return bundle
        if bundle.path.exists():
            shutil.rmtree(bundle.path)
        stage.rename(bundle.path)
    return bundle


def switching_policy(policies: Path, classifier: Path) -> Path:
    """The policy a switching bundle ships as policy.onnx: the classifier's first label's."""
    from hexpipe.runtime.terrain import TerrainClassifier, policy_file

    clf = TerrainClassifier(classifier)
    first = policy_file(Path(policies), clf.labels[0])
    if first is None:
        raise HexpipeError(f"--policies {policies} has no policy for terrain {clf.labels[0]} "
                           f"(the classifier can output {', '.join(clf.labels)})")
    return first


def _stage_switching(stage: Path, policies: Path, classifier: Path) -> dict:
    """Copy the classifier and one policy per label (loaded and checked as on the robot)."""
    from hexpipe.runtime.terrain import TerrainClassifier, load_policy_set

    clf = TerrainClassifier(classifier)
    loaded = load_policy_set(policies, clf.labels)  # one line if a label has none
    (stage / "policies").mkdir()
    files = {}
    for label, pol in loaded.items():
        shutil.copyfile(pol.path, stage / "policies" / f"{label}.onnx")
        files[label] = {"file": f"policies/{label}.onnx", "source": str(pol.path.parent.name),
                        "sha256": sha256_file(pol.path)}
    shutil.copyfile(clf.path, stage / "classifier.onnx")
    return {"classifier": {"file": "classifier.onnx", "labels": list(clf.labels),
                           "window": clf.window, "rate_hz": clf.rate_hz,
                           "sha256": sha256_file(clf.path)},
            "policies": files, "initial": clf.labels[0]}


def verify_local(root: Path) -> bool:
    """Every file the manifest lists is there with its checksum."""
    manifest = Path(root) / MANIFEST
    if not manifest.is_file():
        return False
    for line in manifest.read_text().splitlines():
        digest, _, rel = line.partition("  ")
        if not (Path(root) / rel).is_file() or sha256_file(Path(root) / rel) != digest:
            return False
    return True


def load_bundle(path: Path) -> Bundle:
    """A bundle built earlier (e.g. to deploy it again, or one changed by hand: tests)."""
    path = Path(path)
    if not (path / MANIFEST).is_file():
        raise HexpipeError(f"{path} is not a hexpipe bundle (no {MANIFEST})")
    return Bundle(path, sha256_file(path / MANIFEST))
