"""scripts/compare_switching_rows.py: a candidate set's switched reward against the reference's,
paired by terrain seed, and the non-inferiority rule (docs/method.md "Fifth round", session 19)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from script_module import load_script
from typer.testing import CliRunner

from hexpipe.cli import app

script = load_script("compare_switching_rows")
DECISION = Path(__file__).resolve().parents[1] / "docs" / "decisions" / "rocky-lv8"


def _run(candidates, references, *extra):
    argv = ["compare_switching_rows.py"]
    for c in candidates:
        argv += ["--candidate", str(DECISION / c)]
    for r in references:
        argv += ["--reference", str(DECISION / r)]
    return argv + list(extra)


def test_the_committed_decision_rows_give_the_numbers_method_md_records(monkeypatch, tmp_path,
                                                                        capsys):
    # session 18's rule test (hysteresis 5): -0.6 % (-5.1 .. +4.3), below the -5 % margin
    monkeypatch.setattr("sys.argv", _run(["candidate_h5_900060-900179.json"],
                                         ["shipped_h5_900060-900179.json"]))
    script.main()
    line = capsys.readouterr().out
    assert "gain -0.6 % (-5.1 .. +4.3): does not hold" in line
    # all 240 fresh seeds at hysteresis 8, what ships: -0.1 % (-3.1 .. +3.1), 2 falls each
    out = tmp_path / "verdict.json"
    monkeypatch.setattr("sys.argv", _run(
        ["candidate_h8_900060-900179.json", "candidate_h8_900180-900299.json"],
        ["shipped_h5_900060-900179.json", "shipped_h5_900180-900299.json"], "--out", str(out)))
    script.main()
    assert "gain -0.1 % (-3.1 .. +3.1): holds" in capsys.readouterr().out
    verdict = json.loads(out.read_text())
    assert verdict["episodes"] == 240 and verdict["terrain_seeds"] == [900060, 900299]
    assert verdict["candidate_falls"] == verdict["reference_falls"] == 2
    assert verdict["holds"] and not verdict["better"]
    assert len(verdict["inputs"]["candidate"]) == 2 and all(
        len(i["sha256"]) == 64 for i in verdict["inputs"]["reference"])
    # the confirmatory test fixed before it ran (confirm_rule.md): +4.8 % (+0.2 .. +10.3)
    monkeypatch.setattr("sys.argv", _run(["candidate_h8_900300-900419.json"],
                                         ["shipped_h5_900300-900419.json"]))
    script.main()
    assert "gain +4.8 % (+0.2 .. +10.3): better" in capsys.readouterr().out
    # the same rows, a stricter rule: no interval low end below -3 % is allowed
    monkeypatch.setattr("sys.argv", _run(
        ["candidate_h8_900060-900179.json", "candidate_h8_900180-900299.json"],
        ["shipped_h5_900060-900179.json", "shipped_h5_900180-900299.json"],
        "--margin-pct", "3"))
    script.main()
    assert "does not hold (margin 3 %" in capsys.readouterr().out


def test_an_eval_metrics_file_against_itself_ties(tmp_path, monkeypatch, capsys):
    # a real `hexpipe eval` metrics.json (its per_episode list) is an input too
    out = tmp_path / "eval"
    r = CliRunner().invoke(app, ["eval", "--terrain", "flat", "--open-loop", "--episodes", "2",
                                 "--episode-s", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    metrics = out / "metrics.json"
    monkeypatch.setattr("sys.argv", ["x", "--candidate", str(metrics),
                                     "--reference", str(metrics)])
    script.main()
    line = capsys.readouterr().out
    assert line.startswith("2 paired episodes") and "gain +0.0 %" in line and ": holds" in line


def _row(tmp_path: Path, name: str, seeds, rewards, falls=0, reward=None) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps({"terrain_seeds": seeds, "episode_rewards": rewards,
                                "falls": falls, "reward": reward or {"lambda_v": 7.0}}))
    return path


def test_falls_beyond_the_reference_fail_the_rule(tmp_path):
    cand = script.pool([script.load_row(_row(tmp_path, "c", [1, 2, 3], [10., 11., 12.], 2))],
                       "candidate")
    ref = script.pool([script.load_row(_row(tmp_path, "r", [3, 1, 2], [12., 10., 11.], 1))],
                      "reference")
    res = script.compare(cand, ref, 5.0, 0)
    assert res["gain_pct"] == pytest.approx(0.0) and not res["holds"]  # seeds paired by value
    assert script.compare(cand, ref, 5.0, 1)["holds"]


@pytest.mark.parametrize("case, needle", [
    ("unpaired", "not paired: 1 terrain seeds only in the candidate"),
    ("twice", "terrain seed 1 appears twice"),
    ("weights", "different reward weights"),
    ("missing", "no such file"),
    ("notjson", "not JSON"),
    ("margin", "--margin-pct 100"),
    ("folder", "cannot read it"),
    ("incomplete", "an episode entry is incomplete"),
    ("one", "needs at least 2"),
])
def test_bad_input_is_one_line(case, needle, tmp_path, monkeypatch):
    a = _row(tmp_path, "a.json", [1, 2], [1.0, 2.0])
    argv = {
        "unpaired": ["--candidate", str(_row(tmp_path, "b.json", [1, 3], [1.0, 2.0])),
                     "--reference", str(a)],
        "twice": ["--candidate", str(a), "--candidate", str(a), "--reference", str(a)],
        "weights": ["--candidate", str(_row(tmp_path, "w.json", [1, 2], [1.0, 2.0],
                                            reward={"lambda_v": 8.0})), "--reference", str(a)],
        "missing": ["--candidate", str(tmp_path / "none.json"), "--reference", str(a)],
        "notjson": ["--candidate", str(tmp_path / "bad.json"), "--reference", str(a)],
        "margin": ["--candidate", str(a), "--reference", str(a), "--margin-pct", "100"],
        "folder": ["--candidate", str(tmp_path), "--reference", str(a)],
        "incomplete": ["--candidate", str(tmp_path / "inc.json"), "--reference", str(a)],
        "one": ["--candidate", str(_row(tmp_path, "o.json", [1], [1.0])), "--reference",
                str(_row(tmp_path, "p.json", [1], [1.0]))],
    }[case]
    (tmp_path / "inc.json").write_text('{"per_episode": [{"terrain_seed": 1}]}')
    (tmp_path / "bad.json").write_text("{not json")
    monkeypatch.setattr("sys.argv", ["x", *argv])
    with pytest.raises(SystemExit, match=needle) as exc:
        script.main()
    assert "\n" not in str(exc.value)
