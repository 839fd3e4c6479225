"""Terrain classifier runtime + policy switching (issue 14b): ring buffer, hysteresis, handover,
classifier contract checks, `hexpipe run --policies --classifier` and its /hexpipe/terrain
channel, one-line refusals."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from hexpipe.errors import HexpipeError
from hexpipe.runtime.terrain import (
    FEATURE_NAMES,
    METADATA_KEY,
    N_FEATURES,
    FeatureRing,
    PolicySwitcher,
    SwitchLogic,
    TerrainClassifier,
    feature_row,
    load_policy_set,
)

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SHIPPED = MODELS / "classifier" / "classifier.onnx"
LABELS = ["low-grass", "rocky", "tall-grass"]


def tiny_classifier(path: Path, window: int = 6, meta_window: int | None = None,
                    weights: np.ndarray | None = None, labels=LABELS) -> Path:
    """window [1, W, F] -> mean over time -> MatMul -> Softmax; metadata as the trainer's."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w = np.zeros((N_FEATURES, len(labels)), np.float32) if weights is None else weights
    graph = helper.make_graph(
        [helper.make_node("ReduceMean", ["window"], ["m"], axes=[1], keepdims=0),
         helper.make_node("MatMul", ["m", "w"], ["z"]),
         helper.make_node("Softmax", ["z"], ["probs"], axis=-1)],
        "tiny", [helper.make_tensor_value_info("window", TensorProto.FLOAT,
                                               [1, window, N_FEATURES])],
        [helper.make_tensor_value_info("probs", TensorProto.FLOAT, [1, len(labels)])],
        [numpy_helper.from_array(w, "w")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    meta = {"labels": list(labels), "window": meta_window or window, "n_features": N_FEATURES,
            "features": list(FEATURE_NAMES), "rate_hz": 50.0, "hysteresis": 3}
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(meta)
    onnx.save(model, str(path))
    return path


def test_feature_ring_keeps_the_last_rows_in_order():
    ring = FeatureRing(4, 3)
    for k in range(1, 11):
        ring.push(np.full(3, k, np.float32))
        if k < 4:
            assert not ring.full
    win = ring.window()
    assert win.shape == (1, 4, 3) and win.flags["C_CONTIGUOUS"]
    assert win[0, :, 0].tolist() == [7, 8, 9, 10]
    ring.push(np.full(3, 11, np.float32))
    assert ring.window()[0, :, 0].tolist() == [8, 9, 10, 11]


def test_feature_row_layout():
    from hexpipe.control.quaternion import remove_yaw

    obs = np.arange(46, dtype=np.float32)
    yaw = 0.7  # a level body turned about world z: its heading-free quaternion is identity
    obs[0:4] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    row = feature_row(obs, np.pi / 2, np.array([0.25, -0.5]), np.array([0.1, -0.2, 9.8]))
    assert row.shape == (N_FEATURES,) and len(FEATURE_NAMES) == N_FEATURES == 53
    assert row[0:4].tolist() == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-7)
    assert np.array_equal(row[4:46], obs[4:46])
    assert row[46:].tolist() == pytest.approx([1.0, 0.0, 0.25, -0.5, 0.1, -0.2, 9.8], abs=1e-6)
    assert FEATURE_NAMES[46:] == ("cpg.phase_sin", "cpg.phase_cos", "prev_action.0",
                                  "prev_action.1", "imu.accel.x", "imu.accel.y", "imu.accel.z")
    # a heading-free observation passes unchanged: both policy sets give the classifier one row
    tilted = np.array([0.9, 0.3, -0.2, 0.25])
    tilted /= np.linalg.norm(tilted)
    obs[0:4] = tilted
    a = feature_row(obs, 0.0, np.zeros(2), np.zeros(3))[0:4]
    obs[0:4] = remove_yaw(tilted)
    b = feature_row(obs, 0.0, np.zeros(2), np.zeros(3))[0:4]
    assert a.tolist() == pytest.approx(b.tolist(), abs=1e-6)


def test_hysteresis_needs_n_consistent_decisions():
    logic = SwitchLogic(LABELS, hysteresis=3)
    assert logic.active == "low-grass"
    seq = ["rocky", "rocky", "low-grass", "rocky", "rocky", "tall-grass", "rocky", "tall-grass"]
    assert [logic.update(s) for s in seq] == [False] * 8  # never 3 in a row
    assert logic.active == "low-grass"
    assert [logic.update("rocky") for _ in range(3)] == [False, False, True]
    assert logic.active == "rocky" and logic.previous == "low-grass"
    with pytest.raises(HexpipeError, match="hysteresis"):
        SwitchLogic(LABELS, hysteresis=0)


def test_switcher_switches_after_hysteresis_and_cross_fades(tmp_path):
    # weights: the feature prev_action.0 (index 48) votes for rocky, so the classifier's answer
    # follows the action the switcher itself produced -> a switch we can predict exactly.
    w = np.zeros((N_FEATURES, 3), np.float32)
    w[46, 0] = 50.0  # phase_sin > 0 -> low-grass
    w[47, 1] = 50.0  # phase_cos > 0 -> rocky
    clf = TerrainClassifier(tiny_classifier(tmp_path / "c.onnx", window=4, weights=w))
    phase = {"v": np.pi / 2}
    pols = {"low-grass": lambda o: np.array([1.0, 0.0]), "rocky": lambda o: np.array([-1.0, 0.0]),
            "tall-grass": lambda o: np.array([0.0, 1.0])}
    sw = PolicySwitcher(pols, clf, lambda: phase["v"], hysteresis=3, blend_ticks=3,
                        accel=lambda: np.zeros(3))
    obs = np.zeros(46, np.float32)
    obs[0] = 1.0
    acts = [sw(obs)[0] for _ in range(6)]
    assert acts == [1.0] * 6 and sw.active == "low-grass" and sw.decision["label"] == "low-grass"
    assert sw.decision["window_full"] and len(sw.decision["probabilities"]) == 3
    phase["v"] = 0.0  # from now on the rows say rocky; the window turns over in 2-3 ticks
    for _ in range(40):
        sw(obs)
        if sw.switches:
            break
    tick = sw.switches[0]["tick"]
    assert sw.switches[0] == {"tick": tick, "from": "low-grass", "to": "rocky"}
    assert sw.decision["switched"] and sw.decision["active_policy"] == "rocky"
    # hysteresis: exactly 3 rocky decisions happened before the switch
    first_rocky = tick - 2
    assert 6 <= first_rocky <= 10
    # the cross-fade: 1 -> -1 in blend_ticks + 1 steps, linear
    fade = [sw.decision["blend_weight"]] + [None] * 3
    vals = [float(sw.prev_action[0])]
    for k in range(1, 4):
        vals.append(float(sw(obs)[0]))
        fade[k] = sw.decision["blend_weight"]
    assert fade == pytest.approx([0.25, 0.5, 0.75, 1.0])
    assert vals == pytest.approx([0.5, 0.0, -0.5, -1.0])


def test_missing_policy_for_a_label_is_one_line(tmp_path):
    clf = TerrainClassifier(tiny_classifier(tmp_path / "c.onnx"))
    with pytest.raises(HexpipeError, match="no policy for terrain tall-grass") as err:
        PolicySwitcher({"low-grass": abs, "rocky": abs}, clf, lambda: 0.0)
    assert "\n" not in str(err.value)
    d = tmp_path / "pols"
    for lab in ("low-grass", "rocky"):
        (d / lab).mkdir(parents=True)
        shutil.copy(MODELS / lab / "policy.onnx", d / lab / "policy.onnx")
    with pytest.raises(HexpipeError, match="has no policy for terrain tall-grass") as err:
        load_policy_set(d, LABELS)
    assert "\n" not in str(err.value)
    shutil.copy(MODELS / "tall-grass" / "policy.onnx", d / "tall-grass.onnx")  # bundle layout
    assert sorted(load_policy_set(d, LABELS)) == LABELS


def test_classifier_window_other_than_its_metadata_is_one_line(tmp_path):
    bad = tiny_classifier(tmp_path / "bad.onnx", window=6, meta_window=8)
    with pytest.raises(HexpipeError, match=r"takes input \[1, 6, 53\] but its metadata says "
                                           r"window 8") as err:
        TerrainClassifier(bad)
    assert "\n" not in str(err.value)
    other_labels = tiny_classifier(tmp_path / "l.onnx", labels=LABELS[:2])
    assert TerrainClassifier(other_labels).labels == tuple(LABELS[:2])
    with pytest.raises(HexpipeError, match="does not exist"):
        TerrainClassifier(tmp_path / "nope.onnx")
    # the folder `train-classifier --out` wrote stands for its classifier.onnx
    folder = tmp_path / "clf"
    folder.mkdir()
    with pytest.raises(HexpipeError, match="has no classifier.onnx") as err:
        TerrainClassifier(folder)
    assert "\n" not in str(err.value)
    shutil.copy(other_labels, folder / "classifier.onnx")
    assert TerrainClassifier(folder).path == folder / "classifier.onnx"
    assert TerrainClassifier(folder).labels == tuple(LABELS[:2])
    (tmp_path / "junk.onnx").write_bytes(b"not onnx")
    with pytest.raises(HexpipeError, match="not a loadable ONNX"):
        TerrainClassifier(tmp_path / "junk.onnx")


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped classifier")
def test_shipped_classifier_contract():
    clf = TerrainClassifier(SHIPPED)
    assert clf.labels == tuple(LABELS)
    assert 50 <= clf.window <= 100 and clf.rate_hz == 50.0
    probs = clf(np.zeros((1, clf.window, N_FEATURES), np.float32))
    assert probs.shape == (3,) and abs(float(probs.sum()) - 1.0) < 1e-5
    metrics = json.loads((SHIPPED.parent / "metrics.json").read_text())
    assert set(metrics["heldout_accuracy_per_terrain"]) == set(LABELS)
    assert (SHIPPED.parent / "confusion.png").is_file()
    assert (SHIPPED.parent / "config.yaml").is_file()


def _cli(*args):
    from typer.testing import CliRunner

    from hexpipe.cli import app

    return CliRunner().invoke(app, list(args))


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped classifier")
def test_run_switched_records_terrain_channel(tmp_path):
    """`hexpipe run --policies models --classifier ...` in sim; every tick's decision is on
    /hexpipe/terrain and validates against the channel's JSON schema."""
    import jsonschema
    from mcap.reader import make_reader

    rec = tmp_path / "run.mcap"
    clf = TerrainClassifier(SHIPPED)
    # long enough for the window to fill (window ticks at 50 Hz) and for 0.5 s of decisions
    duration_s = clf.window / 50.0 + 0.5
    res = _cli("run", "--policies", str(MODELS), "--classifier", str(SHIPPED), "--terrain",
               "rocky", "--fast", "--duration", f"{duration_s:g}", "--record", str(rec))
    assert res.exit_code == 0, res.output
    assert "terrain switching:" in res.output
    msgs, schema = [], None
    with rec.open("rb") as f:
        for sch, _chan, msg in make_reader(f).iter_messages(topics=["/hexpipe/terrain"]):
            schema = json.loads(sch.data)
            msgs.append(json.loads(msg.data))
    assert len(msgs) >= clf.window + 20
    assert schema["title"] == "/hexpipe/terrain" and "active_policy" in schema["properties"]
    for m in msgs:
        jsonschema.validate(m, schema)
    assert [m["window_full"] for m in msgs[:clf.window]] == [False] * (clf.window - 1) + [True]
    full = [m for m in msgs if m["window_full"]]
    assert all(m["label"] in LABELS and abs(sum(m["probabilities"]) - 1) < 1e-4 for m in full)
    summary = json.loads((tmp_path / "run.summary.json").read_text())
    assert summary["switching"]["final_policy"] == msgs[-1]["active_policy"]
    assert len(summary["switching"]["switches"]) == sum(m["switched"] for m in msgs)


def test_run_refusals_are_one_line(tmp_path):
    clf = tiny_classifier(tmp_path / "c.onnx")
    d = tmp_path / "pols"
    (d / "rocky").mkdir(parents=True)
    shutil.copy(MODELS / "rocky" / "policy.onnx", d / "rocky" / "policy.onnx")
    res = _cli("run", "--policies", str(d), "--classifier", str(clf), "--fast", "--duration",
               "1")
    assert res.exit_code == 2
    assert "has no policy for terrain low-grass, tall-grass" in res.output
    assert len(res.output.strip().splitlines()) == 1
    bad = tiny_classifier(tmp_path / "bad.onnx", window=6, meta_window=7)
    res = _cli("run", "--policies", str(MODELS), "--classifier", str(bad), "--fast",
               "--duration", "1")
    assert res.exit_code == 2 and "metadata says window 7" in res.output
    assert len(res.output.strip().splitlines()) == 1
    res = _cli("run", "--policies", str(MODELS), "--fast", "--duration", "1")
    assert res.exit_code == 2 and "needs both --policies" in res.output


def test_score_episode_counts_each_boundary_once_and_its_delay():
    from hexpipe.stages.switching_eval import score_episode

    # the torso wobbles over the boundary at x = 1.0 (ticks 10..12), the classifier's window
    # is 3 ticks, the active policy follows 4 ticks after the first crossing
    x = np.array([0.1 * k for k in range(10)] + [1.0, 0.99, 1.01] + [1.1 + 0.1 * k
                                                                      for k in range(7)])
    truth = ["low-grass" if xi < 1.0 else "rocky" for xi in x]
    active = ["low-grass"] * 13 + ["rocky"] * 7
    decided = [None, None] + ["low-grass"] * 10 + ["rocky"] * 8
    rec = {"truth": truth, "decided": decided, "active": active,
           "switches": [{"tick": 13, "from": "low-grass", "to": "rocky"}]}
    sc = score_episode(rec, LABELS, 3, 0.02, x, boundaries_m=[1.0])
    assert len(sc["boundaries"]) == 1
    b = sc["boundaries"][0]
    assert b["tick"] == 10 and b["from"] == "low-grass" and b["to"] == "rocky"
    assert b["delay_s"] == pytest.approx(4 * 0.02)
    assert sc["switches"][0]["x_m"] == pytest.approx(1.1)  # the switch's tick 13
    assert sc["total"] == 18  # ticks 2..19 have a decision
    assert sc["hits"] == sum(d == t for d, t in zip(decided, truth) if d is not None)
    # pure windows: all 3 rows on one terrain
    assert sc["pure_conf"].sum() == sc["pure_total"] < sc["total"]


def test_course_delays_from_a_labelled_stream(tmp_path):
    from hexpipe.classify.dataset import Episode
    from hexpipe.classify.train import course_delays

    # the classifier answers from the phase feature: sin > 0 -> low-grass, cos > 0 -> rocky
    w = np.zeros((N_FEATURES, 3), np.float32)
    w[46, 0] = 50.0
    w[47, 1] = 50.0
    clf = TerrainClassifier(tiny_classifier(tmp_path / "c.onnx", window=4, weights=w))
    rows = np.zeros((60, N_FEATURES), np.float32)
    rows[:30, 46] = 1.0  # low-grass rows, then rocky rows
    rows[30:, 47] = 1.0
    labels = np.array([0] * 30 + [1] * 30)
    d = course_delays(clf, [Episode("course", "x", 0, rows, labels)], hysteresis=3, dt_s=0.02)
    assert len(d) == 1 and d[0]["from"] == "low-grass" and d[0]["to"] == "rocky"
    # window 4: the argmax turns rocky once 3 of 4 rows are rocky (tick 32); 3 decisions -> 34
    assert d[0]["delay_s"] == pytest.approx((34 - 30 + 1) * 0.02)


@pytest.mark.slow
def test_eval_switched_on_a_course(tmp_path):
    """`hexpipe eval --terrain course:... --policies --classifier`: the course eval's outputs
    plus the classifier / switching scores (slow: builds a course and runs it)."""
    w = np.zeros((N_FEATURES, 3), np.float32)
    w[46, 0] = 50.0  # phase: the tiny classifier flips between low-grass and rocky each cycle
    w[47, 1] = 50.0
    clf = tiny_classifier(tmp_path / "c.onnx", window=10, weights=w)
    out = tmp_path / "ev"
    res = _cli("eval", "--terrain", "course:low-grass,rocky:0.5", "--policies", str(MODELS),
               "--classifier", str(clf), "--episodes", "1", "--episode-s", "8", "--out",
               str(out))
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())
    c = m["classifier"]
    assert c["labels"] == LABELS and np.array(c["confusion"]).sum() > 200
    assert 0 <= c["accuracy"] <= 1 and m["n_switches"] == len(m["switches"][0]) > 0
    assert m["per_segment"][0]["label"] == "low-grass" and m["course"]["boundaries_m"]
    assert (out / "path_active.png").is_file()
    for b in m["boundaries"][0]:
        assert b["to"] == "rocky" and b["x_m"] == pytest.approx(0.5)


