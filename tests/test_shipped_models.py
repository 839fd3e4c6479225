"""The shipped policies: their files are consistent, their committed metrics meet what they
meet (and the issue's targets they miss are listed, so a change either way shows), and (slow)
the metrics reproduce exactly from the committed zip and seed."""

import json
from pathlib import Path

import pytest
import yaml

from hexpipe.analysis import acceptance

MODELS = Path(__file__).resolve().parents[1] / "models"
TERRAINS = ("low-grass", "rocky", "tall-grass")
STABILITY = acceptance.STABILITY
# Policies kept from the previous round (heading_free, lambda_v 50, 60 000 steps) because the
# one retrained under today's configs/shipped.yaml was not better (docs/method.md "The shipped
# models"): none this round, all three are retrained.
KEPT_PREVIOUS: set[str] = set()
# The action filter the policies ship with (docs/method.md "Action filter").
SHIPPED_FILTER_ALPHA = 0.1  # one for all three: switched policies share the loop's filter
SHIPPED_HEADING_GAIN = 0.5  # the heading hold, set after training (docs/method.md "Heading hold")
# The committed config a model trained with, where not configs/shipped.yaml (e.g. a policy
# fine-tuned with `--init-from`, which then pins its parent).
TRAINING_CONFIG: dict[str, str] = {"rocky": "rocky-finetune-continue-lv8.yaml",
                                   "low-grass": "low-grass-finetune-52.yaml"}
# The action filter a policy trained with, where not 1.0 (the rocky and low-grass fine-tunes ran
# the shipping filter inside the training loop; tall grass had it set afterwards,
# scripts/set_action_filter.py).
TRAINED_FILTER_ALPHA: dict[str, float] = {"rocky": 0.1, "low-grass": 0.1}
# Issue 11's targets these policies do not meet yet (docs/method.md, models/README.md).
KNOWN_MISSES = {
    # fine-tuned on the 52-cycle gait (session 14's run, shipped in session 16; docs/method.md
    # "Low grass on the 52-cycle gait"): every target met against the nominal gait's open
    # loop; against its own CPG's open loop (open_loop_own_rate_metrics.json) it earns less
    # and shakes 1 % more vertically
    "low-grass": set(),
    # the lambda_v 8 continuation of session 17 (its 7.5k snapshot, the hold in the training
    # loop; docs/method.md "Fifth round", sessions 17-18): every target met, make demo's too;
    # 0.099 m/s on these seeds, 0.101 on the fresh ones
    "rocky": set(),
    # every issue-11 target met; its reward is 2.6 % below the open loop's at filter 0.1 with the
    # heading hold (4.3 % without it, 0.3 % at filter 0.2; hexpipe's own check); the gap is the
    # action-rate term the open loop never pays (scripts/reward_terms.py, docs/method.md)
    "tall-grass": {"reward above open-loop"},
}


def _load(terrain, prefix=""):
    folder = MODELS / terrain
    return (json.loads((folder / f"{prefix}metrics.json").read_text()),
            json.loads((folder / f"open_loop_{prefix}metrics.json").read_text()))


def missed_targets(terrain: str) -> set[str]:
    pol, ol = _load(terrain)
    stand, _ = _load(terrain, "standing_")
    return acceptance.missed(terrain, pol, stand, ol)


