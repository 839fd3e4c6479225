"""Stage `hexpipe calibrate`: fit the simulator's physical parameters to robot logs.

    hexpipe calibrate a.mcap b.mcap --terrain flat --out runs/calib --holdout c.mcap

read (hexpipe.logs.read_log, as compare) -> clean (hexpipe.analysis.prepare) -> windows ->
fit (hexpipe.analysis.calibrate) -> DIR/calibration.yaml (a PhysicalParams set: `hexpipe run /
compare / eval --params` load it), DIR/calibration.json, DIR/report.html (+ PNGs). Nothing is
written until everything is computed; an existing --out is refused unless --force.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from hexpipe.errors import HexpipeError


@dataclass
class CalibrateConfig:
    logs: tuple[str, ...]
    out: str
    terrain: str = "flat"
    joint_map: str | None = None
    holdout: str | None = None
    fit: str | None = None
    seed: int = 0
    window_s: float = 1.0
    max_windows: int = 8  # per log
    max_nfev: int = 20
    move_time_s: float | None = None  # None: as compare (log metadata, else one command period)
    force: bool = False


def _load(path: str, cfg: CalibrateConfig, dt: float):
    from hexpipe.analysis.calibrate import prepare_for_calibration
    from hexpipe.logs import read_log

    if not Path(path).exists():
        raise HexpipeError(f"log '{path}' does not exist; pass a recorded .mcap, .bag or bag dir")
    log = read_log(path, joint_map=cfg.joint_map)
    lg = prepare_for_calibration(log, dt, 0.0)
    from hexpipe.stages.compare import CompareConfig, _move_time_s

    lg.move_time_s = _move_time_s(CompareConfig(log=path, move_time_s=cfg.move_time_s), log, lg)
    lg.info["move_time_s"] = lg.move_time_s
    return lg


def _check_terrain(cfg: CalibrateConfig) -> None:
    """A log that records its terrain (hexpipe sim runs) must match --terrain."""
    from hexpipe.stages.compare import recorded_terrain

    if str(cfg.terrain).endswith(".xml"):
        return
    from hexpipe.terrain.names import resolve_name

    want = resolve_name(cfg.terrain)
    for path in (*cfg.logs, *([cfg.holdout] if cfg.holdout else [])):
        name, _, _ = recorded_terrain(path)
        if name is not None and not str(name).endswith(".xml") and resolve_name(name) != want:
            raise HexpipeError(f"{path} was recorded on terrain '{name}', not --terrain "
                               f"'{cfg.terrain}'; pass --terrain {name} (or calibrate the logs "
                               "of one terrain at a time)")


def run(cfg: CalibrateConfig, progress: bool = False) -> dict:
    from hexpipe.analysis import calibrate as C
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.atomic import check_output

    names = C.parse_fit(cfg.fit)
    if not cfg.logs:
        raise HexpipeError("give at least one LOG to calibrate from")
    if not 0.2 <= cfg.window_s <= 5.0:
        raise HexpipeError(f"--window-s = {cfg.window_s:g} is out of range; allowed: 0.2 .. 5")
    out = Path(cfg.out)
    check_output(out, cfg.force, "--out", kind="dir")
    for p in (*cfg.logs, *([cfg.holdout] if cfg.holdout else [])):
        if not Path(p).exists():
            raise HexpipeError(f"log '{p}' does not exist; pass a recorded .mcap, .bag or bag dir")
    _check_terrain(cfg)
    timing: dict = {}
    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hexpipe-calib-") as tmp:
        model, _ = load_replay_model(cfg.terrain, cfg.seed, Path(tmp), None)
    dt = float(model.opt.timestep)
    logs = [_load(p, cfg, dt) for p in cfg.logs]
    hold = _load(cfg.holdout, cfg, dt) if cfg.holdout else None
    timing["read_s"] = time.perf_counter() - t
    windows = C.choose_windows(logs, cfg.window_s, cfg.max_windows)
    ws = C.WindowSim(model, logs, windows)
    bar = _Progress(progress, cfg.max_nfev)
    with bar:
        res = C.fit(ws, names, max_nfev=cfg.max_nfev, progress=bar.update, seed=cfg.seed)
    timing["rollouts_s"] = res.timing["rollouts_s"]
    timing["jacobians_s"] = res.timing["jacobian_s"]
    timing["search_s"] = res.timing["search_s"]
    t = time.perf_counter()
    holdout = holdout_pairs = None
    if hold is not None:
        hw = C.WindowSim(model, [hold], C.choose_windows([hold], cfg.window_s, cfg.max_windows))
        c_nom, c_fit = hw.controls(0.0), hw.controls(res.delay_s)
        from hexpipe.sim.params import PhysicalParams

        s_nom, s_fit = hw.simulate([PhysicalParams(), res.params], [c_nom, c_fit])
        holdout = {"log": cfg.holdout, "windows": len(hw.windows),
                   "joint_rmse_rad_before": hw.joint_rmse(s_nom).tolist(),
                   "joint_rmse_rad_after": hw.joint_rmse(s_fit).tolist(),
                   "mean_joint_rmse_rad_before": float(hw.joint_rmse(s_nom).mean()),
                   "mean_joint_rmse_rad_after": float(hw.joint_rmse(s_fit).mean())}
        if hold.has_imu:
            holdout["compare_before"], holdout["compare_after"], holdout_pairs = \
                _compare_pair(cfg, res.params)
    timing["holdout_s"] = time.perf_counter() - t
    summary = {
        "logs": [lg.info | {"path": lg.path} for lg in logs], "fit": names,
        "windows": [{"log": logs[w.log].path, "t0_s": float(logs[w.log].t_s[w.i0]),
                     "length_s": cfg.window_s} for w in windows],
        "parameters": res.table, "delay_ms": res.delay_s * 1e3,
        "action_latency_steps": res.delay_steps,
        "cost_before": res.cost_before, "cost_after": res.cost_after,
        "joint_rmse_rad_before": res.rmse_before.tolist(),
        "joint_rmse_rad_after": res.rmse_after.tolist(),
        "holdout": holdout, "notes": res.notes, "function_evaluations": res.nfev,
        "method": "scipy least_squares (trf, box bounds) over batched mujoco.rollout, "
                  "forward-difference Jacobians",
    }
    t = time.perf_counter()
    from hexpipe.analysis.report import calibrate_html, calibrate_pngs
    from hexpipe.sim.params import PhysicalParams

    s_nom, s_fit = ws.simulate([PhysicalParams(), res.params],
                               [ws.controls(0.0), ws.controls(res.delay_s)])
    traces = C.window_traces(ws, {"before": s_nom, "after": s_fit})
    attribution = C.attribution(ws, res)
    summary["attribution"] = attribution
    figs = calibrate_pngs(traces, res.rmse_before, res.rmse_after)
    report = calibrate_html(summary, traces, attribution, holdout_pairs)
    timing["report_s"] = time.perf_counter() - t
    summary["timing_s"] = timing
    _write(out, res.params, summary, report, figs)
    return summary


def _compare_pair(cfg: CalibrateConfig, params) -> tuple[dict, dict, dict]:
    """`hexpipe compare`'s metrics of the whole --holdout log (open-loop replay from its
    start), nominal vs calibrated physics (compare's replay does not model action latency),
    and the aligned (log, replay) trajectories of both for the report."""
    import yaml

    from hexpipe.stages.compare import CompareConfig, _jsonable, _sim_vs_real

    out, pairs = [], {}
    with tempfile.TemporaryDirectory(prefix="hexpipe-calib-cmp-") as tmp:
        pfile = Path(tmp) / "calibration.yaml"
        pfile.write_text(yaml.safe_dump({"params": _jsonable(params.to_dict())}))
        for label, p in (("before", None), ("after", str(pfile))):
            c = CompareConfig(log=str(cfg.holdout), out=tmp, terrain=cfg.terrain, seed=cfg.seed,
                              params=p, joint_map=cfg.joint_map, move_time_s=cfg.move_time_s)
            m, pair, _, _ = _sim_vs_real(c, {}, False, after_read=lambda x: x)
            pairs[label] = pair
            j = m.get("joints", {})
            out.append(_jsonable({"mean_joint_rmse_rad": j.get("mean_rmse_rad"),
                                  "max_joint_rmse_rad": j.get("max_rmse_rad"),
                                  "worst_joint": j.get("worst_joint"),
                                  "mean_joint_corr": j.get("mean_corr"), "diff": m.get("diff")}))
    return out[0], out[1], pairs


class _Progress:
    def __init__(self, enabled: bool, total: int) -> None:
        self.enabled, self.total, self._p = enabled, total, None

    def __enter__(self):
        if self.enabled:
            from rich.progress import Progress

            self._p = Progress(transient=True)
            self._p.start()
            self._task = self._p.add_task("calibrate: residual evaluations", total=None)
        return self

    def update(self, n: int) -> None:
        if self._p is not None:
            self._p.update(self._task, completed=n)

    def __exit__(self, *exc) -> None:
        if self._p is not None:
            self._p.stop()


def _write(out: Path, params, summary: dict, report: str, figs: dict[str, bytes]) -> None:
    import yaml

    from hexpipe import jsonio
    from hexpipe.atomic import write_bytes_atomic, write_text_atomic
    from hexpipe.config import to_dict

    try:
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "calibration.yaml", yaml.safe_dump(to_dict(
            {"name": "calibration", "source": "hexpipe calibrate", "params": params.to_dict()}),
            sort_keys=False))
        write_text_atomic(out / "calibration.json", jsonio.dumps(_jsonable(summary), indent=2))
        write_text_atomic(out / "report.html", report)
        for name, data in figs.items():
            write_bytes_atomic(out / name, data)
    except OSError as exc:
        raise HexpipeError(f"cannot write to '{out}': {exc.strerror}; choose a writable --out") from None


def _jsonable(obj):
    from hexpipe.stages.compare import _jsonable as j

    return j(obj)
