"""scripts/stall_study.py: stall events from the torso's trailing speed, what touches during a
stall, and the watcher on a real MuJoCo episode (docs/method.md "Stalls")."""

import numpy as np
from script_module import load_script

DT = 0.02


def test_a_long_stop_is_one_stall_and_a_short_one_is_none():
    script = load_script("stall_study")
    t = np.arange(0, 15, DT)
    v = np.where((t >= 5) & (t < 10), 0.0, 0.1)
    v[(t >= 12) & (t < 12.5)] = 0.0  # too short for the 1.5 s window to fall below 0.03
    x = np.cumsum(v) * DT
    events = script.stall_events(x, DT, stall_mps=0.03, min_stall_s=1.0)
    assert len(events) == 1
    start, end = (k * DT for k in events[0])
    # the 1.5 s trailing mean drops below 0.03 m/s 1.05 s into the stop, rises 0.45 s after it
    assert abs(start - 6.05) < 0.05 and abs(end - 10.45) < 0.05
    assert script.stall_events(np.arange(len(t)) * 0.1 * DT, DT) == []  # walking: none


def _watcher_arrays(script, normal, n=100):
    w = script.Watcher()
    w.x = list(np.zeros(n))
    w.xy, w.yaw = list(np.zeros((n, 2))), [0.0] * n
    w.v_true, w.v_est, w.z = [0.0] * n, [0.12] * n, [0.11] * n
    swing = np.zeros((n, 6), bool)
    swing[:, 1] = True  # RF swings throughout
    touch = np.full((n, 6, 3), np.nan)
    touch[:, 1] = normal
    w.swing, w.touch = list(swing), list(touch)
    return w


def test_a_swing_foot_on_a_horizontal_normal_is_a_rock_face_and_a_vertical_one_is_not():
    script = load_script("stall_study")
    face = script.describe(_watcher_arrays(script, [0.64, 0.53, 0.56]), 0, 100, DT)
    assert face["worst_leg"] == "RF" and face["swing_contact_share"]["RF"] == 1.0
    assert face["kind"] == "stuck: a foot against a rock face"
    assert face["estimate_mps"] == 0.12 and face["true_mps"] == 0.0
    top = script.describe(_watcher_arrays(script, [0.05, 0.1, 0.99]), 0, 100, DT)
    assert top["kind"].startswith("stuck: feet slipping")
    turned = _watcher_arrays(script, [0.64, 0.53, 0.56])
    turned.xy = list(np.c_[np.zeros(100), np.arange(100) * 0.1 * DT])  # walks along y
    assert script.describe(turned, 0, 100, DT)["kind"].startswith("turned away")


def test_the_watcher_follows_a_real_episode():
    from hexpipe.sim.env import HexapodCPGEnv
    from hexpipe.stages.eval_env import eval_env_config

    script = load_script("stall_study")
    cfg = eval_env_config({}, "flat", 2.0,
                          {"preset": "robot", "bus": "lx115200", "lin_vel_source": "estimated"})
    env = HexapodCPGEnv(config=cfg)
    env.reset(seed=0)
    w = script.Watcher(burst_at_tick=20, burst_ticks=30, lift=1.5)
    w.begin(env, "flat")
    lift0 = env.cpg.mapping.knee_lift_rad
    lifts = []
    for _ in range(env.max_steps):
        env.step(np.zeros(2, dtype=np.float32))
        w.step(env)
        lifts.append(env.cpg.active_mapping.knee_lift_rad)
    env.close()
    assert len(w.x) == len(w.v_est) == len(w.touch) == env.max_steps
    assert w.x[-1] - w.x[0] > 0.1  # the open-loop CPG walks
    stance_touching = [~np.isnan(tc[~sw][:, 0]) for tc, sw in zip(w.touch, w.swing)]
    assert np.mean(np.concatenate(stance_touching)) > 0.5  # stance feet touch the floor
    # the burst: from the 20th step on, for 30 steps
    assert lifts[18] == lift0 and lifts[19] == lifts[48] == 1.5 * lift0 and lifts[49] == lift0