@pytest.mark.parametrize("terrain", TERRAINS)
def test_shipped_model_files_and_training_setup(terrain):
    folder = MODELS / terrain
    for name in ("policy.zip", "config.yaml", "metrics.json", "open_loop_metrics.json",
                 "standing_metrics.json", "open_loop_standing_metrics.json",
                 "learning_curve.png", "policy.onnx", "evaluations.csv"):
        assert (folder / name).is_file(), name
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    assert cfg["terrain"] == terrain and cfg["algo"] == "sac" and cfg["controller"] == "cpg"
    # Trained under the robot's sensing with the shipped reward (configs/shipped.yaml).
    env = cfg["resolved_env"]
    assert env["randomization"]["enabled"] is True
    if terrain in KEPT_PREVIOUS:  # the previous round's setup (heading_free, lambda_v 50)
        assert env["sensors"] == {**env["sensors"], "bus": "lx115200", "preset": "train",
                                  "lin_vel_source": "estimated", "attitude_obs": "heading_free"}
        assert env["reward"]["lambda_v"] == 50.0 and cfg["steps"] == 60000
    else:
        name = TRAINING_CONFIG.get(terrain, "shipped.yaml")
        shipped = yaml.safe_load((MODELS.parent / "configs" / name).read_text())
        assert env["sensors"] == {**env["sensors"], **shipped["env"]["sensors"]}
        assert env["reward"] == {**env["reward"], **shipped["env"]["reward"]}
        assert env["standing_start_prob"] == shipped["env"]["standing_start_prob"]
        assert env["cpg"]["mapping"] == {**env["cpg"]["mapping"],
                                         **(shipped["env"].get("cpg") or {}).get("mapping", {})}
        assert cfg["steps"] == shipped["steps"]
        # the gait rate it trained on (the nominal 60 cycles/min where the config sets none)
        assert env["cpg"].get("rate_cpm", 60.0) == \
            (shipped["env"].get("cpg") or {}).get("rate_cpm", 60.0)
        # a fine-tuned policy pins the policy it started from
        assert bool(cfg.get("init_from_sha256")) == (name != "shipped.yaml")
    # Trained without the action filter and shipped with it (scripts/set_action_filter.py),
    # or trained with it: the model's env, every metric file and the ONNX contract carry the
    # shipped value.
    ship = cfg.get("shipping") or {}
    trained = TRAINED_FILTER_ALPHA.get(terrain, 1.0)
    if trained != SHIPPED_FILTER_ALPHA:
        assert ship["trained_filter_alpha"] == trained
        assert ship["filter_alpha"] == SHIPPED_FILTER_ALPHA
    else:
        assert "trained_filter_alpha" not in ship
    assert env["action_mapping"]["filter_alpha"] == SHIPPED_FILTER_ALPHA
    # The heading hold on every model, set after training or run in the training loop (one
    # action mapping for a switched set): the model's env, the metric files and the ONNX
    # contract carry it.
    assert ship["heading_gain"] == env["action_mapping"]["heading_gain"] == SHIPPED_HEADING_GAIN
    from hexpipe.runtime.policy import OnnxPolicy

    spec = OnnxPolicy(folder / "policy.onnx").metadata["hexpipe.policy_spec"]
    assert spec["action_mapping"]["filter_alpha"] == SHIPPED_FILTER_ALPHA
    assert spec["action_mapping"]["heading_gain"] == SHIPPED_HEADING_GAIN
    walk, ol = _load(terrain)
    stand, ol_stand = _load(terrain, "standing_")
    for m, start in ((walk, "walking"), (ol, "walking"), (stand, "standing"),
                     (ol_stand, "standing")):
        # 10 held-out seeds, nominal physics, the robot's sensing, the policy's reward weights
        assert m["episodes"] == 10 and m["terrain"] == terrain and m["start"] == start
        assert m["sensing"] == "robot"
        assert m["duration_s"] == pytest.approx(20.0, abs=0.021)  # 1000 policy steps
        assert m["config"]["sensors"] == {**m["config"]["sensors"], "preset": "robot",
                                          "bus": "lx115200", "lin_vel_source": "estimated"}
        # the policy's reward weights (keys added since it trained at their defaults, 0)
        assert m["config"]["reward"] == {"speed_window_s": 0.0, "lambda_action_rate": 0.0,
                                         "speed_scale_mps": 1.0, "lambda_body_rate": 0.0,
                                         **env["reward"]}
        assert m["config"]["randomization"]["enabled"] is False
        assert m["config"]["action_mapping"]["filter_alpha"] == SHIPPED_FILTER_ALPHA
        # (the open-loop files carry the model's env; the hold acts on a policy only)
        assert m["config"]["action_mapping"]["heading_gain"] == SHIPPED_HEADING_GAIN
        assert [e["terrain_seed"] for e in m["per_episode"]] == \
            [e["terrain_seed"] for e in walk["per_episode"]]
    # The standing start on 60 terrain seeds, the 10 above first: the same episodes to the
    # last digit there (episode k runs seed k on terrain 900000 + k), 50 more after them.
    st60 = json.loads((folder / "standing60_metrics.json").read_text())
    assert st60["episodes"] == 60 and st60["start"] == "standing" and st60["seed"] == 0
    def env_of(m):  # keys newer than the file at their defaults (start_gate_radius 0)
        mapping = {k: v for k, v in m["config"]["action_mapping"].items()
                   if not (k == "start_gate_radius" and v == 0.0)}
        return {**m["config"], "action_mapping": mapping}

    assert st60["sensing"] == "robot" and env_of(st60) == env_of(stand)
    assert st60["policy_sha256"] == stand["policy_sha256"]
    assert st60["per_episode"][:10] == stand["per_episode"]
    assert [e["terrain_seed"] for e in st60["per_episode"]] == list(range(900000, 900060))
    # The same protocol on 10 more terrain seeds, none of which chose the checkpoint (the
    # training's periodic evaluation ran on eval_seed_base + k): a fully held-out score.
    fresh, ol_fresh = _load(terrain, "fresh_")
    chosen = set(range(cfg["eval_seed_base"], cfg["eval_seed_base"] + cfg["eval_episodes"]))
    seeds = [e["terrain_seed"] for e in fresh["per_episode"]]
    assert [e["terrain_seed"] for e in ol_fresh["per_episode"]] == seeds
    assert len(seeds) == 10 and not chosen & set(seeds)
    for m in (fresh, ol_fresh):
        assert m["sensing"] == "robot" and m["start"] == "walking" and m["episodes"] == 10
        assert m["config"]["reward"] == walk["config"]["reward"]
        assert m["config"]["sensors"] == walk["config"]["sensors"]
        assert m["selection_overlap_terrain_seeds"] == []
    assert fresh["policy_sha256"] == walk["policy_sha256"]


