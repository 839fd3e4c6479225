"""Run `hexpipe run --backend hiwonder` for 2 s on the emulated servo bus and fake MPU6050.

Used by tests/test_packaging.py inside fresh venvs that hold only the base install (the robot's
Python 3.8 among them). Only the hardware is substituted: the servo bus is the pty emulator
(its device path goes in as --serial-port) and the I2C MPU6050 is the fake one; the rest is the
real stage, recording included. Prints one JSON line with what it saw.
Usage: python robot_smoke.py OUT_DIR [POLICY.onnx]   (no policy: the CPG open loop)
"""

import dataclasses
import json
import sys
from pathlib import Path

from hexpipe.runtime.config import HiwonderConfig, RunConfig
from hexpipe.runtime.emulators.fake_mpu6050 import FakeMPU6050
from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
from hexpipe.runtime.hiwonder import backend as hiwonder_backend
from hexpipe.runtime.safety import SafetyConfig
from hexpipe.stages.run import run

out = Path(sys.argv[1])
policy = sys.argv[2] if len(sys.argv) > 2 else None
real_open = hiwonder_backend.open_hiwonder


def open_with_fake_imu(serial_port, i2c_bus=1, calibration_path=None, **kwargs):
    imu = FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05, seed=1)
    return real_open(serial_port, imu, calibration_path, **kwargs)


hiwonder_backend.open_hiwonder = open_with_fake_imu
with ServoBusEmulator(n=18) as emu:
    # The emulator is a Python thread answering on a pty: on a shared 2-core machine it runs
    # slower than the 115200-baud wire the run's readback-aware timeout is sized for (oldest
    # joint 0.27 s against the 0.26 s limit, 2026-12-19). This smoke test checks that the
    # runtime drives a robot without the heavy packages; the bus timing has its own tests
    # (test_one_robot, test_runtime) and benchmark (bench_servo_bus).
    cfg = RunConfig(backend="hiwonder", open_loop=policy is None, policy=policy, duration_s=2.0,
                    safety=dataclasses.replace(SafetyConfig(), stale_timeout_s=0.5),
                    record=str(out / "robot.mcap"),
                    hiwonder=HiwonderConfig(serial_port=emu.port, i2c_bus=1))
    summary = run(cfg, progress=False)
heavy = sorted(m for m in ("torch", "mujoco", "gymnasium", "stable_baselines3")
               if m in sys.modules)
print(json.dumps({"end_reason": summary["end_reason"], "trips": summary["safety"]["trips"],
                  "files": sorted(p.name for p in out.iterdir()), "ticks": summary["timing"]["ticks"],
                  "heavy_modules": heavy, "python": sys.version.split()[0]}))
