"""Run an exported hexpipe policy on the robot: obs (46,) -> action (2,), nothing else needed.

`OnnxPolicy(path)` loads the `.onnx` that `hexpipe export` wrote, decodes its metadata (the
observation layout, action mapping, CPG config and control periods travel inside it) and runs
it with onnxruntime on one intra-op thread (the control loop owns the other cores) with
io-binding to preallocated buffers: docs/hardware.md lists the measured ~10 us a call plain, ~7 us bound.
Given an `engine=` path and an importable `tensorrt`, it runs the TensorRT engine instead.

Imports only numpy and onnxruntime (tensorrt lazily): the robot extra has no torch.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hexpipe.config import to_dict
from hexpipe.errors import HexpipeError

METADATA_PREFIX = "hexpipe."
INPUT_NAME = "obs"
OUTPUT_NAME = "action"


def decode_metadata(props: dict[str, str]) -> dict[str, Any]:
    """ONNX metadata_props -> dict; `hexpipe.*` values are JSON strings and get decoded."""
    out: dict[str, Any] = {}
    for key, value in props.items():
        if key.startswith(METADATA_PREFIX):
            try:
                out[key] = json.loads(value)
            except json.JSONDecodeError:
                out[key] = value
        else:
            out[key] = value
    return out


def check_policy_contract(path: str | Path, input_shape: list, output_shape: list,
                          metadata: dict):
    """The policy's contract (`PolicySpec`), or one line saying why it does not fit the runtime:
    hexpipe metadata (the spec, or the legacy hexpipe.cpg / hexpipe.control it converts from),
    46 observations in (control.observation.OBS_SIZE), the spec's action count out, and metadata
    sizes that agree with the graph."""
    from hexpipe.control.observation import OBS_SIZE
    from hexpipe.control.policy_spec import PolicySpec

    def last(shape) -> object:
        return shape[-1] if shape else None

    spec = PolicySpec.from_metadata(metadata, f"policy {path}")
    n_in, n_out = last(list(input_shape)), last(list(output_shape))
    if n_in != OBS_SIZE or spec.obs_size != OBS_SIZE or n_out != spec.action_size:
        raise HexpipeError(f"policy {path} takes input {list(input_shape)} and gives "
                           f"{list(output_shape)}; the hexpipe contract is {OBS_SIZE} "
                           f"observations in, {spec.action_size} actions out: re-export it with "
                           "`hexpipe export`")
    for key, want in (("hexpipe.obs_size", OBS_SIZE), ("hexpipe.action_size", spec.action_size)):
        if key in metadata and metadata[key] != want:
            raise HexpipeError(f"policy {path} metadata {key} = {metadata[key]!r}, but the "
                               f"contract is {want}; re-export it with `hexpipe export`")
    return spec



def open_onnx_session(path: Path, intra_op_threads: int, what: str, remedy: str):
    """An onnxruntime CPU session tuned for one small call per control tick (sequential, the
    given intra-op threads); a file onnxruntime cannot load is one line: `{what}{path} is not a
    loadable ONNX model (...); {remedy}`."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = intra_op_threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    try:
        return ort.InferenceSession(str(path), sess_options=opts,
                                    providers=["CPUExecutionProvider"])
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own exception types
        first = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise HexpipeError(f"{what}{path} is not a loadable ONNX model ({first}); "
                           f"{remedy}") from None