@pytest.mark.parametrize("terrain", TERRAINS)
def test_open_loop_rows_run_the_nominal_gait(terrain):
    """Issue 11's baseline is the paper's open-loop CPG: the gait at its nominal rate, whatever
    rate the policy trained on (scripts/open_loop_config.py). A model on another rate also
    carries its own CPG's open loop, open_loop_own_rate_metrics.json, and open_loop.yaml."""
    from hexpipe.analysis.rate_search import env_rate_cpm, gait_nominal_rate_cpm

    folder = MODELS / terrain
    env = yaml.safe_load((folder / "config.yaml").read_text())["resolved_env"]
    nominal = gait_nominal_rate_cpm(env)
    assert nominal == 60.0
    own = env_rate_cpm(env)
    for prefix in ("", "standing_", "fresh_"):
        m = json.loads((folder / f"open_loop_{prefix}metrics.json").read_text())
        assert m["open_loop"] and m["config"]["cpg"].get("rate_cpm", nominal) == nominal, prefix
        # the model's sensing and reward weights
        pol = json.loads((folder / f"{prefix}metrics.json").read_text())
        assert m["config"]["sensors"] == pol["config"]["sensors"], prefix
        assert m["config"]["reward"] == pol["config"]["reward"], prefix
    own_file = folder / "open_loop_own_rate_metrics.json"
    assert own_file.is_file() == (folder / "open_loop.yaml").is_file() == (own != nominal)
    if own != nominal:
        m = json.loads(own_file.read_text())
        walk = json.loads((folder / "metrics.json").read_text())
        assert m["open_loop"] and m["config"]["cpg"]["rate_cpm"] == own
        assert [e["terrain_seed"] for e in m["per_episode"]] == \
            [e["terrain_seed"] for e in walk["per_episode"]]
        ol_cfg = yaml.safe_load((folder / "open_loop.yaml").read_text())
        assert ol_cfg["open_loop"] == {"nominal_rate_cpm": nominal, "model_rate_cpm": own,
                                       "by": "scripts/open_loop_config.py"}
        assert {**ol_cfg["resolved_env"], "cpg": {**ol_cfg["resolved_env"]["cpg"],
                                                  "rate_cpm": own}} == env


