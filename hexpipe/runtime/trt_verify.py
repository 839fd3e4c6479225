#!/usr/bin/env python3
"""Verify a TensorRT engine of a hexpipe policy against saved inputs and reference outputs.

Standalone on purpose: `hexpipe export --format tensorrt` copies this file into the device
bundle as `verify_engine.py`, and it needs only numpy plus one of the backends below. It also
runs on Python 3.6 (JetPack 4.6), so: no dataclasses, no `X | None`, no walrus.

Backends, tried in this order by `--backend auto`:
  tensorrt     TensorRT's python API, device memory through cuda-python or pycuda;
  polygraphy   polygraphy's TrtRunner;
  trtexec      `trtexec --loadEngine --loadInputs=obs:<bin> --exportOutput=<json>`, one saved
               .bin input per call (so only the first --max-trtexec inputs are checked);
  onnxruntime  runs the bundle's .onnx instead of an engine: checks the bundle itself on a
               machine without TensorRT (never picked by auto).

Tolerances (max abs difference in action units; actions lie in [-1, 1]):
  FP32 1e-4: TensorRT picks its own kernels and summation order, so it does not match
  onnxruntime bit for bit; builds use --noTF32 so Ampere+ GPUs keep full FP32 mantissas
  (the Nano's Maxwell GPU has no TF32 anyway).
  FP16 1e-2: FP16 keeps 11 mantissa bits (relative step ~1e-3). Emulated in numpy on the
  [256, 256] test policy (FP16 weights and activations, FP16 or FP32 accumulation) over the
  random + rollout parity inputs, the error stayed below 5e-4; 1e-2 (0.5% of the action range)
  leaves a 20x margin for trained policies with larger activations.

Exit status: 0 parity holds, 1 parity fails, 2 no backend could run the engine.
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

TOL_FP32 = 1e-4
TOL_FP16 = 1e-2
INPUT_NAME = "obs"
OUTPUT_NAME = "action"


class _CudaMemory:
    """Device buffers and copies through cuda-python (cudart) or pycuda, whichever imports."""

    def __init__(self):
        self._cudart = None
        self._pycuda = None
        try:
            try:
                from cuda.bindings import runtime as cudart  # cuda-python >= 12.6
            except ImportError:
                from cuda import cudart  # older cuda-python
            self._cudart = cudart
        except ImportError:
            import pycuda.autoinit  # noqa: F401 - creates the context
            import pycuda.driver as cuda

            self._pycuda = cuda

    def _check(self, result):
        err = result[0]
        if int(err) != 0:
            raise RuntimeError(f"CUDA error {err}")
        return result[1] if len(result) > 1 else None

    def alloc(self, nbytes):
        if self._cudart is not None:
            return self._check(self._cudart.cudaMalloc(nbytes))
        return self._pycuda.mem_alloc(nbytes)

    def ptr(self, buf):
        return int(buf)

    def htod(self, buf, array):
        if self._cudart is not None:
            kind = self._cudart.cudaMemcpyKind.cudaMemcpyHostToDevice
            self._check(self._cudart.cudaMemcpy(buf, array.ctypes.data, array.nbytes, kind))
        else:
            self._pycuda.memcpy_htod(buf, array)

    def dtoh(self, array, buf):
        if self._cudart is not None:
            kind = self._cudart.cudaMemcpyKind.cudaMemcpyDeviceToHost
            self._check(self._cudart.cudaMemcpy(array.ctypes.data, buf, array.nbytes, kind))
        else:
            self._pycuda.memcpy_dtoh(array, buf)


class TensorRTEngineRunner:
    """Run a static-shape engine (obs [1, 46] -> action [1, 2]) with TensorRT 8.2 .. 10.x."""

    def __init__(self, engine_path):
        import tensorrt as trt

        self._logger = trt.Logger(trt.Logger.WARNING)
        with open(engine_path, "rb") as fh, trt.Runtime(self._logger) as runtime:
            self.engine = runtime.deserialize_cuda_engine(fh.read())
        if self.engine is None:
            raise RuntimeError(f"TensorRT could not deserialize {engine_path} (built by another "
                               "TensorRT version or GPU? rebuild it on this device)")
        self.context = self.engine.create_execution_context()
        if hasattr(self.engine, "num_io_tensors"):  # TensorRT >= 8.5
            names = [self.engine.get_tensor_name(i) for i in range(self.engine.num_io_tensors)]
            shapes = [tuple(self.engine.get_tensor_shape(n)) for n in names]
        else:  # TensorRT 8.2 (JetPack 4.6): binding API
            names = [self.engine.get_binding_name(i) for i in range(self.engine.num_bindings)]
            shapes = [tuple(self.engine.get_binding_shape(i)) for i in range(len(names))]
        self._mem = _CudaMemory()
        self._host = {}
        self._dev = {}
        for name, shape in zip(names, shapes):
            self._host[name] = np.zeros(shape, dtype=np.float32)
            self._dev[name] = self._mem.alloc(self._host[name].nbytes)
        self._bindings = [self._mem.ptr(self._dev[n]) for n in names]
        if INPUT_NAME not in self._host or OUTPUT_NAME not in self._host:
            raise RuntimeError(f"engine tensors are {names}; expected {INPUT_NAME} and "
                               f"{OUTPUT_NAME}")

    def infer(self, obs):
        """obs (1, 46) float32 -> action (1, 2) float32."""
        host_in = np.ascontiguousarray(obs, dtype=np.float32).reshape(self._host[INPUT_NAME].shape)
        self._mem.htod(self._dev[INPUT_NAME], host_in)
        if not self.context.execute_v2(self._bindings):
            raise RuntimeError("TensorRT execute_v2 failed")
        out = self._host[OUTPUT_NAME]
        self._mem.dtoh(out, self._dev[OUTPUT_NAME])
        return out.copy()


def run_tensorrt(engine, inputs):
    runner = TensorRTEngineRunner(engine)
    return np.concatenate([runner.infer(x[None, :]) for x in inputs])


def run_polygraphy(engine, inputs):
    from polygraphy.backend.common import BytesFromPath
    from polygraphy.backend.trt import EngineFromBytes, TrtRunner

    outs = []
    with TrtRunner(EngineFromBytes(BytesFromPath(engine))) as runner:
        for x in inputs:
            outs.append(np.asarray(runner.infer({INPUT_NAME: x[None, :]})[OUTPUT_NAME]))
    return np.concatenate(outs).reshape(len(inputs), -1)


def parse_trtexec_output(path):
    """trtexec --exportOutput JSON: [{"name": "action", "dimensions": "1x2", "values": [...]}]."""
    with open(path) as fh:
        entries = json.load(fh)
    for entry in entries:
        if entry.get("name") == OUTPUT_NAME:
            return np.asarray(entry["values"], dtype=np.float32).reshape(1, -1)
    raise RuntimeError(f"no {OUTPUT_NAME!r} output in {path}")


def run_trtexec(engine, bin_dir, trtexec, max_inputs):
    bins = sorted(glob.glob(os.path.join(bin_dir, "obs_*.bin")))[:max_inputs]
    if not bins:
        raise RuntimeError(f"no obs_*.bin inputs in {bin_dir}")
    outs = []
    tmp = tempfile.mkdtemp(prefix="hexpipe_trtexec_")
    for k, path in enumerate(bins):
        out_json = os.path.join(tmp, f"out_{k:03d}.json")
        cmd = [trtexec, "--loadEngine=" + engine, f"--loadInputs={INPUT_NAME}:{path}",
               "--exportOutput=" + out_json, "--iterations=1", "--warmUp=0", "--duration=0",
               "--avgRuns=1"]
        proc = subprocess.run(cmd, check=False, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        if proc.returncode != 0:
            raise RuntimeError("trtexec failed: " + proc.stdout.decode(errors="replace")[-400:])
        outs.append(parse_trtexec_output(out_json))
    return np.concatenate(outs), len(bins)


def run_onnxruntime(onnx_path, inputs):
    import onnxruntime as ort

    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    return np.concatenate([sess.run([OUTPUT_NAME], {INPUT_NAME: x[None, :]})[0] for x in inputs])


def compare(actual, reference, tol):
    diff = np.abs(np.asarray(actual, np.float64) - np.asarray(reference, np.float64))
    return {"n": len(actual), "max_abs_diff": float(diff.max()),
            "mean_abs_diff": float(diff.mean()), "tolerance": tol, "ok": bool(diff.max() <= tol)}


def _finite(obj):
    """Strict JSON: NaN / inf -> None (a NaN engine output must still give a readable report)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and (obj != obj or obj in (float("inf"), float("-inf"))):
        return None
    return obj


