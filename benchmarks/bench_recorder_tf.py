"""Cost of the robot model in recordings: /tf per /joint_states message, as ratios.

    .venv/bin/python benchmarks/bench_recorder_tf.py [--n 5000]

Measured in the same run: the recorder's /tf path (TransformModel.arrays + TfEncoder, the
template encoder), the generic per-transform path (TransformModel.transforms +
encode_tf_message), and one JointState encode (the reference every tick already pays).
Printed as microseconds and as ratios to the JointState encode.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hexpipe.logs.ros2_messages import TfEncoder, encode_joint_state, encode_tf_message
from hexpipe.robot.names import JOINT_NAMES
from hexpipe.robot.urdf import TransformModel


def _per_call_us(fn, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=5000)
    n = parser.parse_args().n
    model = TransformModel()
    encoder = TfEncoder(model.frames())
    q = np.random.default_rng(0).uniform(-1, 1, 18)
    ref = _per_call_us(lambda: encode_joint_state(1, JOINT_NAMES, q, q), n)
    fast = _per_call_us(lambda: encoder.encode(1, *model.arrays(q)), n)
    slow = _per_call_us(lambda: encode_tf_message(1, model.transforms(q)), n)
    print(f"JointState encode (reference): {ref:.1f} us")
    print(f"/tf template encoder:          {fast:.1f} us  ({fast / ref:.1f}x reference)")
    print(f"/tf generic encoder:           {slow:.1f} us  ({slow / ref:.1f}x reference, "
          f"{slow / fast:.1f}x the template)")


if __name__ == "__main__":
    main()
