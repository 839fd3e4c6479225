"""scripts/robustness.py: the matrix covers what the issue lists, renders, and (slow) runs."""

import json
from pathlib import Path

import pytest
from script_module import load_script


def _module():
    return load_script("robustness")


def test_cells_cover_sensing_every_range_end_push_and_latency():
    from hexpipe.sim.params import as_params

    cells = _module().cells()
    names = [c[0] for c in cells]
    assert names[:2] == ["nominal, ideal sensing", "nominal, robot sensing"]
    for rng in ("friction", "torso_mass_scale", "damping_scale", "frictionloss_scale",
                "torque_scale", "sensor_noise_scale", "link_mass_scale", "kp_scale"):
        assert any(n.startswith(f"{rng} low") for n in names), rng
        assert any(n.startswith(f"{rng} high") for n in names), rng
    assert any(n.startswith("2x default push") for n in names)
    assert "action latency +1 tick" in names and "action latency +3 ticks" in names
    for _, sensing, overrides in cells:  # every cell is a valid parameter set
        assert sensing in ("ideal", "robot")
        as_params(overrides)
    push = dict((c[0], c[2]) for c in cells)[next(n for n in names if n.startswith("2x"))]
    assert push["push_force_n"] == 12.0


def test_render_writes_one_row_per_cell():
    row = {"cell": "nominal, robot sensing", "sensing": "robot", "params": {},
           "policy": {"mean_forward_speed": 0.1, "falls": 0, "max_lateral_deviation_m": 0.05},
           "open_loop": {"mean_forward_speed": 0.12, "falls": 1,
                         "max_lateral_deviation_m": None}}
    md = _module().render({"episodes": 3, "episode_s": 20.0,
                           "terrains": {"rocky": {"rows": [row]}}})
    assert "| nominal, robot sensing | 0.100 (0.120) | 0 (1) | 0.050 (-) |" in md


def test_render_shows_the_tuned_cpg_after_the_open_loop():
    row = {"cell": "friction low (0.5)", "sensing": "robot", "params": {"friction": 0.5},
           "policy": {"mean_forward_speed": 0.1, "falls": 0, "max_lateral_deviation_m": 0.05},
           "open_loop": {"mean_forward_speed": 0.12, "falls": 1, "max_lateral_deviation_m": 0.2},
           "tuned_cpg": {"mean_forward_speed": 0.098, "falls": 0,
                         "max_lateral_deviation_m": 0.04}}
    md = _module().render({"episodes": 3, "episode_s": 20.0, "terrains": {"rocky": {
        "rows": [row], "tuned_cpg": {"rate_cpm": 52.5, "sha256": "x"}}}})
    assert "| friction low (0.5) | 0.100 (0.120; 0.098) | 0 (1; 0) | 0.050 (0.200; 0.040) |" in md
    assert "Tuned CPG + hold (52.5 cycles/min): speed 0.098-0.098 m/s, 0 falls" in md


def test_a_rerun_of_one_terrain_keeps_the_others_rows_under_the_same_protocol():
    mod = _module()
    proto = {"episodes": 2, "episode_s": 10.0, "open_loop": True}
    previous = {**proto, "terrains": {t: {"policy_sha256": "old", "rows": []}
                                      for t in ("low-grass", "rocky", "tall-grass")}}
    fresh = {**proto, "wall_s": 1.0, "terrains": {"rocky": {"policy_sha256": "new", "rows": []}}}
    out = mod.merged(previous, fresh)
    assert list(out["terrains"]) == ["low-grass", "rocky", "tall-grass"]  # the table's order
    assert [v["policy_sha256"] for v in out["terrains"].values()] == ["old", "new", "old"]
    assert out["wall_s"] == 1.0
    # another protocol (or no earlier file): the fresh run alone, never a mixed table
    assert mod.merged({**previous, "episodes": 3}, fresh) == fresh
    assert mod.merged(None, fresh) == fresh


@pytest.mark.slow
def test_matrix_runs_on_a_model(tmp_path):
    import shutil

    models = tmp_path / "models"
    shutil.copytree(Path(__file__).resolve().parents[1] / "models" / "rocky", models / "rocky")
    mod = _module()
    mod.cells = lambda: [("nominal, robot sensing", "robot", {}),
                         ("action latency +3 ticks", "robot", {"action_latency_steps": 3})]
    data = mod.run(models, episodes=1, episode_s=1.0)
    rows = data["terrains"]["rocky"]["rows"]
    assert [r["cell"] for r in rows] == ["nominal, robot sensing", "action latency +3 ticks"]
    # the copied folder has the tuned CPG: it runs every cell too
    assert all(r["tuned_cpg"]["mean_forward_speed"] > 0 for r in rows)
    import yaml

    tuned = yaml.safe_load((models / "rocky" / "tuned_cpg.yaml").read_text())["tuned_cpg"]
    assert data["terrains"]["rocky"]["tuned_cpg"]["rate_cpm"] == tuned["rate_cpm"]
    assert json.dumps(data)  # JSON-able
