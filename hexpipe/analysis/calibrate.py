"""System identification from robot logs: fit the simulator's physical parameters.

What is fitted (names for `--fit`; a group name picks all its members):

| name                      | PhysicalParams field                 | fitted as            |
|---------------------------|--------------------------------------|----------------------|
| kp_hip/kp_knee/kp_ankle   | kp_scale (per joint, by kind)        | log scale, 0.3 - 3   |
| damping_<kind>            | kind_damping_scale                   | log scale, 0.1 - 10  |
| armature_<kind>           | kind_armature_scale                  | log scale, 0.1 - 10  |
| frictionloss_<kind>       | kind_frictionloss_scale              | log scale, 0.05 - 20 |
| torso_mass                | torso_mass_scale                     | log scale, 0.5 - 2   |
| friction                  | friction (foot/ground sliding)       | log value, 0.1 - 2.5 |
| delay                     | action_latency_steps (+ delay_ms)    | discrete search      |

Method: a box-constrained nonlinear least squares (scipy `least_squares`, trust-region
reflective, i.e. a bounded Gauss-Newton / Levenberg-Marquardt) over short windows. Each residual
evaluation is one batched `mujoco.rollout` call over every window of every log; the Jacobian is
forward finite differences, all n+1 parameter vectors in one batched call. The delay is
searched over a grid of `delay_step_ms` before the fit and again at the fitted values.

Windows: a floating base diverges in long open-loop replays, so each window (default 1 s) is
re-initialised from the logged state at its start: joint angles and (derived) joint velocities,
torso attitude from the IMU (upright without one), torso set down so its lowest foot touches
z = 0, torso velocity zero. Candidate windows start every `window_s` from `skip_s` into a log,
must hold no gap and enough command motion (std of the commanded joints >= 0.01 rad); at most
`max_windows` per log are kept, spread evenly. The first `transient_s` of each window (where the
zero torso velocity is wrong) is left out of the residuals.

Residuals: joint positions (sigma 0.01 rad) and, with an IMU, the gyro (0.5 rad/s) and the
gravity direction in the torso frame (0.02, i.e. tilt; yaw drifts so it is not used).

Intervals: from the Jacobian at the solution, the window-cluster sandwich covariance
(`window_robust_sigma`: residuals may be correlated in any way inside a window, windows are
independent), 95 % = +- t(0.975, windows - 1) sigma in the fitted coordinate, mapped back to
the value; a direction the data do not constrain gives an infinite interval. A parameter is
frozen at nominal when it ends at a bound, its interval covers the nominal, or its half-width
exceeds 50 % of its value.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_KINDS, JOINT_NAMES

SIGMA_Q_RAD = 0.01
SIGMA_GYRO_RADPS = 0.5  # low weight: the unknown torso velocity at a window start dominates it
SIGMA_TILT = 0.1


@dataclass(frozen=True)
class ParamDef:
    name: str
    lo: float
    hi: float
    needs_imu: bool = False


PARAM_DEFS: tuple[ParamDef, ...] = (
    *(ParamDef(f"kp_{k}", 0.3, 3.0) for k in JOINT_KINDS),
    *(ParamDef(f"damping_{k}", 0.1, 10.0) for k in JOINT_KINDS),
    *(ParamDef(f"armature_{k}", 0.1, 10.0) for k in JOINT_KINDS),
    *(ParamDef(f"frictionloss_{k}", 0.05, 20.0) for k in JOINT_KINDS),
    ParamDef("torso_mass", 0.5, 2.0, needs_imu=True),
    ParamDef("friction", 0.1, 2.5, needs_imu=True),
)
DEFS = {d.name: d for d in PARAM_DEFS}
GROUPS = {"kp": [f"kp_{k}" for k in JOINT_KINDS],
          "damping": [f"damping_{k}" for k in JOINT_KINDS],
          "armature": [f"armature_{k}" for k in JOINT_KINDS],
          "frictionloss": [f"frictionloss_{k}" for k in JOINT_KINDS]}
ALL_NAMES = [d.name for d in PARAM_DEFS] + ["delay"]


def parse_fit(text: str | None) -> list[str]:
    """`--fit kp,torso_mass,delay` -> parameter names (default: everything)."""
    if text is None or text.strip() in ("", "all"):
        return list(ALL_NAMES)
    out: list[str] = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        names = GROUPS.get(item, [item])
        for n in names:
            if n not in ALL_NAMES:
                allowed = ", ".join(list(GROUPS) + ALL_NAMES)
                raise HexpipeError(f"--fit: unknown parameter '{item}'; allowed: {allowed}")
            if n not in out:
                out.append(n)
    if not out:
        raise HexpipeError("--fit is empty; name at least one parameter (or 'all')")
    return out


def to_params(values: dict[str, float], delay_steps: int = 0, nominal_friction=None):
    """PhysicalParams from fitted values {name: scale or value} (missing: nominal)."""
    from hexpipe.sim.params import PhysicalParams

    def kind3(prefix):
        return tuple(float(values.get(f"{prefix}_{k}", 1.0)) for k in JOINT_KINDS)

    kp = kind3("kp")
    friction = values.get("friction", nominal_friction)
    return PhysicalParams(
        friction=None if friction is None else float(friction),
        torso_mass_scale=float(values.get("torso_mass", 1.0)),
        kp_scale=tuple(kp[j % 3] for j in range(len(JOINT_NAMES))),
        kind_damping_scale=kind3("damping"), kind_armature_scale=kind3("armature"),
        kind_frictionloss_scale=kind3("frictionloss"),
        action_latency_steps=int(delay_steps))


# ---- data -------------------------------------------------------------------------------------
@dataclass
class LogData:
    """One cleaned log on its uniform grid."""

    path: str
    t_s: np.ndarray
    valid: np.ndarray
    joint_pos: np.ndarray  # (N, 18)
    joint_vel: np.ndarray  # (N, 18) derived from positions where the log has none
    quat: np.ndarray | None  # (N, 4) IMU attitude (None: no IMU)
    gyro: np.ndarray | None  # (N, 3)
    commands: object  # hexpipe.analysis.prepare.CommandSchedule
    tick_s: float  # command period
    move_time_s: float
    issues: list = field(default_factory=list)
    info: dict = field(default_factory=dict)
    # per joint (read times [s] on t_s's clock, positions): the log's own readings when it
    # carries per-joint read stamps (round-robin bus); residuals are taken at those times
    readings: list | None = None

    @property
    def has_imu(self) -> bool:
        return self.quat is not None


def prepare_for_calibration(log, model_dt_s: float, move_time_s: float) -> LogData:
    """A RobotLog -> LogData with compare's cleaning; a log without IMU keeps joints only."""
    from hexpipe.analysis import prepare as P

    if log.commands is None or len(log.commands.t_s) < 2:
        raise HexpipeError(f"{log.path} has no joint command topic; calibration needs the "
                           "commands that drove the robot (record /joint_commands)")
    if log.imu is not None:
        pl = P.prepare_log(log, model_dt_s=model_dt_s)
        tr = pl.traj
        quat, gyro = tr.quat_wxyz, tr.ang_vel_body_radps
        t, valid, jp, jv, sched, issues = (pl.t_s, pl.valid, tr.joint_pos_rad,
                                           tr.joint_vel_radps, pl.commands, pl.issues)
        readings = pl.joint_readings
    else:
        issues: list = []
        origin = P._origin_ns(log)
        joints = P._joint_stream(log.joints, issues, origin)
        cmd = P.clean_stream(log.commands.topic, P._rel_s(log.commands, origin),
                             {"position": log.commands.position}, issues)
        P.fill_missing_joints(cmd, "position", issues)
        t = P.choose_grid([joints.t_s[0], cmd.t_s[0]], [joints.t_s[-1], cmd.t_s[-1]],
                          [joints.rate_hz], model_dt_s, None)
        valid = P.gap_mask(t, joints.gaps)
        jp = P.resample(joints.t_s, joints.values["position"], t)
        jv = P.resample(joints.t_s, joints.values["velocity"], t)
        sched = P.CommandSchedule(cmd.t_s, cmd.values["position"], "commands", cmd.topic)
        quat = gyro = None
        readings = P.joint_readings(log, origin)
        if readings is not None:
            jp, jv = P.resample_readings(readings, t)
    dts = np.diff(sched.t_s)
    tick = float(np.median(dts[dts > 0])) if np.any(dts > 0) else 0.02
    return LogData(str(log.path), t, valid, jp, jv, quat, gyro, sched, tick, move_time_s, issues,
                   {"duration_s": float(t[-1] - t[0]), "has_imu": quat is not None,
                    "grid_hz": 1.0 / float(t[1] - t[0]), "command_period_s": tick,
                    "joint_read_stamps": readings is not None}, readings)


