"""Configuration of `hexpipe run`: one dataclass tree, written into every recording's metadata.

Control periods are NOT here: they come from the policy's contract (`PolicySpec` in its ONNX
metadata) so the loop runs at the rate the policy was trained for. `rate_hz` only overrides
that on purpose. `sensors` is the sim backend's robot (preset `robot`, bus `lx115200`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from hexpipe.control.estimator import EstimatorConfig
from hexpipe.control.sensor_model import SensorConfig
from hexpipe.runtime.safety import SafetyConfig

BACKENDS = ("sim", "hiwonder")


@dataclass(frozen=True)
class SimFaults:
    """Faults the sim backend can inject (tests and demos of the safety layer)."""

    push_torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # body-frame torque
    push_at_s: float | None = None  # sim time the push starts
    push_duration_s: float = 0.3
    freeze_imu_at_s: float | None = None  # IMU stops updating (stale) from this sim time
    freeze_joints_at_s: float | None = None  # servo readback stops updating

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class HiwonderConfig:
    serial_port: str = "/dev/ttyTHS1"
    i2c_bus: int = 1
    calibration: str | None = None  # servo calibration file (offsets, signs)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RunConfig:
    backend: str = "sim"  # sim | hiwonder
    policy: str | None = None  # policy.onnx; None only with open_loop
    open_loop: bool = False  # CPG with zero action, no policy
    # Policy switching: one policy per terrain (DIR/<terrain>/policy.onnx) chosen by a classifier
    policies: str | None = None
    classifier: str | None = None  # classifier.onnx (hexpipe train-classifier)
    hysteresis: int | None = None  # consistent windows before a switch; None: the classifier's
    blend_ticks: int = 10  # action cross-fade from the old policy to the new [ticks]
    terrain: str = "flat"  # sim: terrain name or a scene .xml path
    duration_s: float | None = None  # None: sim 10 s, hiwonder until SIGINT / SIGTERM
    record: str | None = None  # run.mcap
    rate_hz: float | None = None  # None: 1 / policy_dt from the policy metadata
    params: str | None = None  # sim: a physical parameter set (YAML/JSON) from `randomize`
    realtime: bool = True  # sim: pace at wall-clock rate (False: as fast as possible)
    seed: int = 0
    # walking: the CPG on its limit cycle at a random phase (servos ramp onto it); standing:
    # the CPG at rest, the gait grows from standstill (the env's standing start, paper Fig. 15)
    start: str = "walking"
    rt_priority: int | None = None  # SCHED_FIFO priority of the loop thread (1..99; needs root)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    # sim: the simulated robot's sensors (preset robot, bus lx115200 by default)
    sensors: SensorConfig = field(default_factory=lambda: SensorConfig(preset="robot"))
    faults: SimFaults = field(default_factory=SimFaults)
    hiwonder: HiwonderConfig = field(default_factory=HiwonderConfig)
    # Excitation recordings (`--excite`): joints PATTERN follow stand pose + A * signal(t)
    # (hexpipe.control.excitation) instead of the CPG; the run lasts excite_seconds.
    excite: str | None = None  # chirp | multisine
    excite_joints: str = "*"
    excite_amplitude_rad: float = 0.2
    excite_seconds: float = 20.0

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def resolved_duration_s(self) -> float | None:
        if self.excite:
            return self.excite_seconds
        if self.duration_s is not None:
            return self.duration_s
        return 10.0 if self.backend == "sim" else None
