"""MuJoCo standing in for the JetHexa behind the `Backend` interface of `hexpipe run`.

The robot itself is `hexpipe.sim.robot.SimRobot`, the very object the training env drives
(servo ramp, latencies, pushes, bus timing, sensors); this module is its `Backend` face. It
models what the robot's sensors give (`hexpipe.control.sensor_model`, preset `robot` unless
the run config says otherwise): joint angles read round-robin over the servo bus
(`sensors.bus: lx115200`), each with its own stamp in `frame.extra["joint_pos_stamps_s"]`,
quantized to 0.24 deg, no joint velocities; gyro and accelerometer (gravity in it) through
the MPU6050's DLPF with bias and noise; no orientation (the pipeline's attitude filter makes
it, as on the robot). The truth rides along in `frame.extra["ground_truth"]` so a recording can
score the estimator; the loop never feeds it to the policy.

mujoco is imported inside the functions that need it (runtime/ must import without it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hexpipe.control.frame import SensorFrame
from hexpipe.control.periods import DEFAULT_POLICY_DT_S
from hexpipe.control.sensor_model import SensorConfig
from hexpipe.errors import HexpipeError
from hexpipe.runtime.config import SimFaults


def load_params_file(path: str | Path):
    """A validated physical parameter set (`hexpipe.sim.params.PhysicalParams`) from a file."""
    from hexpipe.sim.params import load_params

    return load_params(path)


class SimBackend:
    """The `Backend` face of `SimRobot`. Clock: simulation time [s].

    Args:
        scene: an MjModel, a scene .xml path, or None for the bare robot.
        seed: the robot's random stream (noise, biases, pushes).
        sensors: sensor preset, bus model, velocity source.
        faults: test faults (push torque, frozen sensors).
        params: a physical parameter set (PhysicalParams or dict).
        period_s: the control period the bus model schedules reads for.
    """

    name = "sim"

    def __init__(self, scene=None, *, seed: int = 0, sensors: SensorConfig | None = None,
                 faults: SimFaults | None = None, params=None, keyframe: str = "home",
                 period_s: float = DEFAULT_POLICY_DT_S) -> None:
        import mujoco

        from hexpipe.sim.params import as_params
        from hexpipe.sim.robot import SimRobot

        if scene is None:
            from hexpipe.robot.mjcf import load_model

            model = load_model()
        elif isinstance(scene, mujoco.MjModel):
            model = scene
        else:
            try:
                model = mujoco.MjModel.from_xml_path(str(scene))
            except ValueError as exc:
                raise HexpipeError(f"cannot load scene '{scene}': {exc}") from None
        self.params = as_params(params)
        self.sensors = sensors or SensorConfig(preset="robot")
        self.faults = faults or SimFaults()
        self.keyframe = keyframe
        self._seed = seed
        self.robot = SimRobot(model, sensors=self.sensors, policy_dt_s=period_s,
                              faults=self.faults, ground_truth=True, keyframe=keyframe)
        self.model, self.data = self.robot.model, self.robot.data
        from hexpipe.sim.randomization import apply_params

        apply_params(self.model, self.params, self.robot.nominal)  # visible before start()

    # -- Backend --------------------------------------------------------------------------------
    def start(self) -> SensorFrame:
        return self.robot.reset(self.params, np.random.default_rng(self._seed))

    def read(self) -> SensorFrame:
        """The frame `obs_latency_steps` reads old (0: now), with its own (older) stamps."""
        return self.robot.read()

    def command(self, joint_targets_rad: np.ndarray, move_time_s: float) -> None:
        """Start a servo move; with `action_latency_steps` k, the move commanded k calls ago."""
        self.robot.command(np.asarray(joint_targets_rad, dtype=np.float64).reshape(18),
                           move_time_s)

    def advance(self, dt_s: float) -> None:
        self.robot.advance(dt_s)

    def stationary_gyro(self, n: int) -> np.ndarray:
        """`n` gyro readings at rest (the sensor model's bias + noise; `SimRobot`)."""
        return self.robot.stationary_gyro(n)

    def physics_problem(self) -> str | None:
        """Why the simulation is no longer trustworthy (NaN state, QACC warning), else None."""
        from hexpipe.guards import physics_unstable

        return physics_unstable(self.model, self.data)

    def close(self) -> None:
        """Nothing to release (the model lives as long as this object)."""

    # -- extras ---------------------------------------------------------------------------------
    def ground_truth(self) -> dict:
        return self.robot.truth_summary()

    def expected_joint_age_s(self, period_s: float) -> float:
        """Worst age of the oldest joint reading (the bus model's), for the staleness check."""
        return self.robot.expected_joint_age_s()

    def describe(self) -> dict:
        """What this backend is, for the recording's metadata."""
        from hexpipe.config import to_dict

        return {"backend": self.name, "seed": self._seed, "timestep_s": self.model.opt.timestep,
                "sensors": to_dict(self.sensors), "bus": self.robot.bus.describe(),
                "faults": self.faults.to_dict(), "params": self.params.to_dict(),
                "keyframe": self.keyframe}


def open_sim(terrain: str, seed: int, sensors: SensorConfig, faults: SimFaults,
             params_path: str | None, period_s: float = DEFAULT_POLICY_DT_S) -> SimBackend:
    """Load `terrain` exactly as the sim env does (`hexpipe.sim.scene.Scene`: a name is built
    with the terrain seed, a .xml path is loaded as is) and wrap it in a SimBackend."""
    params = load_params_file(params_path) if params_path else None
    from hexpipe.sim.scene import Scene

    terrain_seed = params.terrain_seed if params is not None else None
    scene = Scene(terrain, seed=seed if terrain_seed is None else int(terrain_seed))
    try:
        backend = SimBackend(scene.model, seed=seed, sensors=sensors, faults=faults,
                             params=params, period_s=period_s)
    finally:
        scene.close()  # the compiled model holds everything; the build folder can go
    backend.terrain = terrain
    return backend