@dataclass
class Window:
    log: int
    i0: int  # grid index of the start
    n: int  # grid samples (including the start)


def choose_windows(logs: list[LogData], window_s: float, max_windows: int, skip_s: float = 1.0,
                   min_cmd_std_rad: float = 0.01) -> list[Window]:
    out: list[Window] = []
    for li, lg in enumerate(logs):
        dt = float(lg.t_s[1] - lg.t_s[0])
        n = int(round(window_s / dt)) + 1
        start = int(round(skip_s / dt))
        cands = []
        from hexpipe.analysis.replay import control_schedule  # noqa: F401 (same convention)

        for i0 in range(start, len(lg.t_s) - n, n - 1):
            if not lg.valid[i0:i0 + n].all():
                continue
            t0, t1 = lg.t_s[i0], lg.t_s[i0 + n - 1]
            sel = (lg.commands.t_s >= t0) & (lg.commands.t_s <= t1)
            if sel.sum() < 2 or float(np.std(lg.commands.q_rad[sel], axis=0).max()) < min_cmd_std_rad:
                continue
            cands.append(i0)
        if not cands:
            dur = float(lg.t_s[-1] - lg.t_s[0])
            raise HexpipeError(f"{lg.path}: no usable {window_s:g} s window (log {dur:.1f} s, "
                               f"first {skip_s:g} s skipped; windows need no gaps and commanded "
                               "motion); record a longer log or pass a shorter --window-s")
        if len(cands) > max_windows:
            pick = np.linspace(0, len(cands) - 1, max_windows).round().astype(int)
            cands = [cands[k] for k in sorted(set(pick.tolist()))]
        out += [Window(li, i0, n) for i0 in cands]
    return out