def test_runtime_terrain_imports_no_heavy_packages():
    import os
    import subprocess
    import sys

    code = ("import sys, hexpipe.runtime.terrain, hexpipe.stages.switching\n"
            "print(','.join(m for m in ('gymnasium', 'torch', 'mujoco', 'stable_baselines3') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


def test_mixed_attitude_inputs_share_the_full_quaternion_and_each_policy_sees_its_own():
    """The shipped set may mix attitude inputs (the filter's quaternion, heading-relative or
    its heading-free part). The shared pipeline must observe the full (or heading-relative)
    quaternion and a heading-free policy must act exactly as on its own pipeline's observation
    (the swing of a heading-relative quaternion is the swing of the filter's)."""
    from hexpipe.control.quaternion import remove_yaw
    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.stages.switching import open_switching

    modes = {lab: OnnxPolicy(MODELS / lab / "policy.onnx").spec.sensors.attitude_obs
             for lab in ("low-grass", "rocky", "tall-grass")}
    if len(set(modes.values())) == 1:
        pytest.skip(f"the shipped policies share one attitude input ({modes})")
    switcher, spec, _ = open_switching(MODELS, MODELS / "classifier" / "classifier.onnx")
    # heading_relative (a bias-corrected filter) where any policy observes it, else the quat
    shared = "heading_relative" if "heading_relative" in modes.values() else "quat"
    assert spec.sensors.attitude_obs == shared
    rng = np.random.default_rng(0)
    for lab, mode in modes.items():
        own = OnnxPolicy(MODELS / lab / "policy.onnx")
        for _ in range(5):
            obs = rng.normal(0.0, 0.3, 46).astype(np.float32)
            q = rng.normal(size=4)
            q *= np.sign(q[0]) / np.linalg.norm(q)  # w >= 0, as the observation builder gives
            obs[0:4] = q
            seen = obs.copy()
            if mode == "heading_free":
                seen[0:4] = remove_yaw(q)
            np.testing.assert_allclose(switcher.policies[lab](obs), own(seen), atol=1e-6)


def test_hysteresis_sweep_picks_the_shortest_that_stops_the_flapping(tmp_path):
    """A stream with one boundary and a stray 4-tick burst of the wrong terrain before it:
    hysteresis 3 switches on the burst (spurious), 5 does not and still detects the boundary
    within 1 s; the sweep's choice is 5 (calm, then the most within 1 s, then the shorter)."""
    from hexpipe.classify.dataset import Episode
    from hexpipe.classify.train import active_labels, hysteresis_sweep

    w = np.zeros((N_FEATURES, 3), np.float32)
    w[46, 0] = 50.0  # phase_sin -> low-grass, phase_cos -> rocky
    w[47, 1] = 50.0
    clf = TerrainClassifier(tiny_classifier(tmp_path / "c.onnx", window=1, weights=w))
    rows = np.zeros((100, N_FEATURES), np.float32)
    rows[:60, 46] = 1.0
    rows[20:24, 46], rows[20:24, 47] = 0.0, 1.0  # the stray burst
    rows[60:, 47] = 1.0
    labels = np.array([0] * 60 + [1] * 40)
    assert active_labels(["rocky"] * 3, LABELS, 3, "low-grass") == ["low-grass"] * 2 + ["rocky"]
    sweep = hysteresis_sweep(clf, [Episode("course", "x", 0, rows, labels)], 0.02,
                             choices=(3, 5, 8))
    by = {r["hysteresis"]: r for r in sweep["rows"]}
    assert by[3]["switches"] == 3 and by[3]["spurious_switches"] == 2
    assert by[5]["switches"] == 1 and by[5]["spurious_switches"] == 0
    assert by[5]["within_1s"] == 1 and by[5]["mean_s"] == pytest.approx(5 * 0.02)
    assert sweep["chosen"] == 5


def test_course_windows_fully_inside_a_terrain_exclude_the_transitions():
    from hexpipe.classify.dataset import windows
    from hexpipe.terrain.course import BODY_HALF_M, layout, make_course_config

    lay = layout(make_course_config("low-grass,rocky", 2.0, transition_m=0.5))
    x = np.array([0.0, 1.5, 2.0 - 0.25 - BODY_HALF_M + 1e-3, 2.0, 2.0 + 0.45 + 1e-3, 3.0])
    assert lay.clear_of_transitions(x).tolist() == [True, True, False, False, True, True]
    feats = np.arange(6, dtype=np.float32)[:, None]
    lab = np.array([0, 0, 0, 1, 1, 1])
    _, y = windows(feats, lab, 2, 1)
    assert y.tolist() == [0, 0, 1, 1]  # label-pure windows
    xw, y = windows(feats, lab, 2, 1, clear=lay.clear_of_transitions(x))
    assert y.tolist() == [0, 1] and xw[:, 0, 0].tolist() == [0.0, 4.0]


def test_oracle_switching_follows_the_true_terrain_at_once(tmp_path):
    """`--oracle`: the ground-truth terrain decides (one-hot, window 1, hysteresis 1): the
    policy changes on the first tick the eval reports a new terrain, with the usual
    cross-fade; a label outside the classifier's keeps the last decision."""
    from hexpipe.stages.switching import OracleClassifier, open_switching
    from hexpipe.stages.switching_eval import tell_truth

    clf = tiny_classifier(tmp_path / "c.onnx", window=6)
    sw, _, meta = open_switching(MODELS, clf, hysteresis=7, blend_ticks=2, oracle=True)
    assert isinstance(sw.classifier, OracleClassifier) and sw.logic.hysteresis == 1
    assert meta["hexpipe.switching"]["oracle"] is True
    pols = {lab: (lambda o, v=float(i): np.array([v, 0.0], np.float32))
            for i, lab in enumerate(LABELS)}  # low-grass acts 0, rocky 1, tall-grass 2
    sw = PolicySwitcher(pols, sw.classifier, lambda: 0.0, hysteresis=1, blend_ticks=2,
                        accel=lambda: np.zeros(3))
    obs = np.zeros(46, np.float32)
    obs[0] = 1.0
    truth = ["low-grass"] * 3 + ["rocky"] * 4 + [None, "tall-grass"]
    acts = []
    for lab in truth:
        tell_truth(sw, lab)
        acts.append(float(sw(obs)[0]))
        assert sw.decision["label"] == (lab or "rocky")
    assert sw.switches == [{"tick": 3, "from": "low-grass", "to": "rocky"},
                           {"tick": 8, "from": "rocky", "to": "tall-grass"}]
    # the cross-fade over blend_ticks = 2: weights 1/3, 2/3, then the new policy alone
    assert acts == pytest.approx([0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1 + 1 / 3])


def test_eval_oracle_needs_policy_switching(tmp_path):
    res = _cli("eval", "--terrain", "low-grass", "--open-loop", "--oracle", "--episodes", "1")
    assert res.exit_code != 0 and "--oracle needs --policies" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_boundary_windows_of_a_training_course_are_labelled_like_the_splices():
    """Windows across a real boundary: the newest row's terrain once it fills min_new_frac of
    the window, else the oldest row's; label-pure windows are left to `windows`."""
    from hexpipe.classify.dataset import boundary_windows

    feats = np.arange(12, dtype=np.float32)[:, None]
    lab = np.array([0] * 6 + [1] * 6)
    xw, y = boundary_windows(feats, lab, 4, 1, 0.5)
    assert xw[:, 0, 0].tolist() == [3.0, 4.0, 5.0]  # the three windows that hold both
    assert y.tolist() == [0, 1, 1]  # 1/4 new -> old terrain; 2/4 and 3/4 -> the new one
    xw, y = boundary_windows(feats, lab, 4, 2, 0.8)
    assert xw[:, 0, 0].tolist() == [4.0] and y.tolist() == [0]
    assert boundary_windows(feats[:3], lab[:3], 4, 1, 0.5)[0].shape == (0, 4, 1)


def test_training_windows_add_the_training_courses_boundaries():
    """Training windows: every label-pure window (single terrains and courses), the windows
    across the courses' real boundaries, then splice_ratio x the pure count of synthetic
    changes (made from the single-terrain streams only)."""
    from hexpipe.classify.dataset import Episode
    from hexpipe.classify.train import ClassifierConfig, training_windows

    cfg = ClassifierConfig(window=4, stride=1, splice_ratio=0.5, splice_min_new_frac=0.5)
    t = np.arange(20)
    rows = np.zeros((20, N_FEATURES), np.float32)
    rows[:, 46], rows[:, 47] = np.sin(t), np.cos(t)  # a phase to join the splices on
    singles = [Episode(lab, "x", 0, rows.copy(), np.full(20, i)) for i, lab in
               enumerate(LABELS[:2])]
    course = Episode("course", "x", 0, rows.copy(), np.array([0] * 10 + [1] * 10))
    rng = np.random.default_rng(0)
    x, y, n_real, n_spliced = training_windows(cfg, singles + [course], [course], rng)
    n_pure = 2 * 17 + (7 + 7)  # windows of 4 in 20 rows; the course's pure ones each side
    assert n_real == n_pure + 3 and n_spliced == n_pure // 2
    assert x.shape == (n_real + n_spliced, 4, N_FEATURES) and len(y) == len(x)
    _, y0, n0, _ = training_windows(cfg, singles + [course], [], np.random.default_rng(0))
    assert n0 == n_pure  # without training courses: no boundary windows


def test_switching_report_tables_the_oracle_row_and_per_segment_rewards(tmp_path):
    """scripts/switching_report.py: the oracle row sits beside the classifier's, "vs best
    single" compares against the single policies and the open loop only, and each row's
    per-segment reward is tabled."""
    import argparse

    from script_module import load_script

    rep = load_script("switching_report")
    seg = [{"index": 0, "label": "low-grass", "reached": 2, "reward": 900.0,
            "reward_per_s": 30.0, "mean_forward_speed": 0.1, "falls": 0},
           {"index": 1, "label": "rocky", "reached": 0, "reward": None, "reward_per_s": None,
            "mean_forward_speed": None, "falls": 0}]
    clf = {"accuracy": 0.9, "accuracy_pure": 0.95, "switches": 2,
           "delay": {"n": 1, "missed": 0, "mean": 0.5, "max": 0.5, "within_1s": 1}}
    seeds = {"terrain_seeds": [900000, 900001]}
    rows = {"course": [
        {"name": "switched (classifier)", "mean_reward": 90.0, "speed": 0.1, "falls": 0,
         "episodes": 2, "per_segment": seg, **clf},  # no episode rewards (an older row)
        {"name": "switched (oracle: true terrain)", "mean_reward": 120.0, "speed": 0.1,
         "falls": 0, "episodes": 2, "per_segment": seg, **clf,
         "episode_rewards": [132.0, 108.0], **seeds},  # 1.2 x the single's, episode by episode
        {"name": "single: low-grass policy", "mean_reward": 100.0, "speed": 0.1, "falls": 0,
         "episodes": 2, "per_segment": seg, "episode_rewards": [110.0, 90.0], **seeds},
        {"name": "open-loop CPG", "mean_reward": 80.0, "speed": 0.1, "falls": 0,
         "episodes": 2, "per_segment": None}]}
    args = argparse.Namespace(episodes=2, episode_s=None, policies=MODELS,
                              classifier=SHIPPED, table_episodes=None, sensors="robot",
                              config=ROOT / "configs" / "shipped.yaml", out=tmp_path)
    rep._write_md(args, rows, ["course"])
    md = (tmp_path / "switching.md").read_text()
    # the interval pairs the episodes: a constant 1.2 x on every seed is +20 % exactly
    assert "| switched (oracle: true terrain) | 120.0 | +20.0% | +20.0 .. +20.0 % |" in md
    assert "| switched (classifier) | 90.0 | -10.0% | - |" in md
    assert "| single: low-grass policy | 100.0 | +0.0% | - |" in md
    assert "| single: low-grass policy | 900 / 30.0 / 0.100 (0) | not reached |" in md
    assert md.count("/ 30.0 /") == 3  # the open loop has no per-segment row
    # "How it works" states the shipped classifier's own labelling share and hysteresis
    import yaml

    own = yaml.safe_load((SHIPPED.parent / "config.yaml").read_text())["classifier"]
    assert f"once it fills {100 * own['splice_min_new_frac']:g} % of the window" in md


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped classifier")
def test_switching_report_runs_every_row_from_its_seed(tmp_path):
    """`--seed S`: every row (the switched one split in chunks too) runs terrain seeds 900000 +
    S.., the table says which, chunks of another seed in the folder are not merged, and a row
    saved from other seeds is refused rather than tabled beside the new ones."""
    import os
    import subprocess
    import sys

    def report(*extra):
        cmd = [sys.executable, str(ROOT / "scripts" / "switching_report.py"), "--terrain",
               "low-grass", "--episodes", "2", "--episode-s", "1", "--chunks", "2", "--jobs",
               "2", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out"), *extra]
        return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300,
                              env={**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"})

    assert report("--seed", "7").returncode == 0
    rows = {p.parent.name: json.loads(p.read_text())
            for p in (tmp_path / "runs" / "low-grass").glob("*/row.json")}
    assert sorted(rows) == ["open-loop", "single-low-grass", "single-rocky",
                            "single-tall-grass", "switched"]
    assert all(r["terrain_seeds"] == [900007, 900008] and r["seed"] == 7 for r in rows.values())
    md = (tmp_path / "out" / "switching.md").read_text()
    assert "--episodes 2 --seed 7" in md and "terrain seeds (900007-900008)" in md
    # the switched row again from seed 9: chunk-7 and chunk-8 stay in the folder, unmerged
    got = report("--seed", "9", "--rows", "switched")
    assert got.returncode == 1 and "row low-grass on low-grass ran from seed 7, not 9" in got.stderr
    switched = json.loads((tmp_path / "runs" / "low-grass" / "switched" / "row.json").read_text())
    assert switched["terrain_seeds"] == [900009, 900010]
    assert switched["chunks"] == ["chunk-9", "chunk-10"]
    assert (tmp_path / "runs" / "low-grass" / "switched" / "chunk-7").is_dir()


def test_switching_report_says_how_the_hysteresis_was_chosen(tmp_path):
    """The report's recipe text follows the classifier's config.yaml: a hysteresis set at
    training is named with its closed-loop choice, 0 means the offline sweep chose it."""
    import yaml
    from script_module import load_script

    rep = load_script("switching_report")
    onnx = tmp_path / "classifier.onnx"
    for hyst, frac, want in ((5, 0.2, "(5) was set at training"), (0, 0.4, "`hysteresis_sweep`: of")):
        (tmp_path / "config.yaml").write_text(yaml.safe_dump(
            {"classifier": {"hysteresis": hyst, "splice_min_new_frac": frac}}))
        got = rep._classifier_recipe(onnx)
        assert want in got["hysteresis_text"] and got["new_pct"] == f"{100 * frac:g}"


@pytest.mark.skipif(not (MODELS / "rocky" / "policy.onnx").is_file(), reason="no shipped policy")
def test_classifier_rollouts_drive_the_policies_in_their_own_env(tmp_path):
    """`train-classifier` collects with the drivers' env (their action filter, attitude input,
    gait), the one `hexpipe eval --policies` simulates them in, not a default env; the cache key
    changes with the drivers' files."""
    from hexpipe.classify.dataset import env_config
    from hexpipe.classify.train import ClassifierConfig, _drivers, drivers_key
    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.sim.env import resolve_config
    from hexpipe.stages.switching import open_switching

    cfg = ClassifierConfig(policies_dir=str(MODELS))
    drivers, base = _drivers(cfg, say=lambda _: None)
    assert set(drivers) == {"open-loop", *(f"policy:{t}" for t in LABELS)}
    got = resolve_config(env_config("rocky", 5.0, "robot", True, base))
    _, spec, _ = open_switching(MODELS, SHIPPED) if SHIPPED.is_file() else (None, None, None)
    own = OnnxPolicy(MODELS / "rocky" / "policy.onnx").spec
    assert got.action_mapping.filter_alpha == own.action_mapping.filter_alpha
    # the gait's rate is the first policy's; a policy trained at another drives at its own
    # (`driver_rates`, tests/test_gait_shape_switching.py)
    first = OnnxPolicy(MODELS / LABELS[0] / "policy.onnx").spec
    assert got.cpg.rate_cpm == first.cpg["rate_cpm"]
    if spec is not None:
        assert got.sensors.attitude_obs == spec.sensors.attitude_obs
    # the collection's own settings still win: the robot's sensing, randomized physics
    assert got.sensors.preset == "robot" and got.sensors.bus == "lx115200"
    assert got.randomization.enabled and got.terrain == "rocky" and got.episode_s == 5.0
    # no drivers: the default env (the open-loop CPG alone)
    only_ol, empty = _drivers(ClassifierConfig(policies_dir=str(tmp_path)), say=lambda _: None)
    assert list(only_ol) == ["open-loop"] and empty == {}
    assert drivers_key(ClassifierConfig(policies_dir=str(tmp_path))) != drivers_key(cfg)


def test_hysteresis_choice_bounds_the_flapping_before_the_delay():
    """The shipped classifier's sweep (2026-12-20): hysteresis 3 detects 12 of 18 boundaries
    within 1 s but switches 102 times spuriously on 10 episodes; the choice is the calm one
    with the most boundaries within 1 s (8), not the fastest flapping one."""
    from hexpipe.classify.train import choose_hysteresis

    def row(h, within, spurious, missed=0):
        return {"hysteresis": h, "within_1s": within, "spurious_switches": spurious,
                "missed": missed}

    rows = [row(3, 12, 102), row(5, 9, 27), row(8, 7, 5), row(12, 6, 4), row(16, 6, 2)]
    assert choose_hysteresis(rows, 10) == 8
    assert choose_hysteresis(rows + [row(6, 7, 3)], 10) == 6  # a tie on delay: the shorter
    assert choose_hysteresis([row(3, 12, 102), row(5, 9, 27)], 10) == 5  # none calm: fewest
    assert choose_hysteresis([row(3, 5, 0, missed=1), row(5, 4, 0)], 10) == 5  # misses none


def test_paired_gain_ci_pairs_the_episodes():
    """The gain's interval resamples the episodes jointly: a hard seed hard for both rows
    leaves the interval narrow; the same rewards unpaired (shuffled) widen it."""
    from hexpipe.analysis.course import paired_gain_ci

    rng = np.random.default_rng(1)
    ref = rng.normal(10000.0, 800.0, 10)
    row = 1.12 * ref + rng.normal(0.0, 300.0, 10)
    lo, hi = paired_gain_ci(row, ref)
    assert lo < 100 * (row.mean() / ref.mean() - 1) < hi and hi - lo < 3.0
    lo_u, hi_u = paired_gain_ci(rng.permutation(row), ref)
    assert hi_u - lo_u > 2 * (hi - lo)
    assert paired_gain_ci(1.1 * ref, ref) == pytest.approx((10.0, 10.0))
    with pytest.raises(ValueError, match="equally long"):
        paired_gain_ci(row[:5], ref)