@pytest.mark.parametrize("terrain", TERRAINS)
def test_shipped_model_acceptance(terrain):
    pol, _ = _load(terrain)
    # What every shipped policy meets.
    assert pol["falls"] == 0
    assert abs(pol["mean_forward_speed"] - 0.1) <= 0.03
    # The targets: exactly the known misses (a policy that improves or regresses
    # must update KNOWN_MISSES, models/README.md and docs/method.md together).
    assert missed_targets(terrain) == KNOWN_MISSES[terrain]


@pytest.mark.parametrize("terrain", TERRAINS)
def test_tuned_cpg_baseline_beside_each_model(terrain):
    """The baseline "tuned CPG + hold, nothing learned" (scripts/ship_tuned_cpg.sh): the model's
    own env but the gait rate, the rate found on seeds that are not the rows', evaluated like
    the rows."""
    folder = MODELS / terrain
    model_env = yaml.safe_load((folder / "config.yaml").read_text())["resolved_env"]
    tuned = yaml.safe_load((folder / "tuned_cpg.yaml").read_text())
    search = tuned["tuned_cpg"]
    rate = search["rate_cpm"]
    env = tuned["resolved_env"]
    assert env["cpg"]["rate_cpm"] == rate
    assert {**env, "cpg": {**env["cpg"], "rate_cpm": model_env["cpg"]["rate_cpm"]}} == model_env
    assert search["nominal_rate_cpm"] == model_env["cpg"]["rate_cpm"]
    assert [rate, search["speed_mps"]] in search["tried"]
    assert abs(search["speed_mps"] - search["v_tar_mps"]) == min(
        abs(v - search["v_tar_mps"]) for _, v in search["tried"])
    walk = json.loads((folder / "metrics.json").read_text())
    rows = {e["terrain_seed"] for e in walk["per_episode"]}
    first, last = search["terrain_seeds"]
    assert not rows & set(range(first, last + 1))  # chosen on other ground
    for name, start in (("tuned_cpg_metrics.json", "walking"),
                        ("tuned_cpg_standing_metrics.json", "standing")):
        m = json.loads((folder / name).read_text())
        assert m["open_loop"] and m["hold"] and m["start"] == start, name
        assert m["config"]["cpg"]["rate_cpm"] == rate, name
        # the model's hold and filter (keys newer than the model's metrics at their defaults)
        assert {k: m["config"]["action_mapping"][k] for k in walk["config"]["action_mapping"]} \
            == walk["config"]["action_mapping"], name
        assert m["config"]["action_mapping"].get("start_gate_radius", 0.0) == \
            model_env["action_mapping"].get("start_gate_radius", 0.0), name
        assert m["config"]["sensors"] == walk["config"]["sensors"], name
        assert m["config"]["reward"] == walk["config"]["reward"], name
        assert {e["terrain_seed"] for e in m["per_episode"]} == rows, name
    # its 60-seed standing start: the 10 above first, to the last digit
    st60 = json.loads((folder / "tuned_cpg_standing60_metrics.json").read_text())
    stand = json.loads((folder / "tuned_cpg_standing_metrics.json").read_text())
    assert st60["open_loop"] and st60["hold"] and st60["start"] == "standing"
    assert st60["config"] == stand["config"] and st60["sensing"] == "robot"
    assert st60["per_episode"][:10] == stand["per_episode"]
    assert [e["terrain_seed"] for e in st60["per_episode"]] == list(range(900000, 900060))
    # the same controller as a policy file for the robot (hexpipe export --open-loop)
    from hexpipe.hashing import sha256_file
    from hexpipe.runtime.policy import OnnxPolicy

    onnx = OnnxPolicy(folder / "tuned_cpg.onnx")
    assert onnx.metadata["hexpipe.source_sha256"] == sha256_file(folder / "tuned_cpg.yaml")
    assert onnx.spec.nominal_rate_cpm == rate
    assert onnx.spec.action_mapping.heading_gain == env["action_mapping"]["heading_gain"]