# ---- the simulator over windows ---------------------------------------------------------------
class WindowSim:
    """Batched rollouts of every window for many parameter sets."""

    def __init__(self, model, logs: list[LogData], windows: list[Window], threads: int = 2,
                 transient_s: float = 0.1) -> None:
        import mujoco

        from hexpipe.analysis.replay import _ModelIndex
        from hexpipe.sim.randomization import NominalModel

        self.model, self.logs, self.windows = model, logs, windows
        self.ix = _ModelIndex(model)
        self.nominal = NominalModel(model)
        self.dt = float(model.opt.timestep)
        self.spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.datas = [mujoco.MjData(model) for _ in range(max(1, threads))]
        self.transient_s = transient_s
        self.k = []  # physics steps per grid sample, per log
        for lg in logs:
            k = round(float(lg.t_s[1] - lg.t_s[0]) / self.dt)
            if k < 1 or abs(k * self.dt - float(lg.t_s[1] - lg.t_s[0])) > 1e-6:
                raise HexpipeError(f"{lg.path}: grid step is not a whole number of sim steps")
            self.k.append(k)
        self.nstep = max((w.n - 1) * self.k[w.log] for w in windows)
        self._foot_geoms = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{n.rsplit('_', 1)[0]}_foot_geom")
                            for n in JOINT_NAMES[::3]]
        # the feet win contacts (priority 1): their friction is the model's ground friction
        self.nominal_friction = float(model.geom_friction[self._foot_geoms[0], 0])
        self.init_states = np.stack([self._init_state(w) for w in windows])
        self.joint_samples = [self._joint_samples(w) for w in windows]
        self.stats = {"rollouts": 0, "rollout_s": 0.0, "steps": 0}
        self._models: dict = {}

    def _joint_samples(self, w: Window) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where window `w`'s joint residuals are taken: (rollout step index, joint, logged
        angle). Without read stamps: every joint at every grid sample after the transient.
        With them: each reading at its own read time, against the state of the last physics
        step at or before it (what the sim's bus model samples, `hexpipe.sim.robot`)."""
        lg, k = self.logs[w.log], self.k[w.log]
        grid_dt = float(lg.t_s[1] - lg.t_s[0])
        skip = max(1, int(round(self.transient_s / grid_dt)))
        if lg.readings is None:
            idx = np.arange(skip, w.n)
            steps = np.repeat(idx * k - 1, 18)
            joints = np.tile(np.arange(18), len(idx))
            return steps, joints, lg.joint_pos[w.i0 + idx].ravel()
        t0 = float(lg.t_s[w.i0])
        last = (w.n - 1) * k  # physics steps in the window
        steps, joints, ref = [], [], []
        for j, (t, q) in enumerate(lg.readings):
            m = np.floor((t - t0) / self.dt + 1e-6).astype(np.int64)
            sel = (m >= skip * k) & (m <= last)
            steps.append(m[sel] - 1)  # rollout row m-1: the state after m steps
            joints.append(np.full(int(sel.sum()), j))
            ref.append(q[sel])
        steps, joints, ref = (np.concatenate(a) for a in (steps, joints, ref))
        order = np.lexsort((joints, steps))
        return steps[order], joints[order], ref[order]

    def _init_state(self, w: Window) -> np.ndarray:
        import mujoco

        from hexpipe.analysis.signals import quat_normalize

        m, d, lg, ix = self.model, self.datas[0], self.logs[w.log], self.ix
        self.nominal.restore(m)
        if ix.key >= 0:
            mujoco.mj_resetDataKeyframe(m, d, ix.key)
        else:
            mujoco.mj_resetData(m, d)
        d.qpos[0:3] = 0.0
        d.qpos[3:7] = quat_normalize(lg.quat[w.i0])[0] if lg.has_imu else (1.0, 0, 0, 0)
        d.qpos[ix.qadr] = lg.joint_pos[w.i0]
        d.qvel[:] = 0.0
        d.qvel[ix.vadr] = lg.joint_vel[w.i0]
        if lg.has_imu:
            d.qvel[3:6] = lg.gyro[w.i0]
        mujoco.mj_kinematics(m, d)
        r = m.geom_size[self._foot_geoms, 0]
        low = float(np.min(d.geom_xpos[self._foot_geoms, 2] - r))
        d.qpos[2] = -low + 1e-4
        d.ctrl[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        st = np.empty(mujoco.mj_stateSize(m, self.spec))
        mujoco.mj_getState(m, d, st, self.spec)
        return st

    def controls(self, delay_s: float) -> np.ndarray:
        """(W, nstep, nu) controls of every window with the commands delayed by `delay_s`."""
        from hexpipe.analysis.prepare import CommandSchedule
        from hexpipe.analysis.replay import control_schedule

        m, ix = self.model, self.ix
        lo, hi = m.actuator_ctrlrange[ix.act, 0], m.actuator_ctrlrange[ix.act, 1]
        out = np.zeros((len(self.windows), self.nstep, m.nu))
        for wi, w in enumerate(self.windows):
            lg = self.logs[w.log]
            t0 = float(lg.t_s[w.i0])
            n = (w.n - 1) * self.k[w.log]
            sched = CommandSchedule(lg.commands.t_s + delay_s - t0, lg.commands.q_rad, "commands",
                                    lg.commands.topic)
            c = control_schedule(np.arange(self.nstep) * self.dt, self.dt, sched,
                                 lg.joint_pos[w.i0], lg.move_time_s)
            out[wi][:, ix.act] = np.clip(c, lo, hi)
            out[wi, n:] = out[wi, n - 1]
        return out

    def model_for(self, params):
        """A model copy with `params` applied (cached by value)."""
        from hexpipe.sim.randomization import apply_params

        key = repr(params)
        mm = self._models.get(key)
        if mm is None:
            import copy

            mm = copy.copy(self.model)
            apply_params(mm, params, self.nominal)
            if len(self._models) > 256:
                self._models.clear()
            self._models[key] = mm
        return mm

    def simulate(self, param_sets: list, controls: list[np.ndarray], chunk: int = 192):
        """Roll every window for each (params, controls); returns per set (qj, gyro, grav):
        arrays (W, nstep, ...) of joint angles, gyro and body-frame up vector after each step.
        Rollouts go `chunk` at a time (memory: chunk x nstep x state)."""
        from mujoco import rollout

        models, init, ctrl = [], [], []
        for p, c in zip(param_sets, controls):
            mm = self.model_for(p)
            models += [mm] * len(self.windows)
            init.append(self.init_states)
            ctrl.append(c)
        init = np.concatenate(init)
        ctrl = np.concatenate(ctrl)
        ix = self.ix
        qj = np.empty((len(models), self.nstep, 18))
        gyro = np.empty((len(models), self.nstep, 3))
        quat = np.empty((len(models), self.nstep, 4))
        t = time.perf_counter()
        for a in range(0, len(models), chunk):
            b = min(a + chunk, len(models))
            datas = self.datas if b - a >= len(self.datas) else self.datas[:1]
            states, sens = rollout.rollout(models[a:b], datas, init[a:b], ctrl[a:b])
            qj[a:b] = states[:, :, 1 + ix.qadr]
            gyro[a:b] = sens[:, :, ix.gyro]
            quat[a:b] = sens[:, :, ix.quat]
            del states, sens
        self.stats["rollout_s"] += time.perf_counter() - t
        self.stats["rollouts"] += len(models)
        self.stats["steps"] += len(models) * self.nstep
        grav = _gravity_body(quat)
        W = len(self.windows)
        return [(qj[s * W:(s + 1) * W], gyro[s * W:(s + 1) * W], grav[s * W:(s + 1) * W])
                for s in range(len(param_sets))]

    def residuals(self, sim, joints_only: bool) -> np.ndarray:
        """One residual vector from `simulate`'s output for one parameter set."""
        qj, gyro, grav = sim
        parts = []
        for wi, w in enumerate(self.windows):
            lg, k = self.logs[w.log], self.k[w.log]
            skip = max(1, int(round(self.transient_s / float(lg.t_s[1] - lg.t_s[0]))))
            idx = np.arange(skip, w.n)
            steps = idx * k - 1  # state after step idx*k
            js, jj, jref = self.joint_samples[wi]
            parts.append((qj[wi, js, jj] - jref) / SIGMA_Q_RAD)
            if lg.has_imu and not joints_only:
                parts.append(((gyro[wi, steps] - lg.gyro[w.i0 + idx]) / SIGMA_GYRO_RADPS).ravel())
                g_ref = _gravity_body(lg.quat[w.i0 + idx])
                parts.append(((grav[wi, steps, :2] - g_ref[:, :2]) / SIGMA_TILT).ravel())
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 1e3)

    def residual_blocks(self, joints_only: bool) -> list[int]:
        """Length of each window's part of `residuals` (the windows' residuals are
        concatenated in window order)."""
        out = []
        for wi, w in enumerate(self.windows):
            lg = self.logs[w.log]
            n = len(self.joint_samples[wi][0])
            if lg.has_imu and not joints_only:
                skip = max(1, int(round(self.transient_s / float(lg.t_s[1] - lg.t_s[0]))))
                n += (w.n - skip) * 5  # gyro 3 + tilt 2 per grid sample
            out.append(n)
        return out

    def joint_rmse(self, sim) -> np.ndarray:
        """Per joint RMSE [rad] over the windows (after the transient)."""
        qj = sim[0]
        se, cnt = np.zeros(18), np.zeros(18)
        for wi in range(len(self.windows)):
            js, jj, jref = self.joint_samples[wi]
            e = qj[wi, js, jj] - jref
            ok = np.isfinite(e)
            np.add.at(se, jj[ok], e[ok] ** 2)
            np.add.at(cnt, jj[ok], 1.0)
        return np.sqrt(se / np.maximum(cnt, 1.0))


def independent_sigma(J: np.ndarray, r: np.ndarray, rel_tol: float = 1e-9) -> np.ndarray:
    """The classic s^2 (J^T J)^-1 standard errors (every residual independent); an
    unconstrained direction gives inf."""
    J, r = np.asarray(J, dtype=np.float64), np.asarray(r, dtype=np.float64)
    s2 = float(np.sum(r ** 2)) / max(len(r) - J.shape[1], 1)
    lam, V = np.linalg.eigh(J.T @ J)
    good = lam > rel_tol * max(float(lam.max()), 1e-300)
    sig = np.sqrt(np.clip(np.diag(s2 * (V[:, good] / lam[good]) @ V[:, good].T), 0, None))
    if (~good).any():
        sig[(np.abs(V[:, ~good]) > 1e-6).any(axis=1)] = np.inf
    return sig


def window_robust_sigma(J: np.ndarray, r: np.ndarray, blocks: list[int],
                        rel_tol: float = 1e-9) -> tuple[np.ndarray, float]:
    """Standard errors of the fitted coordinates that allow any correlation inside a window
    (the cluster-robust "sandwich" covariance, windows as the clusters), and the two-sided
    95 % quantile to scale them with (Student t with windows - 1 degrees of freedom).

    The residuals of one window are strongly correlated in time (a servo lag or a wrong mass
    shows in every sample of it), so the classic s^2 (J^T J)^-1, which counts every sample as
    independent, is far too narrow. Windows are re-initialised from the log, so they are
    treated as independent of each other:
        cov = G / (G - 1) A^-1 (sum_w J_w^T r_w r_w^T J_w) A^-1,   A = J^T J.
    A direction the data do not constrain (an eigenvalue of A below `rel_tol` of the largest)
    gives an infinite error to every parameter with weight on it; fewer than 2 windows: inf.
    """
    J = np.asarray(J, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    p = J.shape[1]
    edges = np.concatenate([[0], np.cumsum(blocks)]).astype(int)
    G = len(blocks)
    if edges[-1] != len(r) or G < 2 or not np.all(np.isfinite(J)):
        return np.full(p, np.inf), float("inf")
    from scipy.stats import t as student_t

    A = J.T @ J
    lam, V = np.linalg.eigh(A)
    good = lam > rel_tol * max(float(lam.max()), 1e-300)
    A_inv = (V[:, good] / lam[good]) @ V[:, good].T
    scores = np.stack([J[a:b].T @ r[a:b] for a, b in zip(edges[:-1], edges[1:])])
    meat = scores.T @ scores
    cov = (G / (G - 1)) * A_inv @ meat @ A_inv
    sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    unconstrained = (np.abs(V[:, ~good]) > 1e-6).any(axis=1) if (~good).any() else np.zeros(p, bool)
    sig[unconstrained] = np.inf
    return sig, float(student_t.ppf(0.975, G - 1))


def _gravity_body(quat: np.ndarray) -> np.ndarray:
    """World up (0, 0, 1) in the body frame for quaternions (..., 4) wxyz."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # third row of R (body->world) = R^T e_z
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)


# ---- the fit ----------------------------------------------------------------------------------
@dataclass
class FitResult:
    values: dict  # name -> fitted value (scale or friction)
    delay_s: float
    delay_steps: int
    params: object  # PhysicalParams (frozen ones at nominal)
    table: dict  # name -> {value, nominal, ci95, frozen, reason, fitted}
    cost_before: float
    cost_after: float
    rmse_before: np.ndarray
    rmse_after: np.ndarray
    timing: dict
    nfev: int
    notes: list


def fit(ws: WindowSim, names: list[str], *, delay_max_s: float = 0.08, delay_step_s: float = 0.004,
        max_nfev: int = 20, progress=None, seed: int = 0,
        n_search_max: int = 128, restarts: int = 3) -> FitResult:
    """Fit `names` (see module docstring) over the windows of `ws`."""
    from scipy.optimize import least_squares

    has_imu = all(lg.has_imu for lg in ws.logs)
    notes: list[str] = []
    cont = [n for n in names if n != "delay"]
    frozen_why: dict[str, str] = {}
    if not has_imu:
        for n in [n for n in cont if DEFS[n].needs_imu]:
            frozen_why[n] = "no IMU in the logs: fits joint parameters only"
            cont.remove(n)
        notes.append("a log has no IMU: joint parameters only (torso_mass and friction kept at "
                     "nominal)")
    joints_only = not has_imu
    nominal_fric = ws.nominal_friction
    nominal_val = {n: (nominal_fric if n == "friction" else 1.0) for n in DEFS}
    tick = float(np.median([lg.tick_s for lg in ws.logs]))
    timing = {"rollouts_s": 0.0, "jacobian_s": 0.0, "search_s": 0.0}
    n_ctrl_cache: dict[float, np.ndarray] = {}

    def ctrl(delay_s):
        key = round(delay_s, 6)
        if key not in n_ctrl_cache:
            n_ctrl_cache[key] = ws.controls(delay_s)
        return n_ctrl_cache[key]

    def values_of(x):
        v = dict(nominal_val)
        v.update({n: float(np.exp(xi)) for n, xi in zip(cont, x)})
        return v

    def params_of(x, delay_s):
        return to_params(values_of(x), int(round(delay_s / tick)), nominal_fric)

    def search_delay(x):
        cands = np.arange(0.0, delay_max_s + 1e-9, delay_step_s)
        t = time.perf_counter()
        sims = ws.simulate([params_of(x, 0.0)] * len(cands), [ctrl(c) for c in cands])
        # (params_of(x, 0.0): the latency in the set is only what is written out)
        timing["rollouts_s"] += time.perf_counter() - t
        costs = [float(np.sum(ws.residuals(s, joints_only) ** 2)) for s in sims]
        return float(cands[int(np.argmin(costs))]), costs

    x0 = np.zeros(len(cont))
    lo = np.array([np.log(DEFS[n].lo) for n in cont])
    hi = np.array([np.log(DEFS[n].hi) for n in cont])
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9) if len(cont) else x0
    delay_s = 0.0
    t = time.perf_counter()
    sim0 = ws.simulate([params_of(x0, 0.0)], [ctrl(0.0)])[0]
    timing["rollouts_s"] += time.perf_counter() - t
    r0 = ws.residuals(sim0, joints_only)
    cost_before = float(np.sum(r0 ** 2))
    rmse_before = ws.joint_rmse(sim0)
    h = 0.1  # [log] forward difference step: contacts make smaller steps noisy (a secant)
    nfev = [0]

    def fun(x):
        t = time.perf_counter()
        s = ws.simulate([params_of(x, delay_s)], [ctrl(delay_s)])[0]
        timing["rollouts_s"] += time.perf_counter() - t
        nfev[0] += 1
        if progress:
            progress(nfev[0])
        return ws.residuals(s, joints_only)

    def jac(x):
        t = time.perf_counter()
        xs = [x] + [x + h * np.eye(len(x))[i] for i in range(len(x))]
        sims = ws.simulate([params_of(xi, delay_s) for xi in xs], [ctrl(delay_s)] * len(xs))
        rs = [ws.residuals(s, joints_only) for s in sims]
        timing["jacobian_s"] += time.perf_counter() - t
        return np.stack([(r - rs[0]) / h for r in rs[1:]], axis=1)

    def solve(x, d):
        nonlocal delay_s
        delay_s = d
        if not cont:
            return x, None, float(np.sum(fun(x) ** 2))
        sol = least_squares(fun, x, jac=jac, bounds=(lo, hi), method="trf", x_scale=1.0,
                            max_nfev=max_nfev, xtol=1e-3, ftol=1e-3)
        return sol.x, sol.jac, 2.0 * float(sol.cost)

    def cost_many(X, d):
        t = time.perf_counter()
        sims = ws.simulate([params_of(xi, d) for xi in X], [ctrl(d)] * len(X))
        timing["search_s"] = timing.get("search_s", 0.0) + time.perf_counter() - t
        return np.array([float(np.sum(ws.residuals(si, joints_only) ** 2)) for si in sims])

    def coordinate(x, d, spans=(0.2, 0.05), points=7):
        """One cycle of 1-D grid searches per parameter (the residual is rough at small
        scales: contacts; this walks out of the shallow local minima LM stops in)."""
        x = x.copy()
        for span in spans:
            for i in range(len(x)):
                X = np.tile(x, (points, 1))
                X[:, i] = np.clip(x[i] + np.linspace(-span, span, points), lo[i], hi[i])
                c = cost_many(X, d)
                x = X[int(np.argmin(c))]
        return x

    # 1. Global start: a Sobol sample of the box (narrowed to the plausible part) jointly with
    # the delay in whole command ticks (a softer servo lags like a delay: they trade off).
    ticks = np.arange(0.0, delay_max_s + 1e-9, tick) if "delay" in names else np.array([0.0])
    x, delay_s = x0, 0.0
    if cont or len(ticks) > 1:
        from scipy.stats import qmc

        n_search = 2 ** int(np.ceil(np.log2(min(max(16 * (len(cont) + 1), 32), n_search_max))))
        S = qmc.Sobol(len(cont) + 1, seed=seed).random(n_search)
        slo = np.maximum(lo, np.log(0.5))
        shi = np.minimum(hi, np.log(1.6))
        X = np.vstack([x0, slo + S[:, :-1] * (shi - slo)])
        D = np.concatenate([[0], np.minimum((S[:, -1] * len(ticks)).astype(int), len(ticks) - 1)])
        costs = np.full(len(X), np.inf)
        for di, d in enumerate(ticks):
            sel = np.flatnonzero(D == di)
            if len(sel):
                costs[sel] = cost_many(X[sel], float(d))
        starts = [(X[k], float(ticks[D[k]])) for k in np.argsort(costs)[:max(1, restarts)]]
    else:
        starts = [(x0, 0.0)]
    # 2. LM from each of the best starts; the best one gets 3. a coordinate polish.
    # 4. fine delay search, LM again (intervals).
    J = None
    if cont:
        best = None
        for xs, ds in starts:
            xs, _, c = solve(xs, ds)
            if best is None or c < best[0]:
                best = (c, xs, ds)
        _, x, delay_s = best
        x = coordinate(x, delay_s)
    else:
        x, delay_s = starts[0]
    if "delay" in names:
        fine, _ = search_delay(x)
        if abs(fine - delay_s) > 1e-9 and cont:
            x = coordinate(x, fine, spans=(0.05,))
        delay_s = fine
    if cont:
        x, J, _ = solve(x, delay_s)
    if cont and J is None:
        J = jac(x)
    r = fun(x)

    table: dict = {}
    final = dict(nominal_val)
    if cont:
        sig_iid = independent_sigma(J, r)  # the classic one, for comparison
        if len(ws.windows) >= 2:
            sig, quantile = window_robust_sigma(J, r, ws.residual_blocks(joints_only))
            notes.append(f"95 % intervals: window-cluster sandwich over {len(ws.windows)} "
                         f"windows (t quantile {quantile:.2f}), median "
                         f"{np.nanmedian(sig / np.maximum(sig_iid, 1e-300)):.1f}x the width of "
                         "intervals that assume independent residuals")
        else:
            sig, quantile = sig_iid, 1.96
            notes.append("one window: the 95 % intervals assume independent residuals and are "
                         "too narrow; give more windows (a longer log, --max-windows)")
        for i, n in enumerate(cont):
            v = float(np.exp(x[i]))
            with np.errstate(over="ignore"):
                lo_v = float(np.exp(x[i] - quantile * sig[i]))
                hi_v = float(np.exp(x[i] + quantile * sig[i]))
            nom = nominal_val[n]
            reason = None
            if x[i] - lo[i] < 1e-3 or hi[i] - x[i] < 1e-3:
                reason = "at a bound of its range"
            elif lo_v <= nom <= hi_v:
                reason = "95 % interval covers the nominal"
            elif (hi_v - lo_v) / 2 > 0.5 * v:
                reason = "interval half-width above 50 % of the value"
            table[n] = {"value": v, "nominal": nom, "ci95": [lo_v, hi_v], "frozen": reason is not None,
                        "reason": reason, "fitted": True,
                        "ci95_independent": [float(np.exp(x[i] - 1.96 * sig_iid[i])),
                                             float(np.exp(x[i] + 1.96 * sig_iid[i]))]}
            final[n] = nom if reason else v
    for n, why in frozen_why.items():
        table[n] = {"value": nominal_val[n], "nominal": nominal_val[n], "ci95": None,
                    "frozen": True, "reason": why, "fitted": False}
    steps = int(round(delay_s / tick))
    if "delay" in names:
        table["delay"] = {"value": delay_s * 1e3, "unit": "ms", "nominal": 0.0,
                          "ci95": [max(delay_s - delay_step_s, 0) * 1e3, (delay_s + delay_step_s) * 1e3],
                          "frozen": False, "reason": None, "fitted": True,
                          "action_latency_steps": steps, "command_period_ms": tick * 1e3}
    if final.get("friction") == nominal_fric:
        final.pop("friction")  # nominal: leave the model's own friction (None)
    params = to_params(final, steps, None)
    simf = ws.simulate([params], [ctrl(delay_s)])[0]
    return FitResult(final, delay_s, steps, params, table, cost_before,
                     float(np.sum(ws.residuals(simf, joints_only) ** 2)), rmse_before,
                     ws.joint_rmse(simf), timing, nfev[0], notes)


# ---- what the report draws --------------------------------------------------------------------
def window_traces(ws: WindowSim, sims: dict) -> list[dict]:
    """Per window, what the report's overlays draw: {"log", "t0_s", "t_s" (log time of each grid
    sample after the start), "q": {label: (n, 18)}, "gyro": {label: (n, 3)} or None,
    "tilt": {label: (n, 2)} or None}; `sims` maps a label ("before", "after") to one output of
    `ws.simulate`. The log's own samples are under the label "log"."""
    out = []
    for wi, w in enumerate(ws.windows):
        lg, k = ws.logs[w.log], ws.k[w.log]
        idx = np.arange(1, w.n)
        steps = idx * k - 1
        rows = w.i0 + idx
        q = {"log": lg.joint_pos[rows]}
        q.update({name: s[0][wi, steps] for name, s in sims.items()})
        gyro = tilt = None
        if lg.has_imu:
            gyro = {"log": lg.gyro[rows]}
            gyro.update({name: s[1][wi, steps] for name, s in sims.items()})
            tilt = {"log": _gravity_body(lg.quat[rows])[:, :2]}
            tilt.update({name: s[2][wi, steps, :2] for name, s in sims.items()})
        out.append({"log": lg.path, "t0_s": float(lg.t_s[w.i0]), "t_s": lg.t_s[rows],
                    "q": q, "gyro": gyro, "tilt": tilt})
    return out


