"""The shipped-policy targets of issue 11 (the paper's protocols), checked on `hexpipe eval`
metrics: one definition for tests/test_shipped_models.py, benchmarks/bench_train.py and
scripts/algo_study.py.

Inputs are `metrics.json` dicts of `hexpipe eval` on the same held-out seeds, nominal physics and
sensing: the policy from a walking start, the policy from a standing start (`--start standing`)
and the open-loop CPG from a walking start (`--open-loop`).
"""

from __future__ import annotations

STABILITY = ("vertical_accel_std", "roll_angular_accel_std", "pitch_angular_accel_std")
# The paper's max lateral deviation over 2 m of travel [m] (Wang et al. 2025, Figs. 19-21; our
# max_lateral_deviation_m: forward progress within [0, 2 m]) and time to the target speed from
# standstill [s] (Fig. 15; our time_to_target_speed_s under `eval --start standing`).
PAPER_LATERAL_M = {"low-grass": 0.0938, "rocky": 0.2836, "tall-grass": 0.2856}
PAPER_TIME_TO_TARGET_S = {"low-grass": 1.2, "rocky": 1.9, "tall-grass": 2.7}
SPEED_TOLERANCE_MPS = 0.005  # issue 11: mean forward speed within +-0.005 m/s of v_tar


def check_targets(terrain: str, walk: dict, standing: dict, open_loop: dict,
                  v_tar_mps: float = 0.1) -> dict[str, bool]:
    """{target: met} for one terrain (names as listed in docs/method.md and models/README.md)."""
    ttt = standing["time_to_target_speed_s"]
    every = standing.get("time_to_target_speed_s_n", standing["episodes"]) == standing["episodes"]
    walking = check_walking(terrain, walk, open_loop, v_tar_mps)
    return {
        "speed within 0.005 of v_tar": walking["speed within 0.005 of v_tar"],
        "no falls": walking["no falls"] and standing["falls"] == 0,
        **{name: walking[name] for name in ("stability no worse than open-loop",
                                            "lateral below open-loop", "lateral below the paper")},
        "time from standstill within the paper's": every and ttt is not None
        and ttt <= PAPER_TIME_TO_TARGET_S[terrain],
        "reward above open-loop": walking["reward above open-loop"],
    }


def check_walking(terrain: str, walk: dict, open_loop: dict, v_tar_mps: float = 0.1
                  ) -> dict[str, bool]:
    """The targets a walking start alone decides (all but the time from standstill; falls of
    the walking episodes only): e.g. on seeds without a standing-start eval."""
    return {
        "speed within 0.005 of v_tar":
            abs(walk["mean_forward_speed"] - v_tar_mps) <= SPEED_TOLERANCE_MPS,
        "no falls": walk["falls"] == 0,
        "stability no worse than open-loop": all(walk[k] <= open_loop[k] for k in STABILITY),
        "lateral below open-loop":
            walk["max_lateral_deviation_m"] < open_loop["max_lateral_deviation_m"],
        "lateral below the paper": walk["max_lateral_deviation_m"] < PAPER_LATERAL_M[terrain],
        "reward above open-loop": walk["mean_episode_reward"] > open_loop["mean_episode_reward"],
    }


def missed(terrain: str, walk: dict, standing: dict, open_loop: dict) -> set[str]:
    return {name for name, ok in check_targets(terrain, walk, standing, open_loop).items()
            if not ok}


def check_against_baseline(walk: dict, standing: dict, base_walk: dict, base_standing: dict,
                           v_tar_mps: float = 0.1) -> dict[str, bool]:
    """{comparison: the policy is at least as good} against a baseline that learned nothing
    (the tuned CPG + heading hold, scripts/ship_tuned_cpg.sh): what the learned layer adds. Not
    one of issue 11's targets; models/README.md shows it beside them."""
    def settled(m: dict) -> bool:
        return m.get("time_to_target_speed_s_n", m["episodes"]) == m["episodes"] \
            and m["time_to_target_speed_s"] is not None

    base_t = base_standing["time_to_target_speed_s"] if settled(base_standing) else None
    return {
        "speed closer to v_tar": abs(walk["mean_forward_speed"] - v_tar_mps)
        <= abs(base_walk["mean_forward_speed"] - v_tar_mps),
        "stability no worse": all(walk[k] <= base_walk[k] for k in STABILITY),
        "lateral below": walk["max_lateral_deviation_m"] < base_walk["max_lateral_deviation_m"],
        "reward above": walk["mean_episode_reward"] > base_walk["mean_episode_reward"],
        "from standstill no slower": settled(standing) and (
            base_t is None or standing["time_to_target_speed_s"] <= base_t),
    }
