"""scripts/reward_terms.py: the reward of a committed eval split into its terms, by the eval's
own episode loop (the summed terms must give the committed per-episode reward)."""

from pathlib import Path

import pytest
from script_module import load_script

script = load_script("reward_terms")


def test_terms_add_up_to_the_committed_open_loop_episode(monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[1])  # MODELS is relative: the repo's
    row = script.driver_terms("tall-grass", "open-loop", 1)
    terms = row["mean_terms"]
    assert row["max_abs_diff_to_committed"] < 1e-6  # the same episode as the committed eval's
    assert terms["total"] == pytest.approx(sum(v for k, v in terms.items() if k != "total"))
    assert terms["action_rate"] == 0.0  # the open loop's action never changes
    assert terms["velocity"] > 0 > terms["orientation"]


def test_bad_episode_count_is_one_line(monkeypatch):
    monkeypatch.setattr("sys.argv", ["x", "--terrain", "rocky", "--episodes", "11"])
    with pytest.raises(SystemExit, match="--episodes 11: give 1 .. 10"):
        script.main()
