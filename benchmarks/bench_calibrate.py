"""Wall time of `hexpipe calibrate` on 3 logs of 40 s and how it splits (goal: <= 5 min on 2 cores).

    .venv/bin/python benchmarks/bench_calibrate.py [--seconds 40] [--logs 3] [--fit all]
                                                   [--out bench_calibrate.json]

The logs: sim recordings of the open-loop tripod gait (hexpipe.analysis.sim_recording) with a
chosen parameter set (friction 0.45, kp x0.72, torso mass x1.2, one tick of latency), stripped
to positions-only joint states, commands and IMU. Measured: the stage's own timing (read,
rollouts, Jacobians, search = Sobol start + coordinate polish + delay grid, report = the overlay
and attribution rollouts + PNGs + the interactive report.html) of one
`hexpipe.stages.calibrate.run`, default options (8 windows of 1 s per log). Reference in the
same run: a plain Python `mj_step` loop, so the rollout speed is also given as a ratio.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--logs", type=int, default=3)
    ap.add_argument("--fit", default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    from bench_compare import _reference_steps_per_s

    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.analysis.sim_recording import record_sim_gait
    from hexpipe.sim.params import PhysicalParams
    from hexpipe.stages.calibrate import CalibrateConfig, run

    true = PhysicalParams(friction=0.45, torso_mass_scale=1.2, kp_scale=(0.72,) * 18)
    with tempfile.TemporaryDirectory(prefix="bench-calibrate-") as tmp:
        model, _ = load_replay_model("flat", 0, Path(tmp), true)
        logs = []
        for i in range(args.logs):
            p = Path(tmp) / f"log{i}.mcap"
            record_sim_gait(p, duration_s=args.seconds, model=model, freq_hz=0.9 + 0.1 * i,
                            latency_steps=1, positions_only=True, ground_truth=False,
                            ankle_rad=0.3)
            logs.append(str(p))
        t, c = time.perf_counter(), time.process_time()
        s = run(CalibrateConfig(tuple(logs), str(Path(tmp) / "out"), fit=args.fit))
        total, cpu = time.perf_counter() - t, time.process_time() - c
        report_bytes = (Path(tmp) / "out" / "report.html").stat().st_size
    ref = _reference_steps_per_s(20_000)
    result = {"logs": args.logs, "seconds_per_log": args.seconds, "fit": s["fit"],
              "windows": len(s["windows"]), "wall_s": total, "split_s": s["timing_s"],
              # CPU seconds of this process (all its threads): on a shared machine the wall
              # time is inflated by other jobs, this is not (idle 2 cores: wall ~ cpu / 2 in
              # the threaded rollouts, ~ cpu elsewhere)
              "cpu_s": cpu, "report_html_bytes": report_bytes,
              "function_evaluations": s["function_evaluations"],
              "reference_mj_step_per_s": ref, "goal_s": 300.0,
              "recovered": {k: v["value"] for k, v in s["parameters"].items()},
              "frozen": {k: v["reason"] for k, v in s["parameters"].items() if v["frozen"]}}
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