class OnnxPolicy:
    """An exported deterministic actor. Call it with one observation, get one action.

    `OnnxPolicy("policy.onnx")` runs onnxruntime; `OnnxPolicy("policy.onnx",
    engine="policy.engine")` or `OnnxPolicy("policy.engine")` (the .onnx beside it supplies
    the metadata) runs TensorRT.

    Attributes: `metadata` (decoded dict, keys `hexpipe.*`), `obs_size`, `action_size`,
    `backend` ("onnxruntime" or "tensorrt"), `control` (the control periods dict).
    """

    def __init__(self, path: str | Path, *, engine: str | Path | None = None,
                 io_binding: bool = True, intra_op_threads: int = 1) -> None:
        self.path = Path(path)
        if self.path.suffix == ".engine" and engine is None:
            # an engine carries no metadata: read it from the .onnx it was built from
            engine, self.path = self.path, self.path.with_suffix(".onnx")
        if not self.path.is_file():
            raise HexpipeError(f"policy {self.path} does not exist; run `hexpipe export` first")
        import onnxruntime as ort

        self._session = open_onnx_session(self.path, intra_op_threads, "",
                                          "re-export it with `hexpipe export`")
        self.metadata = decode_metadata(dict(self._session.get_modelmeta().custom_metadata_map))
        inputs, outputs = self._session.get_inputs(), self._session.get_outputs()
        if [i.name for i in inputs] != [INPUT_NAME] or OUTPUT_NAME not in [o.name for o in outputs]:
            raise HexpipeError(f"{self.path} is not a hexpipe policy (inputs "
                               f"{[i.name for i in inputs]}, outputs {[o.name for o in outputs]});"
                               " export it with `hexpipe export`")
        out_shape = next(o.shape for o in outputs if o.name == OUTPUT_NAME)
        # The contract (new models: hexpipe.policy_spec; older ones converted once); a graph
        # without it, or of another shape, is refused in one line.
        self.spec = check_policy_contract(self.path, inputs[0].shape, out_shape, self.metadata)
        self.obs_size = self.spec.obs_size
        self.action_size = self.spec.action_size
        self.control = to_dict(self.spec.control)
        self._in = np.zeros((1, self.obs_size), dtype=np.float32)
        self._out = np.zeros((1, self.action_size), dtype=np.float32)
        self._in_row, self._out_row = self._in[0], self._out[0]  # views, made once
        self._ones = np.ones(self.obs_size, dtype=np.float32)
        self._shape_1d, self._shape_2d = (self.obs_size,), (1, self.obs_size)
        self._binding = None
        self._trt = None
        self.backend = "onnxruntime"
        if engine is not None:
            self._trt = _load_tensorrt_runner(Path(engine))
            self.backend = "tensorrt"
        elif io_binding:
            # Bind preallocated numpy buffers once; each call then only copies 46 floats in.
            self._binding = self._session.io_binding()
            self._binding.bind_ortvalue_input(INPUT_NAME, ort.OrtValue.ortvalue_from_numpy(self._in))
            self._binding.bind_ortvalue_output(OUTPUT_NAME,
                                               ort.OrtValue.ortvalue_from_numpy(self._out))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """One observation (46,) (or (1, 46)) -> one action (2,) float32 in the policy's range.

        Every step of the control loop calls this, so the checks are the cheap kind: a shape
        compare, and one dot product whose result is finite iff every input is (NaN and inf
        propagate; finite inputs would need |x| > 1e36 to overflow).
        """
        x = obs if isinstance(obs, np.ndarray) else np.asarray(obs)
        if x.shape == self._shape_2d:
            x = x[0]
        elif x.shape != self._shape_1d:
            raise HexpipeError(f"observation has shape {x.shape}; the policy {self.path.name} "
                               f"takes ({self.obs_size},): build it with "
                               "hexpipe.control.observation.build_observation")
        self._in_row[:] = x
        if not math.isfinite(self._in_row.dot(self._ones)):
            raise HexpipeError("observation contains NaN or inf; check the sensors / estimator")
        if self._trt is not None:
            return self._trt.infer(self._in).reshape(self.action_size).astype(np.float32)
        if self._binding is not None:
            self._session.run_with_iobinding(self._binding)
            return self._out_row.copy()
        return self._session.run([OUTPUT_NAME], {INPUT_NAME: self._in})[0][0].copy()

    def describe(self) -> str:
        """One line for logs: file, backend, source model, control periods."""
        sha = str(self.metadata.get("hexpipe.source_sha256", "?"))[:12]
        return (f"{self.path.name} [{self.backend}] source={sha} "
                f"version={self.metadata.get('hexpipe.version', '?')} control={self.control}")


def _load_tensorrt_runner(engine: Path):
    """A TensorRT runner for `engine`; a HexpipeError if TensorRT or the file is missing."""
    if not engine.is_file():
        raise HexpipeError(f"TensorRT engine {engine} does not exist; build it on the robot with "
                           "the build_engine.sh that `hexpipe export --format tensorrt` wrote")
    try:
        import tensorrt  # noqa: F401
    except ImportError:
        raise HexpipeError("tensorrt is not importable here; run the .onnx with onnxruntime "
                           "(omit the engine) or install TensorRT's python bindings") from None
    from hexpipe.runtime.trt_verify import TensorRTEngineRunner

    return TensorRTEngineRunner(str(engine))
