"""Gymnasium envs: the JetHexa walking on a terrain, driven through the CPG or joint by joint.

## HexapodCPG-v0 (the paper's method)
A policy fine-tunes two CPG parameters each policy period; the CPG makes the gait.

Action space `Box(-1, 1, (2,))` (hexpipe.control.action_mapping):

| index | meaning                          | effect                                          |
|-------|----------------------------------|-------------------------------------------------|
| 0     | gait rate                        | N = N0 (1 + rate_span a0), N0 = cpg.rate_cpm    |
| 1     | left/right stride asymmetry      | hip amplitude left 1 - turn_span a1, right 1 + |

## HexapodJoints-v0 (the paper's "traditional SAC" baseline)
Action space `Box(-1, 1, (18,))`: joint targets q = home + joint_action_scale_rad * a, clipped
to the joint ranges, JOINT_NAMES order.

## Observation `Box(-inf, inf, (46,))` (hexpipe.control.observation, the one builder)

| index  | meaning                               | unit  | source in sim                          |
|--------|---------------------------------------|-------|----------------------------------------|
| 0..3   | body quaternion (w, x, y, z)          | -     | attitude filter on the simulated IMU    |
| 4..6   | body-frame linear velocity            | m/s   | velocimeter + noise, or the estimator   |
| 7..9   | body angular velocity                 | rad/s | gyro (DLPF) + noise + per-episode bias  |
| 10..27 | joint angles, JOINT_NAMES order       | rad   | bus readback (0.24 deg) + noise         |
| 28..45 | joint velocities, JOINT_NAMES order   | rad/s | per-joint differences of the readback   |

The robot simulation is `hexpipe.sim.robot.SimRobot` (servo ramp, latencies, pushes, bus
timing, sensors: the same object the `sim` backend of `hexpipe run` drives) and the observation
comes from `hexpipe.control.pipeline.ObservationPipeline` (the same code the robot runs).
Observation and action latencies (integer policy periods) come from the parameter set.

## Reward (hexpipe.sim.rewards; each term in `info["reward_terms"]`)
r = lambda_v r_v - lambda_theta r_theta - fall_penalty * fell - lambda_action_rate |da|^2,
with v the forward speed along the start heading (world x, from the torso displacement over
the last `reward.speed_window_s`, or the policy period when 0).

## Start, termination, truncation
Reset to the `home` keyframe (feet on the terrain's flat spawn pad) and a CPG already on its
limit cycle ("walking"), or (CPG env, reset option `start="standing"` or a share
`standing_start_prob` of episodes) a CPG at rest (`CPGController.start_at_rest`: radius
STANDING_RADIUS_FRAC R, the same as `hexpipe run --start standing`), growing onto its cycle, so
the robot starts standing still. Terminated on a fall: body tilt (angle of
the body z axis from vertical) above `termination.max_tilt_rad` (0.8 rad) or the torso box
touching the ground. Truncated at `episode_s` (20 s).

## Arguments
`terrain` (name or scene.xml path), `config` (EnvConfig or dict, see env_config.py; its
`sensors` section picks the sensor preset `robot | train`, the servo bus `lx115200 | ideal`
and `lin_vel_source: true | estimated`), and
shortcuts `v_tar`, `episode_s`, `randomization` (bool or dict), `reward` (dict of weights),
`control` (dict of periods), `render_mode` ("rgb_array").
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np

from hexpipe.config import from_dict, merge, to_dict
from hexpipe.control.action_mapping import ActionMapping
from hexpipe.control.cpg_config import controller_from_config
from hexpipe.control.observation import OBS_SIZE
from hexpipe.control.pipeline import ObservationPipeline
from hexpipe.cpg.controller import START_MODES
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import SENSOR_ACC, SENSOR_GYRO
from hexpipe.sim.env_config import EnvConfig, upgrade_env_dict
from hexpipe.sim.params import as_params
from hexpipe.sim.randomization import sample_params
from hexpipe.sim.rewards import SpeedWindow, reward_terms
from hexpipe.sim.robot import SimRobot
from hexpipe.sim.scene import load_scene

GRAVITY_WORLD = np.array([0.0, 0.0, -9.81])


def resolve_config(config: EnvConfig | dict | None = None, **overrides) -> EnvConfig:
    """EnvConfig from a dataclass/dict plus keyword shortcuts (None values ignored)."""
    base = to_dict(config) if config is not None else {}
    shortcut = {}
    for key, value in overrides.items():
        if value is None:
            continue
        if key == "v_tar":
            shortcut["v_tar_mps"] = value
        elif key == "randomization" and isinstance(value, bool):
            shortcut["randomization"] = {"enabled": value}
        else:
            shortcut[key] = value
    return from_dict(EnvConfig, upgrade_env_dict(merge(base, shortcut)), "env config")


class HexapodEnv(gym.Env):
    """Shared machinery of both envs; subclasses turn an action into joint targets."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    action_size = 2

    def __init__(self, terrain: str | None = None, config: EnvConfig | dict | None = None,
                 render_mode: str | None = None, v_tar: float | None = None,
                 episode_s: float | None = None, randomization: bool | dict | None = None,
                 reward: dict | None = None, control: dict | None = None) -> None:
        self.cfg = resolve_config(config, terrain=terrain, v_tar=v_tar, episode_s=episode_s,
                                  randomization=randomization, reward=reward, control=control)
        if render_mode not in (None, "rgb_array"):
            raise HexpipeError(f"render_mode {render_mode!r} is not supported; use 'rgb_array'")
        self.render_mode = render_mode
        c = self.cfg.control
        self.n_substeps = int(round(c.policy_dt_s / c.sim_dt_s))
        if self.n_substeps < 1 or abs(self.n_substeps * c.sim_dt_s - c.policy_dt_s) > 1e-9:
            raise HexpipeError("control.policy_dt_s must be a whole multiple of sim_dt_s")
        self.scene = load_scene(self.cfg.terrain, seed=self.cfg.terrain_seed,
                                difficulty=self.cfg.difficulty)
        self._renderer = None
        self.dt = c.policy_dt_s
        self.max_steps = int(round(self.cfg.episode_s / self.dt))
        self.robot = SimRobot(self.scene.model, sensors=self.cfg.sensors, policy_dt_s=self.dt,
                              sim_dt_s=c.sim_dt_s)
        self.pipeline = ObservationPipeline(self.dt, self.cfg.sensors.lin_vel_source,
                                            self.cfg.estimator,
                                            attitude_tau_s=self.cfg.sensors.attitude_tau_s,
                                            attitude_obs=self.cfg.sensors.attitude_obs,
                                            gyro_bias_samples=self.cfg.sensors.gyro_bias_samples)
        self._bind_model()
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.action_size,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
        self.params = self.robot.params
        self.robot_seed = self.cpg_seed = 0
        self.start = "walking"
        r = self.cfg.reward
        self._speed = SpeedWindow(max(1, int(round(r.speed_window_s / self.dt))), self.dt)
        self._prev_action = np.zeros(self.action_size)

    # ---- helpers -------------------------------------------------------------------------
    def _bind_model(self) -> None:
        """(Re)bind everything that depends on the compiled model (after a terrain rebuild)."""
        if self.robot.model is not self.scene.model:
            self.robot.bind(self.scene.model)
        self.model, self.data = self.robot.model, self.robot.data
        self._nominal = self.robot.nominal
        self._home_key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self._torso = self.robot.torso
        self._torso_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "torso_geom")
        self._s_gyro = self.robot._s_imu.start
        self._s_acc = self.model.sensor_adr[self.model.sensor(SENSOR_ACC).id]
        assert self.model.sensor_adr[self.model.sensor(SENSOR_GYRO).id] == self._s_gyro
        self.home = self.model.key_ctrl[self._home_key].copy()
        self.ctrl_range = self.model.actuator_ctrlrange.copy()
        self._min_up_z = float(np.cos(self.cfg.termination.max_tilt_rad))
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def _targets(self) -> np.ndarray:
        return self.robot.targets

    def _joint_targets(self, action: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _reset_controller(self, rng: np.random.Generator) -> None:
        """Subclass hook at reset (the CPG env resets its CPG here)."""

    # ---- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        params = sample_params(self.cfg.randomization, rng)
        if options and options.get("params") is not None:  # an explicit physical parameter set
            params = as_params(options["params"], "reset options params")
        terrain_seed = params.terrain_seed if self.cfg.vary_terrain_seed else None
        if options and options.get("terrain_seed") is not None:  # e.g. held-out eval seeds
            terrain_seed = int(options["terrain_seed"])
        if terrain_seed is not None and self.scene.regenerate(terrain_seed):
            self._bind_model()
        # The robot's and the CPG's randomness: their own streams, seeded from the episode's
        # (`ControlLoop` + `SimBackend` given these seeds reproduce the episode exactly).
        self.robot_seed, self.cpg_seed = (int(x) for x in rng.integers(0, 2**63, size=2))
        start = (options or {}).get("start")
        if start is None:  # draw only when asked to: older configs keep their random streams
            start = ("standing" if self.cfg.standing_start_prob > 0
                     and rng.random() < self.cfg.standing_start_prob else "walking")
        if start not in START_MODES:
            raise HexpipeError(f"reset option start = {start!r}; use one of "
                               f"{', '.join(START_MODES)}")
        self.start = start
        frame = self.robot.reset(params, np.random.default_rng(self.robot_seed))
        self.params = params
        self._reset_controller(np.random.default_rng(self.cpg_seed))
        self.steps = 0
        self._speed.reset(float(self.data.qpos[0]))
        self._prev_action = np.zeros(self.action_size)  # the open-loop CPG's command
        self.pipeline.reset()
        if self.pipeline.needs_gyro_bias:  # the robot stands before it walks (ControlLoop too)
            self.pipeline.set_gyro_bias(self.robot.stationary_gyro(self.pipeline.gyro_bias_samples))
        obs = self.pipeline.update(frame, self._stance_mask())
        return obs, {"randomization": params.to_dict(), **self._terrain_info()}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(self.action_size)
        if not np.isfinite(action).all():
            raise HexpipeError("action contains NaN or inf")
        action = np.minimum(np.maximum(action, -1.0), 1.0)
        robot, data = self.robot, self.data
        robot.command(self._joint_targets(action), self.dt)
        x_before = float(data.qpos[0])
        robot.advance(self.dt)
        self.steps += 1
        x_now = float(data.qpos[0])
        forward_speed = (x_now - x_before) / self.dt
        reward_speed = self._speed.push(x_now)
        fell = self._fell()
        change = action - self._prev_action
        self._prev_action = action
        rates = data.qvel[3:5]  # the free joint's angular velocity, body frame: roll, pitch
        terms = reward_terms(reward_speed, self.cfg.v_tar_mps, data.qpos[3:7], fell,
                             self.cfg.reward, float(change @ change), float(rates @ rates))
        reward = sum(terms.values())  # a term whose weight is 0 adds 0.0: the same floats
        obs = self.pipeline.update(robot.read(), self._stance_mask())
        truncated = self.steps >= self.max_steps
        info = {"reward_terms": terms, "forward_speed": float(forward_speed),
                "x": float(data.qpos[0]), "y": float(data.qpos[1]), "fell": fell,
                **self._terrain_info()}
        return obs, float(reward), fell, bool(truncated and not fell), info

    def _terrain_info(self) -> dict:
        """Ground truth for terrain classifiers: `terrain_label` (the course segment under the
        torso, or the single terrain's name) and `segment` (course index; None off a course)."""
        return {"terrain_label": self.robot.terrain_label(), "segment": self.robot.segment()}

    # ---- physics-side details ------------------------------------------------------------
    def _fell(self) -> bool:
        x, y = self.data.qpos[4:6].tolist()
        up_z = 1.0 - 2.0 * (x * x + y * y)  # body z axis . world z
        if up_z < self._min_up_z:  # tilt beyond termination.max_tilt_rad
            return True
        if self.cfg.termination.torso_contact_is_fall and self.data.ncon:
            return self._torso_geom in self.data.contact.geom.ravel().tolist()
        return False

    def _stance_mask(self) -> np.ndarray | None:
        return None

    # ---- what eval and the runtime read --------------------------------------------------
    def truth(self) -> dict:
        """Ground truth at the current step (world frame), for metrics and recordings."""
        d = self.data
        rot = d.xmat[self._torso].reshape(3, 3)
        acc_world = rot @ d.sensordata[self._s_acc:self._s_acc + 3] + GRAVITY_WORLD
        return {"t_s": float(d.time), "pos_world_m": d.qpos[0:3].copy(),
                "quat_wxyz": d.qpos[3:7].copy(), "lin_vel_world_mps": d.qvel[0:3].copy(),
                "ang_vel_body_radps": d.sensordata[self._s_gyro:self._s_gyro + 3].copy(),
                "lin_acc_world_mps2": acc_world,
                "joint_pos_rad": self.robot.joint_pos_true(),
                "joint_vel_radps": self.robot.joint_vel_true(),
                "joint_torque_nm": d.actuator_force.copy(),
                "joint_targets_rad": self._targets.copy()}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 240, 320)
            self._camera = mujoco.MjvCamera()
            self._camera.distance, self._camera.elevation, self._camera.azimuth = 1.0, -25, 135
        self._camera.lookat[:] = self.data.xpos[self._torso]
        self._renderer.update_scene(self.data, self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.scene.close()

    def config_dict(self) -> dict:
        return to_dict(self.cfg)


class HexapodCPGEnv(HexapodEnv):
    __doc__ = __doc__
    action_size = 2

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.cpg = controller_from_config(to_dict(self.cfg.cpg), self.cfg.control.cpg_dt_s)
        self.mapping = ActionMapping(**dataclasses.asdict(self.cfg.action_mapping))
        self.action_filter = self.mapping.make_filter()

    def _reset_controller(self, rng: np.random.Generator) -> None:
        # The servos start where the keyframe put them; the first command ramps them onto
        # the CPG's limit cycle (as `hexpipe run` does on the robot).
        self.cpg.reset(rng)
        self.action_filter.reset()
        if self.start == "standing":  # at rest: the legs start from home and grow the gait
            self.cpg.start_at_rest()

    def _joint_targets(self, action: np.ndarray) -> np.ndarray:
        radius = self.cpg.hip_radius_frac() if self.action_filter.needs_radius else 1.0
        command = self.mapping.apply(self.action_filter(action, radius), self.cpg.nominal_rate_cpm)
        return self.cpg.step(self.dt, command)

    def _stance_mask(self) -> np.ndarray | None:
        return self.cpg.network.hip_in_stance()

    def truth(self) -> dict:
        """Ground truth plus the CPG's gait phase [rad] (LF hip): the metrics average the speed
        over one actual gait cycle, which the policy's gait-rate action stretches."""
        out = super().truth()
        out["gait_phase_rad"] = float(self.cpg.network.hip_phases()[0])
        return out


class HexapodJointsEnv(HexapodEnv):
    __doc__ = __doc__
    action_size = 18

    def _joint_targets(self, action: np.ndarray) -> np.ndarray:
        return self.home + self.cfg.joint_action_scale_rad * action


