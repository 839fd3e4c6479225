"""Export: SB3 policy -> ONNX (opset 13, metadata inside) -> TensorRT, with parity checks.

Entry points: `hexpipe.export.onnx_export.export_onnx(...)` and
`hexpipe.export.sb3_model.load_sb3_model(path)` (also re-exported by onnx_export).
This package's __init__ imports nothing heavy: the robot runtime imports nothing from it.
"""
