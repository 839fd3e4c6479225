"""hexpipe: sim-to-real pipeline for a blind hexapod (CPG + SAC in MuJoCo, ONNX, MCAP).

Importing `hexpipe` imports no gymnasium, torch or mujoco: the robot runtime is the base
install. The Gymnasium ids are registered by `import hexpipe.sim`.
"""

__version__ = "0.1.0"