def attribution(ws: WindowSim, res: FitResult) -> dict[str, float]:
    """How much of the fit's cost drop each calibrated parameter explains on its own: the
    fraction (cost_before - cost with only that parameter at its calibrated value, the rest at
    nominal) / (cost_before - cost_after). One batched rollout of every moved parameter.
    Parameters are not additive, so the fractions need not sum to 1."""
    from hexpipe.sim.params import PhysicalParams

    joints_only = not all(lg.has_imu for lg in ws.logs)
    drop = res.cost_before - res.cost_after
    moved = [n for n, p in res.table.items()
             if not p["frozen"] and n != "delay" and p["value"] != p["nominal"]]
    delay_moved = res.delay_s > 0
    if drop <= 0 or not (moved or delay_moved):
        return {}
    sets, ctrls, names = [], [], []
    c0 = ws.controls(0.0)
    for n in moved:
        sets.append(to_params({n: res.values[n]}, 0, None))
        ctrls.append(c0)
        names.append(n)
    if delay_moved:
        sets.append(PhysicalParams())
        ctrls.append(ws.controls(res.delay_s))
        names.append("delay")
    sims = ws.simulate(sets, ctrls)
    out = {}
    for n, s in zip(names, sims):
        c = float(np.sum(ws.residuals(s, joints_only) ** 2))
        out[n] = (res.cost_before - c) / drop
    return out
