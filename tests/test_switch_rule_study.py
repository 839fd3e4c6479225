"""scripts/switch_rule_study.py: the delay and switch counts its rules are scored by."""

import numpy as np
from script_module import load_script

from hexpipe.classify.dataset import Episode

LABELS = ["low-grass", "rocky", "tall-grass"]


def _stream():
    """100 ticks on low grass, then rocky; the classifier says rocky from tick 130 with one
    stray rocky tick at 50 and one stray tall-grass tick at 140."""
    labels = np.array([0] * 100 + [1] * 100)
    probs = []
    for k in range(200):
        p = np.full(3, 0.05)
        p[1 if k >= 130 or k == 50 else 0] = 0.9
        if k == 140:
            p[:] = (0.05, 0.05, 0.9)
        probs.append(None if k < 10 else p / p.sum())
    return Episode("course", "open-loop", 0, np.zeros((200, 53), np.float32), labels), probs


def test_hysteresis_and_cusum_delays_and_spurious_switches():
    mod = load_script("switch_rule_study")
    ep, probs = _stream()
    raw = mod.score(mod.hysteresis_rule(LABELS, 1), [ep], [probs], LABELS)
    # argmax: the stray tick at 50 switches to rocky and back (2 spurious), tick 140 to tall
    # grass and back; the boundary (tick 100) is met at tick 130: 31 ticks = 0.62 s
    assert raw["boundaries"] == 1 and raw["missed"] == 0
    assert raw["mean_s"] == 31 * mod.DT_S and raw["within_1s"] == 1
    assert raw["switches"] == 5 and raw["spurious_switches"] == 4
    h3 = mod.score(mod.hysteresis_rule(LABELS, 3), [ep], [probs], LABELS)
    assert h3["switches"] == 1 and h3["mean_s"] == 33 * mod.DT_S  # 3 consistent ticks
    # CUSUM: log(0.9/0.05) = 2.89 a tick; threshold 8 needs 3 ticks, clip 2 needs 5
    c = mod.score(mod.cusum_rule(LABELS, 8.0, 4.0), [ep], [probs], LABELS)
    assert c["switches"] == 1 and c["mean_s"] == 33 * mod.DT_S
    c2 = mod.score(mod.cusum_rule(LABELS, 8.0, 2.0), [ep], [probs], LABELS)
    assert c2["mean_s"] == 35 * mod.DT_S
    # never switching misses the boundary
    never = [p if p is None else np.array([0.9, 0.05, 0.05]) for p in probs]
    m = mod.score(mod.hysteresis_rule(LABELS, 1), [ep], [never], LABELS)
    assert m["missed"] == 1 and m["mean_s"] is None
