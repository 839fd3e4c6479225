"""`hexpipe export --open-loop --config CFG`: the open-loop CPG behind CFG's heading hold as a
policy file. It must be the same controller as `hexpipe eval --open-loop --hold --config CFG`
(the baseline column of models/README.md), carry CFG's CPG rate and hold to the robot, and
refuse bad input in one line."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from hexpipe.cli import app

TUNED = Path(__file__).resolve().parents[1] / "models" / "low-grass" / "tuned_cpg.yaml"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from hexpipe.export.open_loop import export_open_loop

    out = tmp_path_factory.mktemp("open_loop") / "tuned.onnx"
    report, inputs, outputs = export_open_loop(TUNED, out, n_random=1000)
    return out, report, inputs, outputs


def test_the_file_carries_the_configs_cpg_rate_and_hold_and_acts_zero(exported):
    from hexpipe.runtime.policy import OnnxPolicy

    out, report, inputs, outputs = exported
    env = yaml.safe_load(TUNED.read_text())["resolved_env"]
    policy = OnnxPolicy(out)
    assert policy.spec.nominal_rate_cpm == env["cpg"]["rate_cpm"] != 60.0
    assert policy.spec.action_mapping.heading_gain == env["action_mapping"]["heading_gain"]
    assert policy.spec.action_mapping.filter_alpha == env["action_mapping"]["filter_alpha"]
    assert policy.spec.sensors.attitude_obs == env["sensors"]["attitude_obs"]
    assert inputs.shape == (1000, 46) and not np.any(outputs)
    rng = np.random.default_rng(3)
    assert not np.any(policy(rng.normal(0, 3, 46).astype(np.float32)))
    saved = json.loads(Path(report["report_json"]).read_text())
    assert saved["parity"]["ok"] and saved["algorithm"].startswith("open-loop CPG")
    assert saved["source_sha256"] == report["metadata"]["hexpipe.source_sha256"]


def test_evaluating_the_file_is_the_open_loop_behind_the_hold(exported, tmp_path):
    from hexpipe.stages import eval as stage

    out = exported[0]
    kw = dict(episodes=1, seed=5, episode_s=4.0, progress=False, sensing="robot",
              start="standing")
    onnx = stage.run("low-grass", out, False, out=tmp_path / "onnx", **kw)
    hold = stage.run("low-grass", None, True, out=tmp_path / "hold", config=TUNED, hold=True,
                     **kw)
    assert onnx["per_episode"] == hold["per_episode"]


@pytest.mark.parametrize("args, message", [
    (["export", "--open-loop", "--out", "x.onnx"], "--open-loop needs --config"),
    (["export", "--open-loop", "--config", "nope.yaml", "--out", "x.onnx"], "does not exist"),
    (["export", "models/rocky", "--open-loop", "--config", str(TUNED), "--out", "x.onnx"],
     "exports no MODEL"),
    (["export", "--open-loop", "--config", str(TUNED), "--out", "x.pt"], "must end in .onnx"),
    (["export"], "give a MODEL"),
    (["export", "--open-loop", "--config", str(TUNED), "--out", "x.onnx", "--terrain", "rocky"],
     "drop them for --open-loop"),
    (["export", "models/rocky", "--config", str(TUNED)], "--config applies to --open-loop"),
])
def test_bad_input_is_one_line(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, args)
    assert result.exit_code != 0
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0], result.output
    assert not list(tmp_path.iterdir())  # nothing written