@pytest.mark.slow
@pytest.mark.parametrize("terrain", TERRAINS)
def test_shipped_metrics_reproduce_from_the_committed_policy(terrain, tmp_path):
    from hexpipe.platform_info import platform_info, same_platform
    from hexpipe.stages import eval as stage

    recorded = json.loads((MODELS / terrain / "metrics.json").read_text()).get("platform")
    if not same_platform(recorded):
        # A policy's forward pass picks its kernels by CPU (hexpipe/platform_info.py): exact
        # reproduction is a claim about the platform the metrics were computed on.
        pytest.skip(f"committed metrics come from {recorded and recorded['cpu']} "
                    f"{recorded and recorded['packages']}; this is {platform_info()['cpu']} "
                    f"{platform_info()['packages']}")

    for name, keys in (("metrics.json", ("mean_episode_reward", "mean_forward_speed",
                                          "max_lateral_deviation_m", *STABILITY)),
                       ("fresh_metrics.json", ("mean_episode_reward", "mean_forward_speed",
                                                "max_lateral_deviation_m", *STABILITY)),
                       ("standing_metrics.json", ("time_to_target_speed_s",
                                                  "time_to_reach_target_speed_s",
                                                  "mean_forward_speed"))):
        committed = json.loads((MODELS / terrain / name).read_text())
        fresh = stage.run(terrain, MODELS / terrain, False, episodes=committed["episodes"],
                          seed=committed["seed"], out=tmp_path / name, progress=False,
                          sensors=committed["config"]["sensors"]["preset"],
                          sensing=committed["sensing"], start=committed["start"])
        for key in keys:
            if committed[key] is None:  # never settled: the fresh run must not either
                assert fresh[key] is None, (name, key, fresh[key])
                continue
            assert fresh[key] == pytest.approx(committed[key], rel=1e-6, abs=1e-9), (name, key)


@pytest.mark.slow
@pytest.mark.parametrize("terrain", TERRAINS)
def test_tuned_cpg_metrics_reproduce_from_tuned_cpg_yaml(terrain, tmp_path):
    """`hexpipe eval --open-loop --hold --config models/<terrain>/tuned_cpg.yaml` gives the
    committed baseline column (nothing learned: numpy CPG and MuJoCo only)."""
    from hexpipe.platform_info import same_platform
    from hexpipe.stages import eval as stage

    committed = json.loads((MODELS / terrain / "tuned_cpg_metrics.json").read_text())
    if not same_platform(committed.get("platform")):
        pytest.skip("committed baseline metrics come from another platform")
    fresh = stage.run(terrain, None, True, episodes=committed["episodes"],
                      seed=committed["seed"], out=tmp_path, progress=False, sensing="robot",
                      config=MODELS / terrain / "tuned_cpg.yaml", hold=True)
    for key in ("mean_episode_reward", "mean_forward_speed", "max_lateral_deviation_m",
                *STABILITY):
        assert fresh[key] == pytest.approx(committed[key], rel=1e-6, abs=1e-9), key


def test_models_readme_is_generated_from_the_models_files(monkeypatch, tmp_path):
    """models/README.md is scripts/models_readme.py's output from the committed files: a metric
    file changed without regenerating the page (or the other way round) fails here."""
    import importlib.util

    root = MODELS.parent
    spec = importlib.util.spec_from_file_location("models_readme",
                                                  root / "scripts" / "models_readme.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.chdir(root)
    # no run summaries: what a clean clone (CI) has
    assert module.render(tmp_path / "no-runs") == (MODELS / "README.md").read_text()
