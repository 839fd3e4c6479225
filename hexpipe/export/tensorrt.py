"""TensorRT: build the engine where `trtexec` exists, else write a bundle that builds it on the robot.

Engines are specific to one GPU and TensorRT version, so the real place to build one is the
Jetson itself (JetPack 4.6: TensorRT 8.2, ONNX opset <= 13). The bundle is self-contained:

    <stem>_tensorrt/
      policy.onnx           the exported policy (metadata inside)
      build_engine.sh       trtexec build (+ --fp16 if asked), then runs verify_engine.py
      verify_engine.py      parity check of the engine (hexpipe/runtime/trt_verify.py, numpy only)
      parity_inputs.npy     (N, 46) float32 observations
      parity_outputs.npy    (N, 2) float32 reference actions (onnxruntime == torch within PARITY_TOL)
      trtexec_inputs/obs_NNN.bin   the first inputs as raw float32 for trtexec --loadInputs
      README.txt            how to run it
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from hexpipe.errors import HexpipeError
from hexpipe.runtime.trt_verify import TOL_FP16, TOL_FP32

N_TRTEXEC_BINS = 32
VERIFY_SCRIPT = Path(__file__).parents[1] / "runtime" / "trt_verify.py"

BUILD_SCRIPT = """#!/usr/bin/env bash
# Build policy.engine from policy.onnx with trtexec, on the device that will run it, then check
# it against the saved reference outputs. Usage: bash build_engine.sh   (FP16=0|1 overrides)
# Written by `hexpipe export --format tensorrt` (hexpipe {version}).
set -euo pipefail
cd "$(dirname "$0")"
FP16="${{FP16:-{fp16}}}"
TRTEXEC="${{TRTEXEC:-$(command -v trtexec || echo /usr/src/tensorrt/bin/trtexec)}}"
if [ ! -x "$TRTEXEC" ]; then
  echo "error: trtexec not found (JetPack puts it in /usr/src/tensorrt/bin); set TRTEXEC=path" >&2
  exit 2
fi
flags=(--onnx=policy.onnx --saveEngine=policy.engine)
verify=()
if [ "$FP16" = "1" ]; then
  flags+=(--fp16); verify+=(--fp16)
else
  flags+=(--noTF32)  # keep FP32 exact on Ampere+ GPUs (TF32 is on by default there)
fi
echo "building policy.engine with $TRTEXEC ${{flags[*]}}"
if ! "$TRTEXEC" "${{flags[@]}}" > build_engine.log 2>&1; then
  tail -n 20 build_engine.log >&2
  echo "error: trtexec failed; full log in build_engine.log" >&2
  exit 1
fi
PYTHON="${{PYTHON:-$(command -v python3 || command -v python)}}"
exec "$PYTHON" verify_engine.py --trtexec "$TRTEXEC" --report verify_report.json "${{verify[@]}}"
"""

README = """hexpipe TensorRT bundle for {onnx_name} (source model sha256 {sha}).

On the robot (JetPack 4.6 / TensorRT 8.2 or newer), from this folder:
    bash build_engine.sh            # FP32 (or FP16=1 bash build_engine.sh)
It builds policy.engine with trtexec and then runs verify_engine.py, which compares the engine's
actions on parity_inputs.npy with parity_outputs.npy (onnxruntime/torch reference) and prints a
JSON report (also verify_report.json). Exit status 0: parity holds (FP32 tol {tol32:g}, FP16 {tol16:g}).
verify_engine.py uses TensorRT's python API (with cuda-python or pycuda), else polygraphy,
else trtexec --loadInputs/--exportOutput on trtexec_inputs/*.bin (first {n_bins} inputs).
Check the bundle itself anywhere:  python3 verify_engine.py --backend onnxruntime
Run the engine from hexpipe:       OnnxPolicy("policy.onnx", engine="policy.engine")
"""


def find_trtexec() -> str | None:
    """trtexec on PATH (or JetPack's usual location), else None."""
    found = shutil.which("trtexec")
    if found:
        return found
    jetpack = Path("/usr/src/tensorrt/bin/trtexec")
    return str(jetpack) if jetpack.is_file() else None


def write_bundle(onnx_path: Path, bundle_dir: Path, inputs: np.ndarray, outputs: np.ndarray,
                 fp16: bool, source_sha256: str, version: str) -> dict:
    """Write the self-contained build-and-verify bundle; return what was written."""
    bundle_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(onnx_path, bundle_dir / "policy.onnx")
    np.save(bundle_dir / "parity_inputs.npy", inputs.astype(np.float32))
    np.save(bundle_dir / "parity_outputs.npy", outputs.astype(np.float32))
    bins = bundle_dir / "trtexec_inputs"
    bins.mkdir(exist_ok=True)
    n_bins = min(N_TRTEXEC_BINS, len(inputs))
    for k in range(n_bins):
        # trtexec --loadInputs reads raw little-endian float32 of the full [1, 46] tensor.
        inputs[k].astype("<f4").tofile(bins / f"obs_{k:03d}.bin")
    script = bundle_dir / "build_engine.sh"
    script.write_text(BUILD_SCRIPT.format(version=version, fp16=int(fp16)))
    script.chmod(0o755)
    shutil.copyfile(VERIFY_SCRIPT, bundle_dir / "verify_engine.py")
    (bundle_dir / "README.txt").write_text(README.format(
        onnx_name=onnx_path.name, sha=source_sha256, n_bins=n_bins, tol32=TOL_FP32,
        tol16=TOL_FP16))
    return {"bundle_dir": str(bundle_dir), "n_inputs": len(inputs), "n_trtexec_bins": n_bins,
            "files": sorted(str(p.relative_to(bundle_dir)) for p in bundle_dir.rglob("*")
                            if p.is_file() and p.parent == bundle_dir)}


def build_and_verify(trtexec: str, bundle_dir: Path, engine_path: Path, fp16: bool) -> dict:
    """Build the engine with trtexec, then run the bundle's verifier on it (this machine)."""
    cmd = [trtexec, f"--onnx={bundle_dir / 'policy.onnx'}", f"--saveEngine={engine_path}"]
    cmd.append("--fp16" if fp16 else "--noTF32")
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    (bundle_dir / "build_engine.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0 or not engine_path.is_file():
        raise HexpipeError(f"trtexec failed to build {engine_path.name} (exit {proc.returncode});"
                           f" see {bundle_dir / 'build_engine.log'}")
    verify = [sys.executable, str(bundle_dir / "verify_engine.py"), "--engine", str(engine_path),
              "--trtexec", trtexec, "--report", str(bundle_dir / "verify_report.json")]
    if fp16:
        verify.append("--fp16")
    result = subprocess.run(verify, check=False, capture_output=True, text=True)

    try:
        report = json.loads(result.stdout)
    except json.JSONDecodeError:
        report = {"ok": False, "error": (result.stdout + result.stderr)[-400:]}
    report["engine"] = str(engine_path)
    report["command"] = " ".join(cmd)
    return report
