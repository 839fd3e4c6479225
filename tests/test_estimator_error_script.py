"""scripts/estimator_error.py's stance-foot slide: MuJoCo's foot velocity of the stance feet on
the ground (docs/method.md "Body-velocity estimator")."""

import numpy as np
from script_module import load_script

from hexpipe.control.estimator import quat_to_matrix


def _env(episode_s: float = 3.0):
    from hexpipe.sim.env import HexapodCPGEnv
    from hexpipe.stages.eval_env import eval_env_config

    cfg = eval_env_config({}, "flat", episode_s,
                          {"preset": "robot", "bus": "lx115200", "lin_vel_source": "estimated"})
    return HexapodCPGEnv(config=cfg)


def test_stance_feet_standing_still_do_not_move_and_walking_feet_are_found():
    script = load_script("estimator_error")
    env = _env()
    env.reset(seed=0, options={"start": "standing"})
    zero = np.zeros(2, dtype=np.float32)
    for _ in range(10):  # 0.2 s: the CPG still at rest, all six feet down
        env.step(zero)
    rot = quat_to_matrix(env.truth()["quat_wxyz"])
    still = script.stance_feet_vx_mps(env, rot)
    assert len(still) == int(env._stance_mask().sum()) >= 1
    assert max(abs(v) for v in still) < 0.01

    env.reset(seed=0, options={"start": "walking"})
    err = script.episode_error(env, None, seed=0, terrain_seed=None)
    env.close()
    assert err["n_feet"] > err["n"]  # about three stance feet on the ground per step
    assert np.isfinite(err["stance_foot_vx_mps"]) and abs(err["stance_foot_vx_mps"]) < 0.1
    assert err["true_mps"] > 0.05  # the open-loop CPG walks


def test_foot_height_stance_study_feeds_the_estimator_the_feet_that_are_down():
    """scripts/estimator_stance_study.py: "height" counts every foot on flat ground standing
    still and fewer while walking; "both" never counts a leg the CPG calls swing."""
    import pytest

    study = load_script("estimator_stance_study")
    zero = np.zeros(2, dtype=np.float32)
    env = _env()
    study.use_foot_height_stance(env, "height", 0.012)
    env.reset(seed=0, options={"start": "standing"})
    for _ in range(5):  # the CPG at rest: all six feet on the flat floor
        env.step(zero)
    assert env.pipeline.estimator.legs_used == 6
    env.reset(seed=0, options={"start": "walking"})
    used = []
    for _ in range(50):
        env.step(zero)
        used.append(env.pipeline.estimator.legs_used)
    assert min(used) < 6  # while walking, some feet are lifted
    env.close()

    env = _env()
    study.use_foot_height_stance(env, "both", 0.012)
    env.reset(seed=0, options={"start": "walking"})
    for _ in range(50):
        env.step(zero)
        assert env.pipeline.estimator.legs_used <= int(env._stance_mask().sum())
    env.close()
    with pytest.raises(ValueError, match="stance mode"):
        study.use_foot_height_stance(env, "feet", 0.012)
    with pytest.raises(SystemExit, match="--margins"):
        study._margins("0.01,x")
