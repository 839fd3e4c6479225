"""Per-step policy latency at batch 1: onnxruntime (hexpipe OnnxPolicy) vs torch, same run.

    .venv/bin/python benchmarks/bench_policy_latency.py [--steps 5000] [--rounds 5] [--out F.json]

The actor is SB3 SAC's [256, 256] (the paper's 46-256-256-2), freshly initialised: latency does
not depend on the weights. It is exported with hexpipe.export.onnx_export.export_onnx (parity
checked), then each runner is timed call by call with perf_counter_ns, in alternating rounds
so machine load hits every runner alike. All runners use one intra-op thread.

Runners:
  ort_policy        OnnxPolicy.__call__ (io-binding, input validation, NaN check, copy out):
                    exactly what the robot loop calls
  ort_policy_plain  OnnxPolicy without io-binding (session.run per call)
  ort_session_raw   bare InferenceSession.run on a prepared (1, 46) array (no hexpipe code)
  torch_actor       the exported torch module under torch.no_grad() (the reference)
  sb3_predict       SB3 model.predict(obs, deterministic=True) (what a naive deploy does)
  classifier        the shipped terrain classifier (models/classifier/classifier.onnx, or
                    --classifier) through hexpipe.runtime.terrain.TerrainClassifier on a full
                    (1, window, 53) window: what PolicySwitcher calls every tick
  switcher_tick     PolicySwitcher.__call__ with that classifier and the ort_policy runner as
                    every terrain's policy: feature row + ring buffer + classifier + hysteresis
                    + policy, i.e. the whole per-tick cost of switching
Goal (issue 5): ort_policy p99 <= 25 us on this machine. Goal (issue 14): classifier <= 100 us
a call; reported as a ratio to ort_policy (the policy's call) in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

GOAL_P99_US = 25.0


def _build(tmp: Path):
    """A [256, 256] SAC on a Box(46) -> Box(2) env, saved and exported; returns the pieces."""
    import gymnasium as gym
    from gymnasium import spaces
    from stable_baselines3 import SAC

    class _Spaces(gym.Env):
        observation_space = spaces.Box(-np.inf, np.inf, (46,), np.float32)
        action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

        def reset(self, *, seed=None, options=None):
            return np.zeros(46, np.float32), {}

        def step(self, action):
            return np.zeros(46, np.float32), 0.0, False, False, {}

    from hexpipe.export.actor_graph import build_actor_module
    from hexpipe.export.onnx_export import export_onnx

    model = SAC("MlpPolicy", _Spaces(), policy_kwargs={"net_arch": [256, 256]}, buffer_size=1,
                learning_starts=0, seed=0, device="cpu")
    model.save(tmp / "policy.zip")
    rng = np.random.default_rng(0)
    report = export_onnx(tmp / "policy.zip", tmp / "policy.onnx",
                         rollout_obs=rng.normal(size=(1000, 46)).astype(np.float32))
    return model, build_actor_module(model), report


def _time_calls(fn, inputs: np.ndarray) -> np.ndarray:
    """Per-call wall times [ns] of fn(x) for each x."""
    out = np.empty(len(inputs), dtype=np.int64)
    clock = time.perf_counter_ns
    for k, x in enumerate(inputs):
        t0 = clock()
        fn(x)
        out[k] = clock() - t0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="calls per runner per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    parser.add_argument("--classifier", type=Path,
                        default=Path(__file__).resolve().parents[1] / "models" / "classifier"
                        / "classifier.onnx", help="terrain classifier to time (skipped if absent)")
    args = parser.parse_args()

    import onnxruntime as ort
    import torch

    from hexpipe.runtime.policy import OnnxPolicy

    torch.set_num_threads(1)  # same budget as the ORT session: one intra-op thread
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        model, module, report = _build(tmp)
        onnx_path = tmp / "policy.onnx"
        bound, plain = OnnxPolicy(onnx_path), OnnxPolicy(onnx_path, io_binding=False)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads, opts.inter_op_num_threads = 1, 1
        raw = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])

        def torch_actor(x: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return module(torch.from_numpy(x).reshape(1, 46)).numpy()[0]

        def raw_run(x: np.ndarray) -> np.ndarray:
            return raw.run(["action"], {"obs": x.reshape(1, 46)})[0][0]

        runners = {"ort_policy": bound, "ort_policy_plain": plain, "ort_session_raw": raw_run,
                   "torch_actor": torch_actor,
                   "sb3_predict": lambda x: model.predict(x, deterministic=True)[0]}
        rng = np.random.default_rng(1)
        inputs = rng.normal(size=(args.steps, 46)).astype(np.float32)
        ref = np.stack([torch_actor(x) for x in inputs[:200]])
        for name, fn in runners.items():  # warm-up, and every runner computes the same thing
            got = np.stack([np.asarray(fn(x)).reshape(2) for x in inputs[:200]])
            assert np.abs(got - ref).max() <= 1e-5, name
        clf_info = None
        if args.classifier.is_file():
            from hexpipe.runtime.terrain import PolicySwitcher, TerrainClassifier

            clf = TerrainClassifier(args.classifier)
            win = rng.normal(size=(1, clf.window, clf.n_features)).astype(np.float32)
            switcher = PolicySwitcher({lab: bound for lab in clf.labels}, clf, lambda: 0.3,
                                      accel=lambda: np.array([0.1, -0.2, 9.8]))
            for x in inputs[:clf.window]:  # fill the ring: every timed call classifies
                switcher(x)
            runners["classifier"] = lambda _x: clf(win)
            runners["switcher_tick"] = switcher
            clf_info = {"path": str(args.classifier), "window": clf.window,
                        "n_features": clf.n_features, "labels": list(clf.labels)}
        samples: dict[str, list[np.ndarray]] = {name: [] for name in runners}
        for _ in range(args.rounds):
            for name, fn in runners.items():
                samples[name].append(_time_calls(fn, inputs))

    results = {}
    for name, chunks in samples.items():
        ns = np.concatenate(chunks) / 1e3  # [us]
        results[name] = {"p50_us": float(np.percentile(ns, 50)),
                         "p99_us": float(np.percentile(ns, 99)),
                         "mean_us": float(ns.mean()), "n": len(ns)}
    ort_r, torch_r = results["ort_policy"], results["torch_actor"]
    classifier = None
    if "classifier" in results:
        c = results["classifier"]
        classifier = {**clf_info, "p50_us": c["p50_us"], "p99_us": c["p99_us"],
                      "over_policy_p50": c["p50_us"] / ort_r["p50_us"],
                      "over_policy_p99": c["p99_us"] / ort_r["p99_us"],
                      "switcher_tick_p50_us": results["switcher_tick"]["p50_us"],
                      "goal_p50_us": 100.0, "goal_met": c["p50_us"] <= 100.0}
    summary = {
        "benchmark": "policy latency, batch 1, SAC actor 46-256-256-2",
        "results": results,
        "torch_over_ort_p50": torch_r["p50_us"] / ort_r["p50_us"],
        "torch_over_ort_p99": torch_r["p99_us"] / ort_r["p99_us"],
        "goal_ort_p99_us": GOAL_P99_US, "goal_met": ort_r["p99_us"] <= GOAL_P99_US,
        "parity_max_abs_diff": report["parity"]["max_abs_diff"],
        "classifier": classifier,
        "machine": {"cpu_count": os.cpu_count(), "loadavg_1min": os.getloadavg()[0],
                    "python": platform.python_version(), "onnxruntime": ort.__version__,
                    "torch": torch.__version__},
        "config": {"steps": args.steps, "rounds": args.rounds, "threads": 1},
    }
    text = json.dumps(summary, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
