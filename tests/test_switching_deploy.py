"""`hexpipe deploy --policies --classifier`: one bundle with every terrain's policy and the
classifier, in the manifest, loadable by the robot-side runner command (issue 14b)."""

from __future__ import annotations

import json
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
import yaml
from test_terrain_switching import LABELS, MODELS, tiny_classifier

from hexpipe.deploy.bundle import MANIFEST, SWITCHING_RUNNER_COMMAND, build_bundle
from hexpipe.errors import HexpipeError


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A stand-in wheel (METADATA only): the bundle copies it and reads its requirements; the
    real wheel build is covered by tests/test_deploy.py and would cost a minute here."""
    path = tmp_path_factory.mktemp("wheels") / "hexpipe-0.1.0-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("hexpipe-0.1.0.dist-info/METADATA",
                    "Metadata-Version: 2.1\nName: hexpipe\nVersion: 0.1.0\n"
                    "Requires-Dist: numpy>=1.24\nRequires-Dist: onnxruntime>=1.17\n")
    return path


def test_switching_bundle_ships_every_policy_and_the_classifier(wheel, tmp_path):
    clf = tiny_classifier(tmp_path / "classifier.onnx")
    b = build_bundle(MODELS / "rocky" / "policy.onnx", tmp_path / "out", tmp_path / "w",
                     wheel=wheel, policies=MODELS, classifier=clf)
    files = b.files()
    for name in ("policy.onnx", "classifier.onnx",
                 *(f"policies/{lab}.onnx" for lab in LABELS)):
        assert name in files
    manifest = (b.path / MANIFEST).read_text()
    assert "classifier.onnx" in manifest and "policies/tall-grass.onnx" in manifest
    subprocess.run(["sha256sum", "-c", "--quiet", "--strict", MANIFEST], cwd=b.path, check=True)
    config = yaml.safe_load((b.path / "runtime.yaml").read_text())
    assert config["runner"]["command"] == SWITCHING_RUNNER_COMMAND
    sw = config["switching"]
    assert sw["classifier"]["labels"] == LABELS and sw["initial"] == "low-grass"
    assert set(sw["policies"]) == set(LABELS)
    assert json.loads((b.path / "bundle.json").read_text())["switching"] == sw
    # the classifier's folder (what `train-classifier --out` writes) ships the same file
    by_folder = build_bundle(MODELS / "rocky" / "policy.onnx", tmp_path / "out2", tmp_path / "w",
                             wheel=wheel, policies=MODELS, classifier=clf.parent)
    assert (by_folder.path / "classifier.onnx").read_bytes() == clf.read_bytes()
    assert yaml.safe_load((by_folder.path / "runtime.yaml").read_text())["switching"][
        "classifier"] == sw["classifier"]
    # policy.onnx is the first label's (not the --policy given)
    assert (b.path / "policy.onnx").read_bytes() == \
        (MODELS / "low-grass" / "policy.onnx").read_bytes()
    # the robot side: the runner's own arguments load from the release (sim backend here)
    argv = (b.path / "runner.argv").read_text().splitlines()
    args = [a.replace("{release}", str(b.path)) for a in argv[1:]]
    args = args[:args.index("--record")]
    args[args.index("hiwonder")] = "sim"
    from typer.testing import CliRunner

    from hexpipe.cli import app

    res = CliRunner().invoke(app, [*args, "--fast", "--duration", "1.2"])
    assert res.exit_code == 0, res.output
    assert "terrain switching:" in res.output


def test_switching_bundle_missing_terrain_is_one_line(wheel, tmp_path):
    clf = tiny_classifier(tmp_path / "classifier.onnx")
    d = tmp_path / "pols"
    for lab in LABELS[:2]:
        (d / lab).mkdir(parents=True)
        shutil.copy(MODELS / lab / "policy.onnx", d / lab / "policy.onnx")
    with pytest.raises(HexpipeError, match="has no policy for terrain tall-grass") as err:
        build_bundle(d / "rocky" / "policy.onnx", tmp_path / "out", tmp_path / "w",
                     wheel=wheel, policies=d, classifier=clf)
    assert "\n" not in str(err.value)
    assert not any((tmp_path / "out").glob("bundle-*"))
