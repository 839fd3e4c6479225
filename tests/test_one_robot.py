"""One simulated robot: the env and `ControlLoop` + `SimBackend` see the same observations, and
the simulated servo bus reads the joints the bus model (and the hiwonder backend) reads."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hexpipe.config import to_dict
from hexpipe.control.action_mapping import ActionMapping
from hexpipe.control.bus_model import HOUSEKEEPING, BusModel
from hexpipe.control.cpg_config import controller_from_config
from hexpipe.control.pipeline import ObservationPipeline
from hexpipe.robot.spec import JETHEXA
from hexpipe.runtime.loop import ControlLoop
from hexpipe.runtime.safety import SafetyConfig, SafetyLayer

STEPS = 200
PARAMS = {"friction": 0.8, "torso_mass_scale": 1.1, "obs_latency_steps": 1,
          "action_latency_steps": 1, "sensor_noise_scale": 1.3,
          "gyro_bias_radps": [0.01, -0.01, 0.005], "push_interval_s": 1.0,
          "push_force_n": 4.0, "push_duration_s": 0.1}
OPEN = SafetyConfig(joint_lower_rad=(-10.0,) * 18, joint_upper_rad=(10.0,) * 18,
                    limit_margin_rad=0.0, max_joint_speed_radps=1e9, max_tilt_deg=180.0,
                    stale_timeout_s=100.0)


def _env_observations(bus: str, lin_vel_source: str, actions: np.ndarray,
                      attitude_obs: str = "quat", filter_alpha: float = 1.0,
                      start: str = "walking", start_gate_radius: float = 0.0):
    from hexpipe.sim.env import HexapodCPGEnv

    env = HexapodCPGEnv(terrain="flat", config={"sensors": {
        "preset": "robot", "bus": bus, "lin_vel_source": lin_vel_source,
        "attitude_obs": attitude_obs}, "action_mapping": {
            "filter_alpha": filter_alpha, "start_gate_radius": start_gate_radius}})
    obs = [env.reset(seed=11, options={"params": PARAMS, "start": start})[0]]
    for a in actions[:STEPS]:
        obs.append(env.step(a)[0])
    seeds = env.robot_seed, env.cpg_seed
    cfg = env.cfg
    env.close()
    return np.array(obs), seeds, cfg


def _loop_observations(cfg, seeds, actions: np.ndarray, start: str = "walking") -> np.ndarray:
    from hexpipe.runtime.sim_backend import SimBackend
    from hexpipe.sim.scene import load_scene

    scene = load_scene("flat", seed=cfg.terrain_seed)
    period = cfg.control.policy_dt_s
    backend = SimBackend(scene.model, seed=seeds[0], sensors=cfg.sensors, params=PARAMS,
                         period_s=period)
    seen: list[np.ndarray] = []

    def policy(obs: np.ndarray) -> np.ndarray:
        seen.append(obs.copy())
        return actions[len(seen) - 1]

    loop = ControlLoop(
        backend, controller_from_config(to_dict(cfg.cpg), cfg.control.cpg_dt_s),
        SafetyLayer(OPEN, JETHEXA.home_joint_rad),
        ObservationPipeline(period, cfg.sensors.lin_vel_source,
                            attitude_tau_s=cfg.sensors.attitude_tau_s,
                            attitude_obs=cfg.sensors.attitude_obs,
                            gyro_bias_samples=cfg.sensors.gyro_bias_samples),
        rate_hz=1.0 / period, nominal_rate_cpm=cfg.cpg.rate_cpm, policy=policy,
        mapping=ActionMapping(**dataclasses.asdict(cfg.action_mapping)),
        duration_s=(STEPS + 0.5) * period, realtime=False,
        rng=np.random.default_rng(seeds[1]), start=start)
    loop.run()
    scene.close()
    return np.array(seen[:STEPS + 1])


@pytest.mark.parametrize("bus,lin_vel_source,attitude_obs,filter_alpha,start", [
    ("lx115200", "estimated", "quat", 1.0, "walking"),
    ("ideal", "estimated", "quat", 1.0, "walking"),
    ("lx115200", "true", "quat", 1.0, "walking"),
    # the stationary gyro readings: drawn by the env and by ControlLoop from the sim backend
    ("lx115200", "estimated", "heading_relative", 1.0, "walking"),
    # the action low-pass (action_mapping.filter_alpha): one filter in both
    ("lx115200", "estimated", "heading_relative", 0.1, "walking"),
    # the standing start (`hexpipe run --start standing`): one CPG at rest in both
    ("lx115200", "estimated", "heading_relative", 0.1, "standing")])
def test_env_and_control_loop_see_the_same_observations(bus, lin_vel_source, attitude_obs,
                                                        filter_alpha, start):
    actions = np.random.default_rng(5).uniform(-1, 1, (STEPS + 5, 2))
    env_obs, seeds, cfg = _env_observations(bus, lin_vel_source, actions, attitude_obs,
                                            filter_alpha, start)
    loop_obs = _loop_observations(cfg, seeds, actions, start)
    assert loop_obs.shape == env_obs.shape == (STEPS + 1, 46)
    assert np.max(np.abs(env_obs.astype(np.float64) - loop_obs)) <= 1e-9
    assert np.ptp(env_obs[:, 10:28], axis=0).max() > 0.1  # it walked: joints moved


def test_env_and_control_loop_run_the_same_start_gate():
    """The standing start's gate (action_mapping.start_gate_radius) sits in the one
    ActionFilter: the env and ControlLoop hold the CPG open loop for the same ticks and hand
    over to the policy on the same one."""
    actions = np.random.default_rng(6).uniform(-1, 1, (STEPS + 5, 2))
    args = ("lx115200", "estimated", actions, "heading_relative", 0.1, "standing")
    env_obs, seeds, cfg = _env_observations(*args, start_gate_radius=0.9)
    assert cfg.action_mapping.start_gate_radius == 0.9
    loop_obs = _loop_observations(cfg, seeds, actions, "standing")
    assert np.max(np.abs(env_obs.astype(np.float64) - loop_obs)) <= 1e-9
    ungated, _, _ = _env_observations(*args)
    assert np.max(np.abs(env_obs - ungated)) > 1e-3  # the gate acted


def test_sim_backend_joint_ages_follow_the_bus_model():
    from hexpipe.control.sensor_model import SensorConfig
    from hexpipe.runtime.sim_backend import SimBackend

    period = 0.02
    backend = SimBackend(None, seed=0, sensors=SensorConfig(preset="robot", bus="lx115200"),
                         period_s=period)
    bus = BusModel("lx115200", period)
    # 18 writes (15.6 ms) leave 4.4 ms: 3.6 reads of 1.22 ms a tick on average.
    assert bus.reads_per_period == pytest.approx((0.02 - 0.015625) / (140 / 115200))
    frame = backend.start()
    np.testing.assert_array_equal(frame.extra["joint_pos_stamps_s"], 0.0)  # start-up read
    expected = np.zeros(18)
    counts = []
    for k in range(60):
        t0 = k * period
        reads = bus.tick()
        counts.append(len(reads))
        for joint, offset in reads:
            assert 0 < offset <= period
            if joint != HOUSEKEEPING:
                expected[joint] = t0 + offset
        backend.command(JETHEXA.home_joint_rad, period)
        backend.advance(period)
        frame = backend.read()
        np.testing.assert_allclose(frame.extra["joint_pos_stamps_s"], expected, atol=1e-12)
    assert set(counts) == {3, 4}
    ages = frame.stamp_s - frame.extra["joint_pos_stamps_s"]
    assert 0.08 < ages.max() <= bus.expected_joint_age_s() == pytest.approx(0.12)
    # The simulated reading is the joint's position at its reply's time (to a physics step).
    assert np.all(ages > 0)


def test_ideal_bus_reads_every_joint_every_tick():
    from hexpipe.control.sensor_model import SensorConfig
    from hexpipe.runtime.sim_backend import SimBackend

    backend = SimBackend(None, sensors=SensorConfig(bus="ideal"))
    backend.start()
    backend.command(JETHEXA.home_joint_rad, 0.02)
    backend.advance(0.02)
    frame = backend.read()
    np.testing.assert_allclose(frame.extra["joint_pos_stamps_s"], frame.stamp_s)


@pytest.mark.parametrize("threaded", [False, True])
def test_hiwonder_backend_on_the_emulated_bus_reads_what_the_bus_model_schedules(threaded):
    """Same joints in the same order, housekeeping slots included. The synchronous backend
    makes 4 reads a tick; the threaded bus worker as many as the bus allows."""
    import time

    from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
    from hexpipe.runtime.hiwonder.backend import open_hiwonder

    with ServoBusEmulator(n=18) as emu:
        backend = open_hiwonder(emu.port, None, None, timeout_s=0.05, threaded=threaded,
                                reads_per_tick=4)
        backend.readback.read_log.clear()
        backend.start()  # start-up reads every servo once (read_all, not in the log)
        for _ in range(40 if threaded else 20):  # > 50 position reads: housekeeping too
            backend.command(JETHEXA.home_joint_rad, 0.02)
            backend.read()
            time.sleep(0.02 if threaded else 0.0)
        model = backend.bus_model(0.02)
        backend.close()
    seen = list(backend.readback.read_log)
    expected: list[int] = []
    while len(expected) < len(seen):
        expected += [j for j, _ in model.tick() if j != HOUSEKEEPING]
    assert len(seen) >= 55
    assert seen == expected[:len(seen)]


# ---- the pieces -------------------------------------------------------------------------------

def _frame(t, q, stamps, accel=(0.0, 0.0, 9.81)):
    from hexpipe.control.frame import SensorFrame

    return SensorFrame(stamp_s=t, joint_pos_rad=np.asarray(q, float), joint_pos_stamp_s=min(stamps),
                       gyro_body_radps=np.zeros(3), accel_body_mps2=np.asarray(accel, float),
                       imu_stamp_s=t, extra={"joint_pos_stamps_s": np.asarray(stamps, float)})


def test_pipeline_differentiates_each_joint_over_its_own_readings():
    pipe = ObservationPipeline(0.02, "estimated")
    q0 = np.zeros(18)
    pipe.update(_frame(0.0, q0, np.zeros(18)), None)
    q1, s1 = q0.copy(), np.zeros(18)
    q1[[0, 1, 2]] = [0.01, 0.02, 0.03]
    s1[[0, 1, 2]] = [0.015, 0.016, 0.018]  # three joints read again, each at its own time
    obs = pipe.update(_frame(0.02, q1, s1), None)
    np.testing.assert_allclose(obs[28:31], [0.01 / 0.015, 0.02 / 0.016, 0.03 / 0.018], rtol=1e-6)
    np.testing.assert_array_equal(obs[31:46], 0.0)
    q2, s2 = q1.copy(), s1.copy()
    q2[3], s2[3] = -0.05, 0.035  # joint 3 moves; joints 0-2 keep their last velocity
    obs = pipe.update(_frame(0.04, q2, s2), None)
    assert obs[31] == pytest.approx(-0.05 / 0.035, rel=1e-6)
    assert obs[28] == pytest.approx(0.01 / 0.015, rel=1e-6)


def test_pipeline_levels_from_the_accelerometer():
    import math

    pipe = ObservationPipeline(0.02, "estimated")
    tilt = math.radians(10)
    obs = pipe.update(_frame(0.0, np.zeros(18), np.zeros(18),
                             accel=(0.0, 9.81 * math.sin(tilt), 9.81 * math.cos(tilt))), None)
    assert 2 * math.acos(obs[0]) == pytest.approx(tilt, abs=1e-5)


def test_sensor_presets_follow_the_robot_driver():
    import inspect

    from hexpipe.control.sensor_model import PRESETS
    from hexpipe.runtime.hiwonder.mpu6050 import MPU6050

    dlpf = inspect.signature(MPU6050).parameters["dlpf_cfg"].default
    for preset in PRESETS.values():
        assert preset.dlpf_cfg == dlpf
        assert preset.accel_bias_mps2 > 0 and preset.gyro_bias_radps > 0
    robot, train = PRESETS["robot"], PRESETS["train"]
    assert train.gyro_noise_radps >= robot.gyro_noise_radps
    assert train.accel_noise_mps2 >= robot.accel_noise_mps2


def test_batched_dlpf_equals_the_recursive_filter():
    from hexpipe.runtime.sim_backend import SimBackend

    robot = SimBackend(None).robot
    buf = robot._imu_buffer(10)
    rng = np.random.default_rng(0)
    x, y0 = rng.normal(size=(10, 6)), rng.normal(size=6)
    decay, weights = robot._dlpf_weights[10]
    y = y0.copy()
    for row in x:
        y = y + robot._dlpf_alpha * (row - y)
    np.testing.assert_allclose(decay * y0 + (weights * x).sum(axis=0), y, atol=1e-12)
    assert buf.shape == (10, 6)


def test_policy_spec_round_trips_and_refuses_a_newer_one():
    from hexpipe.control.policy_spec import SPEC_KEY, PolicySpec
    from hexpipe.errors import HexpipeError

    spec, notes = PolicySpec.from_env({"sensors": {"lin_vel_source": "estimated"}})
    assert "env.control missing" in " ".join(notes)
    assert PolicySpec.from_metadata(spec.to_metadata()) == spec
    newer = {**spec.to_dict(), "version": 99}
    with pytest.raises(HexpipeError, match="newer"):
        PolicySpec.from_metadata({SPEC_KEY: newer})
    with pytest.raises(HexpipeError, match="lin_vel_source"):
        PolicySpec.from_env({"sensors": {"lin_vel_source": "estimate"}})


def test_action_filter_is_a_first_order_low_pass_and_alpha_one_is_identity():
    from hexpipe.control.action_mapping import ActionFilter

    raw = np.array([0.3, -2.0])
    assert ActionFilter(1.0)(raw) is raw  # unfiltered policies: the same numbers, not a copy
    f = ActionFilter(0.25)
    ys = [f(np.array([1.0, -1.0])) for _ in range(3)]
    np.testing.assert_allclose(ys[0], [0.25, -0.25])
    np.testing.assert_allclose(ys[2], [1 - 0.75**3, -(1 - 0.75**3)])
    np.testing.assert_allclose(f(np.array([5.0, 0.0]))[0], ys[2][0] + 0.25 * (1 - ys[2][0]))
    f.reset()
    np.testing.assert_array_equal(f.value, [0.0, 0.0])
    with pytest.raises(ValueError, match="filter_alpha"):
        ActionFilter(0.0)


def test_with_filter_alpha_sets_the_trained_models_env_and_leaves_the_rest():
    """The one way scripts set the filter on a trained policy's config (set_action_filter,
    bench_train --ship-filter-alpha, action_filter_study): the env every consumer reads, the
    env it came from untouched, the range checked."""
    from hexpipe.control.action_mapping import with_filter_alpha
    from hexpipe.sim.env import resolve_config

    config = {"terrain": "rocky", "resolved_env": {"action_mapping": {"rate_span": 0.4},
                                                   "episode_s": 7.0}}
    got = with_filter_alpha(config, 0.2)
    assert got["resolved_env"]["action_mapping"] == {"rate_span": 0.4, "filter_alpha": 0.2}
    assert config["resolved_env"]["action_mapping"] == {"rate_span": 0.4}
    assert resolve_config(got["resolved_env"]).action_mapping.filter_alpha == 0.2
    assert with_filter_alpha({"env": {}}, 0.5, section="env")["env"]["action_mapping"] == {
        "filter_alpha": 0.5}
    with pytest.raises(ValueError, match="filter_alpha"):
        with_filter_alpha(config, 1.5)
