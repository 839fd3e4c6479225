"""scripts/choose_hysteresis.py: the closed-loop hysteresis rule (docs/method.md, session 10)
on real switched evals of the shipped set, and its one-line errors."""

import json

import pytest
from script_module import load_script

script = load_script("choose_hysteresis")


def _row(h, course="course", mean=0.5, missed=0, n=2):
    return {"course": course, "hysteresis": h, "boundaries": n, "missed": missed,
            "delay_mean_s": mean}


def test_rule_picks_the_calmest_value_that_passes_on_every_course():
    # session 18's validation cells (docs/method.md, "Fifth round"): 8 is the largest value
    # with a mean delay <= 1 s on both courses
    rows = [_row(5, mean=0.46), _row(5, "1m", mean=0.67), _row(8, mean=0.77),
            _row(8, "1m", mean=0.93), _row(12, mean=1.04), _row(12, "1m", mean=1.20)]
    assert script.choose(rows) == 8
    assert script.choose(rows, max_delay_s=1.25) == 12
    # a missed boundary fails its value however short the other delays are
    rows[3] = _row(8, "1m", mean=0.5, missed=1)
    assert script.choose(rows) == 5
    # a cell that crossed no boundary proves nothing
    assert script.choose([_row(5, n=0, mean=None)]) is None
    assert script.choose([_row(5, mean=1.3)]) is None


@pytest.mark.parametrize(("argv", "needle"), [
    (["--hysteresis", "5,x"], "whole numbers"),
    (["--hysteresis", "0,5"], ">= 1"),
    (["--episodes", "0"], "--episodes"),
    (["--classifier", "/nonexistent/clf.onnx"], "does not exist"),
    (["--policies", "/nonexistent"], "--policies"),
])
def test_bad_input_is_one_line_before_any_rollout(argv, needle, tmp_path):
    with pytest.raises(SystemExit, match=needle):
        script.main([*argv, "--out", str(tmp_path)])
    assert not (tmp_path / "choice.json").exists()


def test_a_real_cell_of_the_shipped_set_on_the_short_course(tmp_path, capsys):
    # one episode of the 1 m course, cut after its first boundary (10 s at 0.1 m/s): a real
    # switched eval of models/ and the shipped classifier folder
    course = "course:low-grass,rocky,tall-grass:1"
    with pytest.raises(SystemExit, match="no hysteresis in|chosen") as exc:
        script.main(["--course", course, "--hysteresis", "3", "--episodes", "1",
                     "--episode-s", "13", "--max-delay-s", "0.0001", "--out", str(tmp_path)])
    assert "no hysteresis in [3] passes" in str(exc.value)
    choice = json.loads((tmp_path / "choice.json").read_text())
    (row,) = choice["rows"]
    assert choice["chosen"] is None and choice["courses"] == [course]
    assert choice["classifier"].endswith("classifier.onnx")  # the folder resolved to its file
    assert row["hysteresis"] == 3 and row["boundaries"] == 1 and row["falls"] == 0
    cell = json.loads((tmp_path / course.replace(":", "_") / "h3" / "metrics.json").read_text())
    assert cell["switching"]["hysteresis"] == 3
    assert row["delay_mean_s"] == cell["boundary_delay_s"]["mean"]
    assert row["missed"] == 0 and 0.0 <= row["delay_mean_s"] <= 3.0  # 1 m crossed by 13 s
    assert "h3: reward" in capsys.readouterr().out
