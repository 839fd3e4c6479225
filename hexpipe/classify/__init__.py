"""Terrain classifier training (torch): sim rollouts -> labelled windows -> 1-D CNN -> ONNX.

The runtime side (loading, feature rows, ring buffer, policy switching) is
`hexpipe.runtime.terrain` (numpy + onnxruntime only).
"""
