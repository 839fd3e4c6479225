"""mujoco.sysid vs hexpipe's fitter on the recovery test's data (issue 12: "use mujoco.sysid
unless you show something better on the same data").

    # mujoco.sysid needs the extra: pip install "mujoco[sysid]"
    PYTHONPATH=. python benchmarks/sysid_vs_hexpipe.py [--max-iters 20] [--eps 1e-2]
        [--optimizer mujoco|scipy_parallel_fd] [--skip-hexpipe] [--out x.json]

Data: what tests/test_calibrate.py::test_recovers_true_parameters records -- two 8 s sim logs of
the open-loop tripod gait (0.9 and 1.1 Hz) with friction 0.45, kp x0.72, torso mass x1.2 and one
tick (20 ms) of action latency, positions-only joint states + commands + IMU, and a 6 s held-out
log at 1.0 Hz. Both fitters see the same 12 windows of 1 s (hexpipe.analysis.calibrate
.choose_windows / WindowSim: initial states, controls) and the same physics (hexpipe's
apply_params writes each candidate parameter set).

- hexpipe: `calibrate.fit(..., "kp,torso_mass,friction,delay")` -- it also searches the delay.
- mujoco.sysid: `sysid.optimize` (default backend "mujoco": mujoco.minimize.least_squares with
  batched finite-difference Jacobians) over one ModelSequences whose sequences are the windows
  (SystemTrajectory per window: its initial state, its controls, the 18 joint-position sensors
  and the gyro as measured), parameters kp_hip/kp_knee/kp_ankle/torso_mass (scales) and friction
  from nominal. sysid has no command-delay parameter: it is GIVEN the true 20 ms (the controls are
  delayed by it), a help hexpipe does not get.
Scored: parameter errors against the truth, held-out window joint RMSE (1.3x-of-truth rule of
the acceptance test), wall time. The machine may be shared: rerun both in one call to compare.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def _record(path: Path, seconds: float, freq: float, true) -> Path:
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.analysis.sim_recording import record_sim_gait

    model, _ = load_replay_model("flat", 0, path.parent, true)
    return record_sim_gait(path, duration_s=seconds, model=model, freq_hz=freq, latency_steps=1,
                           positions_only=True, imu=True, ground_truth=False, ankle_rad=0.3)


def _sysid_fit(ws, model, scene: Path, delay_s: float, max_iters: int,
               eps: float | None, optimizer: str = "mujoco",
               gyro: bool = True) -> tuple[dict, float]:
    import copy

    import mujoco
    from mujoco import sysid

    from hexpipe.analysis import calibrate as C
    from hexpipe.robot.names import JOINT_NAMES
    from hexpipe.sim.randomization import NominalModel, apply_params

    names = ["kp_hip", "kp_knee", "kp_ankle", "torso_mass", "friction"]
    nom_fric = ws.nominal_friction
    params = sysid.ParameterDict()
    for n in names:
        d = C.DEFS[n]
        nom = nom_fric if n == "friction" else 1.0
        params.add(sysid.Parameter(n, nom, d.lo, d.hi))
    base = copy.deepcopy(model)
    nominal = NominalModel(base)

    def build_model(p, _spec):
        m = copy.deepcopy(base)
        values = {n: float(p[n].value[0]) for n in names}
        apply_params(m, C.to_params(values, 0, None), nominal)
        return m

    ctrl = ws.controls(delay_s)
    dt = ws.dt
    sensors = [f"{j}_pos" for j in JOINT_NAMES] + (["imu_gyro"] if gyro else [])
    inits, controls, measured, seq = [], [], [], []
    for wi, w in enumerate(ws.windows):
        lg, k = ws.logs[w.log], ws.k[w.log]
        skip = max(1, int(round(ws.transient_s / float(lg.t_s[1] - lg.t_s[0]))))
        idx = np.arange(skip, w.n)
        steps = (w.n - 1) * k
        u = np.vstack([ctrl[wi, :steps], ctrl[wi, steps - 1:steps]])  # sysid drops the last
        controls.append(sysid.TimeSeries.from_control_names(np.arange(steps + 1) * dt, u, model))
        # sysid indexes the predicted sensordata with the measured mapping's columns: the
        # measured array has the model's full sensor layout, the unused sensors are masked out
        # by enabled_observations below
        data = np.zeros((len(idx), model.nsensordata))
        for name, vals in [(f"{j}_pos", lg.joint_pos[w.i0 + idx, c])
                           for c, j in enumerate(JOINT_NAMES)] + \
                ([("imu_gyro", lg.gyro[w.i0 + idx])] if gyro else []):
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
            adr, dim = model.sensor_adr[sid], model.sensor_dim[sid]
            data[:, adr:adr + dim] = np.asarray(vals).reshape(len(idx), dim)
        measured.append(sysid.TimeSeries.from_names(idx * k * dt, data, model))
        inits.append(ws.init_states[wi])
        seq.append(f"w{wi}")
    # the scene's spec (sysid compiles it once for its checks; build_model writes each
    # candidate through hexpipe's apply_params on a copy of the same compiled model)
    ms = sysid.ModelSequences("hexapod", mujoco.MjSpec.from_file(str(scene)), seq, inits,
                              controls, measured)
    fn = sysid.build_residual_fn(
        models_sequences=[ms], build_model=build_model,
        enabled_observations=[(n, sysid.SignalType.MjSensor) for n in sensors])
    from absl import logging as absl_logging

    absl_logging.set_verbosity(absl_logging.ERROR)  # one "missing sensors" line per window
    kw: dict = {"max_iters": max_iters}
    if eps is not None:
        kw["eps" if optimizer == "mujoco" else "diff_step"] = eps
    costs = {}
    for label, x in (("nominal", params.as_vector()),
                     ("truth", np.array([0.72, 0.72, 0.72, 1.2, 0.45]))):
        costs[label] = float(np.sum(np.concatenate(fn(x, params.copy())[0]) ** 2))
    t = time.perf_counter()
    opt, _ = sysid.optimize(params, fn, optimizer=optimizer, verbose=False, **kw)
    wall = time.perf_counter() - t
    x = np.array([float(opt[n].value[0]) for n in names])
    costs["fitted"] = float(np.sum(np.concatenate(fn(x, params.copy())[0]) ** 2))
    return {n: float(opt[n].value[0]) for n in names} | {"_sysid_cost": costs}, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-iters", type=int, default=20)
    ap.add_argument("--eps", type=float, default=None,
                    help="sysid finite-difference step (default: mujoco.minimize's 1.5e-8)")
    ap.add_argument("--optimizer", default="mujoco", choices=("mujoco", "scipy_parallel_fd"),
                    help="sysid backend (scipy_parallel_fd: scipy trf + batched FD Jacobian)")
    ap.add_argument("--no-gyro", action="store_true",
                    help="sysid residual on the 18 joint angles only (default: + the gyro)")
    ap.add_argument("--skip-hexpipe", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    from mujoco import sysid

    if not hasattr(sysid, "optimize"):  # mujoco.sysid imports empty without its extra
        raise SystemExit('mujoco.sysid needs its extra: pip install "mujoco[sysid]"')

    from hexpipe.analysis import calibrate as C
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.logs import read_log
    from hexpipe.sim.params import PhysicalParams

    true = PhysicalParams(friction=0.45, torso_mass_scale=1.2, kp_scale=(0.72,) * 18)
    truth = {"kp_hip": 0.72, "kp_knee": 0.72, "kp_ankle": 0.72, "torso_mass": 1.2,
             "friction": 0.45}
    out: dict = {"truth": truth | {"delay_ms": 20.0}}
    with tempfile.TemporaryDirectory(prefix="sysid-vs-") as tmp:
        tmp = Path(tmp)
        logs = [_record(tmp / f"l{i}.mcap", 8.0, f, true) for i, f in enumerate((0.9, 1.1))]
        hold = _record(tmp / "h.mcap", 6.0, 1.0, true)
        model, _ = load_replay_model("flat", 0, tmp, None)
        dt = float(model.opt.timestep)
        data = [C.prepare_for_calibration(read_log(str(p)), dt, 0.0) for p in logs]
        ws = C.WindowSim(model, data, C.choose_windows(data, 1.0, 6))
        hd = [C.prepare_for_calibration(read_log(str(hold)), dt, 0.0)]
        hw = C.WindowSim(model, hd, C.choose_windows(hd, 1.0, 6))
        true_l = PhysicalParams(**{**true.to_dict(), "action_latency_steps": 1})

        def holdout(params, delay_s):
            s = hw.simulate([params], [hw.controls(delay_s)])[0]
            return float(np.mean(hw.joint_rmse(s)))

        out["holdout_rmse_rad"] = {"truth": holdout(true_l, 0.02),
                                   "nominal": holdout(PhysicalParams(), 0.0)}
        if not args.skip_hexpipe:
            t = time.perf_counter()
            res = C.fit(ws, C.parse_fit("kp,torso_mass,friction,delay"), max_nfev=30)
            wall = time.perf_counter() - t
            out["hexpipe"] = {"values": {n: res.table[n]["value"] for n in truth},
                              "delay_ms": res.delay_s * 1e3, "wall_s": wall,
                              "holdout_rmse_rad": holdout(res.params, res.delay_s)}
        from hexpipe.terrain import build

        scene = build("flat", seed=0, out_dir=tmp / "terrain", preview=False)
        vals, wall = _sysid_fit(ws, model, scene, 0.02, args.max_iters, args.eps,
                                args.optimizer, gyro=not args.no_gyro)
        sysid_cost = vals.pop("_sysid_cost")
        p = C.to_params(vals, 1, None)
        out["mujoco_sysid"] = {"values": vals, "delay_ms": "given: 20", "wall_s": wall,
                               "max_iters": args.max_iters, "eps": args.eps,
                               "optimizer": args.optimizer, "gyro": not args.no_gyro,
                               "sysid_cost_nominal_truth_fitted": sysid_cost,
                               "holdout_rmse_rad": holdout(p, 0.02)}
    for k in ("hexpipe", "mujoco_sysid"):
        if k in out:
            out[k]["rel_error"] = {n: out[k]["values"][n] / truth[n] - 1 for n in truth}
            out[k]["holdout_vs_truth"] = (out[k]["holdout_rmse_rad"]
                                          / out["holdout_rmse_rad"]["truth"])
    text = json.dumps(out, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