def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", default=os.path.join(here, "policy.engine"))
    parser.add_argument("--onnx", default=os.path.join(here, "policy.onnx"))
    parser.add_argument("--inputs", default=os.path.join(here, "parity_inputs.npy"))
    parser.add_argument("--reference", default=os.path.join(here, "parity_outputs.npy"))
    parser.add_argument("--bin-dir", default=os.path.join(here, "trtexec_inputs"))
    parser.add_argument("--trtexec", default=os.environ.get("TRTEXEC", "trtexec"))
    parser.add_argument("--max-trtexec", type=int, default=32)
    parser.add_argument("--fp16", action="store_true", help="engine was built with --fp16")
    parser.add_argument("--tol", type=float, default=None, help="override the tolerance")
    parser.add_argument("--backend", default="auto",
                        choices=["auto", "tensorrt", "polygraphy", "trtexec", "onnxruntime"])
    parser.add_argument("--report", default=None, help="also write the JSON report here")
    args = parser.parse_args(argv)

    inputs = np.load(args.inputs).astype(np.float32)
    reference = np.load(args.reference).astype(np.float32)
    tol = args.tol if args.tol is not None else (TOL_FP16 if args.fp16 else TOL_FP32)
    order = ["tensorrt", "polygraphy", "trtexec"] if args.backend == "auto" else [args.backend]
    errors = {}
    for backend in order:
        try:
            if backend == "tensorrt":
                actual, ref = run_tensorrt(args.engine, inputs), reference
            elif backend == "polygraphy":
                actual, ref = run_polygraphy(args.engine, inputs), reference
            elif backend == "trtexec":
                actual, n = run_trtexec(args.engine, args.bin_dir, args.trtexec, args.max_trtexec)
                ref = reference[:n]
            else:
                actual, ref = run_onnxruntime(args.onnx, inputs), reference
        except Exception as exc:  # noqa: BLE001 - try the next backend, keep why this failed
            errors[backend] = f"{type(exc).__name__}: {str(exc)[:300]}"
            continue
        report = compare(actual, ref, tol)
        report.update({"backend": backend, "fp16": bool(args.fp16), "skipped": errors})
        text = json.dumps(_finite(report), indent=2, sort_keys=True, allow_nan=False)
        print(text)
        if args.report:
            with open(args.report, "w") as fh:
                fh.write(text + "\n")
        return 0 if report["ok"] else 1
    print(json.dumps(_finite({"ok": False, "error": "no backend could run", "tried": errors}),
                     indent=2, allow_nan=False))
    return 2


if __name__ == "__main__":
    sys.exit(main())
