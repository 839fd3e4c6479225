"""The 18-oscillator Hopf CPG of the paper (eqs. 1-7), integrated with fixed-step RK4.

Network (section 2.2, figure 1). One oscillator per joint, in JOINT_NAMES order (index
3 * leg + joint). The six hip oscillators are fully and bidirectionally coupled (every hip
drives every other hip through the rotation by their target phase difference, eq. 3); inside a
leg the hip drives the knee and the knee drives the ankle (unidirectional, phase difference 0).

Oscillator (eqs. 4, 5), z = u + i v:
    z' = sigma (R^2 - |z|^2) z + i 2 pi omega(v) z + coupling
    omega = N / (120 (1 - eps)) while v >= 0 (swing),  N / (120 eps) while v < 0 (stance)
so the period is 60 / N s with a fraction eps of it in stance.

How it is integrated, and the two places we differ from the paper on purpose:

1. Gait-phase frame. Eq. 5's angle theta advances non-uniformly in time, so a constant angle
   difference between two legs cannot hold when eps != 1/2: one leg turns fast (swing) while
   the other turns slowly (stance). Coupling the angles as eq. 3 literally says then fights the
   limit cycle all the time; we measured (lambda = 1, sigma = 10) a wave gait whose period
   came out 24 % short and whose stance fraction was 0.59 instead of 0.83. We therefore
   integrate every oscillator in its gait phase s (``phase_warp.py``), in which eq. 5's
   oscillator is exactly a uniform Hopf oscillator zeta = r e^{i s} turning at 2 pi N / 60:
       zeta' = sigma (R^2 - |zeta|^2) zeta + i 2 pi (N / 60) zeta
               + sum_j lambda_ij (Rot(phi_ij) zeta_j - zeta_i)
   and report the paper-frame state u + i v = r e^{i theta(s)}. Uncoupled, this is eqs. 4-5
   by a change of variables (same radius dynamics, same switching on the sign of v, same
   period and stance fraction); coupled, the rotation matrices of eq. 3 act on phases that are
   time fractions of the period, which is what a gait's phase differences mean. For the
   tripod (eps = 1/2) the two frames are identical.
2. Diffusive coupling. We add lambda (Rot(phi_ij) zeta_j - zeta_i) rather than eq. 4's
   lambda Rot(phi_ij) zeta_j: on the target pattern the coupling then vanishes, so the limit
   cycle keeps radius R and period 60 / N exactly. Eq. 4's additive form (``coupling_form=
   "additive"``) inflates the radius to sqrt(R^2 + 5 lambda / sigma) for the hips.

Transitions (eqs. 6, 7): after ``set_target_gait`` the phase differences, the duty cycle and
the nominal rate move from their current to their target values as
    p(t) = p+ + (p- - p+) exp(-kappa (t - t0)),
held constant inside each RK4 substep. Phase differences are interpolated through the legs'
target phases psi (LF fixed at 0), each taking the shorter way round, so every pairwise
phi_ij = psi_i - psi_j follows eq. 6 and the ring of differences stays closed throughout.

Numerics. With y = sqrt(sigma) zeta the network reads y' = i omega y + F(y), where
F(y) = A y - |y|^2 y and A = sigma R^2 I + coupling. F commutes with a global rotation
(F(e^{ia} y) = e^{ia} F(y)), so the rate term i omega y can be split off exactly: the state
after time T is e^{i omega T} times the flow of F. We integrate F with classic RK4 at
``cpg_dt_s`` (preallocated buffers, about 25 small numpy calls a substep) and then rotate by
the exact phase advance 2 pi N T / 60. The rate therefore costs no accuracy, the period is
60 / N to rounding error, and the gait's limit cycle is an equilibrium of F. When the state
sits on it (max |F(y)| below ``_ON_CYCLE_TOL`` sigma^1.5 R^3, checked on the first substep)
the RK4 substeps would return it unchanged, so ``step`` skips them and only rotates: that is
the normal case in a policy episode (the controller starts on the cycle, and rate commands
only rotate), and why a policy step costs microseconds. Random starts, ``set_state`` and
transitions run the full RK4 substeps until the residual is back under the tolerance. (The
skip would also hold the state at an unstable equilibrium of F, e.g. all oscillators at 0;
RK4 itself stays there too, and random starts never land on one.)

Gains: ``coupling_lambda`` couples every pair of hips, ``intra_lambda`` hip -> knee and
knee -> ankle (the paper names one lambda; a leg's joints lock faster with their own gain).
A transition ends (snaps to its target) once exp(-kappa (t - t0)) < 1e-6.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import asdict, dataclass

import numpy as np

from hexpipe.cpg.gaits import TWO_PI, Gait
from hexpipe.cpg.phase_warp import s_from_theta, theta_from_s, warp_table
from hexpipe.errors import HexpipeError

N_OSC = 18
N_LEGS = 6
DEFAULT_CPG_DT_S = 0.005  # [s] CPG integration step
_TRANSITION_DONE = 1e-6  # exp(-kappa (t - t0)) below this: snap to the target, done
_ON_CYCLE_TOL = 1e-11  # max |F(y)| / (sigma^1.5 R^3) below this: the state is on the cycle


@dataclass(frozen=True)
class CPGParams:
    """Parameters of the oscillator network (all defaults live here)."""

    sigma: float = 10.0  # convergence rate to the limit cycle [1/s per R^2]
    amplitude_R: float = 1.0  # limit-cycle radius R [-]
    coupling_lambda: float = 1.0  # hip-hip coupling gain lambda, per pair [1/s]
    kappa: float = 1.0  # gait transition rate of eqs. 6-7 [1/s]
    freq_form: str = "switch"  # "switch" (eq. 5) or "sigmoid" (eq. 2)
    sigmoid_a: float = 20.0  # sharpness a of eq. 2 [-], on v / |z|
    intra_lambda: float = 4.0  # hip->knee and knee->ankle coupling gain [1/s]
    coupling_form: str = "diffusive"  # "diffusive" (default, see docstring) or "additive"

    def __post_init__(self) -> None:
        for name in ("sigma", "amplitude_R", "kappa"):
            if not getattr(self, name) > 0.0:
                raise HexpipeError(f"CPG parameter {name} = {getattr(self, name)} must be > 0")
        for name in ("coupling_lambda", "intra_lambda", "sigmoid_a"):
            if not getattr(self, name) >= 0.0:
                raise HexpipeError(f"CPG parameter {name} = {getattr(self, name)} must be >= 0")
        if self.freq_form not in ("switch", "sigmoid"):
            raise HexpipeError(f"CPG freq_form {self.freq_form!r} is unknown; use 'switch' "
                               "(eq. 5) or 'sigmoid' (eq. 2)")
        if self.coupling_form not in ("diffusive", "additive"):
            raise HexpipeError(f"CPG coupling_form {self.coupling_form!r} is unknown; use "
                               "'diffusive' or 'additive'")

    def to_dict(self) -> dict:
        return asdict(self)


def _wrap_pi(x: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (x + np.pi) % TWO_PI - np.pi


DEFAULT_PARAMS = CPGParams()


class HopfCPG:
    """18 coupled Hopf oscillators; see the module docstring for the equations."""

    def __init__(self, gait: Gait, params: CPGParams = DEFAULT_PARAMS,
                 cpg_dt_s: float = DEFAULT_CPG_DT_S) -> None:
        if not cpg_dt_s > 0.0:
            raise HexpipeError(f"cpg_dt_s = {cpg_dt_s} must be > 0")
        self.params = params
        self.cpg_dt_s = float(cpg_dt_s)
        self._sqrt_sigma = math.sqrt(params.sigma)
        # Preallocated work buffers of the RK4 loop (complex, scaled state y).
        self._y = np.zeros(N_OSC, dtype=complex)
        self._K = np.zeros((4, N_OSC), dtype=complex)
        self._k = tuple(self._K[i] for i in range(4))
        self._tmp = np.zeros(N_OSC, dtype=complex)
        self._cub = np.zeros(N_OSC, dtype=complex)
        self._sq = np.zeros(N_OSC, dtype=complex)
        h = self.cpg_dt_s
        self._rk_weights = np.array([h / 6, h / 3, h / 3, h / 6], dtype=complex)
        self._h = np.complex128(h)
        self._h2 = np.complex128(0.5 * h)
        R = params.amplitude_R
        self._on_cycle_tol = _ON_CYCLE_TOL * params.sigma ** 1.5 * R ** 3
        self._A = self._static_matrix()
        self._set_gait_now(gait)
        self.reset()

    # ---- gait parameters -------------------------------------------------------------------
    def _set_gait_now(self, gait: Gait) -> None:
        self._uv_cache = None
        self._gait = gait
        self._psi = np.array(gait.leg_phases_rad())
        self._duty = gait.duty
        self._rate_nominal = gait.rate_cpm
        self._transition: tuple | None = None
        self._build_coupling()

    def _static_matrix(self) -> np.ndarray:
        """A without the hip-hip block: sigma R^2 on the diagonal, intra-leg couplings."""
        p = self.params
        A = np.zeros((N_OSC, N_OSC), dtype=complex)
        legs = np.arange(N_LEGS) * 3
        A[legs + 1, legs] = p.intra_lambda  # knee <- hip
        A[legs + 2, legs + 1] = p.intra_lambda  # ankle <- knee
        diffusive = p.coupling_form == "diffusive"
        diag = np.full(N_OSC, p.sigma * p.amplitude_R ** 2)
        diag[1::3] -= p.intra_lambda if diffusive else 0.0
        diag[2::3] -= p.intra_lambda if diffusive else 0.0
        np.fill_diagonal(A, diag)
        self._hip_diag = p.sigma * p.amplitude_R ** 2 - (
            (N_LEGS - 1) * p.coupling_lambda if diffusive else 0.0)
        return A

    def _build_coupling(self) -> None:
        """Write the hip-hip block of A (eq. 3) for the current phase pattern psi."""
        rot = np.exp(1j * self._psi)
        hips = np.outer(rot, rot.conj())  # e^{i (psi_a - psi_b)} = Rot(phi_ab)
        hips *= self.params.coupling_lambda
        np.fill_diagonal(hips, self._hip_diag)
        self._A[0::3, 0::3] = hips

    def set_target_gait(self, gait: Gait, immediate: bool = False) -> None:
        """Move smoothly to ``gait`` (eqs. 6-7, rate kappa), or switch at once if immediate."""
        self._uv_cache = None
        if immediate:
            self._set_gait_now(gait)
            return
        psi_from = self._psi.copy()
        psi_to = psi_from + _wrap_pi(np.array(gait.leg_phases_rad()) - psi_from)
        self._transition = (self._t_s, psi_from, psi_to, self._duty, gait.duty,
                            self._rate_nominal, gait.rate_cpm)
        self._gait = gait

    def _update_transition(self, t_s: float) -> None:
        """Set psi, eps and N to their eq. 6-7 values at time ``t_s``."""
        self._uv_cache = None
        t0, psi_a, psi_b, duty_a, duty_b, rate_a, rate_b = self._transition
        e = math.exp(-self.params.kappa * (t_s - t0))
        if e < _TRANSITION_DONE:
            self._set_gait_now(self._gait)
            return
        self._psi = psi_b + (psi_a - psi_b) * e
        self._duty = duty_b + (duty_a - duty_b) * e
        self._rate_nominal = rate_b + (rate_a - rate_b) * e
        self._build_coupling()

    # ---- state ---------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator | None = None, state: np.ndarray | None = None
              ) -> None:
        """Restart at t = 0 with the current target gait, without any transition.

        ``state`` (18, 2) [u, v] in the paper frame starts from that state; else ``rng`` draws
        u and v uniformly in [-1.5 R, 1.5 R]; else the network starts on its limit cycle with
        the target phase pattern (LF at swing onset).
        """
        self._uv_cache = None
        self._t_s = 0.0
        self._set_gait_now(self._gait)
        if state is not None:
            self.set_state(state)
        elif rng is not None:
            R = self.params.amplitude_R
            self.set_state(rng.uniform(-1.5 * R, 1.5 * R, size=(N_OSC, 2)))
        else:
            self.reset_on_cycle()

    def reset_on_cycle(self, phase_rad: float = 0.0) -> None:
        """Put every oscillator on the limit cycle at the target pattern, LF at gait phase
        ``phase_rad`` (0 = swing onset); knee and ankle in phase with their hip."""
        self._uv_cache = None
        s = np.repeat(self._psi, 3) + phase_rad
        self._y[:] = self._sqrt_sigma * self.params.amplitude_R * np.exp(1j * s)

    def scale_radius(self, fraction: float) -> None:
        """Shrink (or grow) every oscillator's radius by `fraction`, phases kept: e.g. a
        network at rest (radius ~0) that grows onto its limit cycle at rate sigma R^2."""
        self._uv_cache = None
        self._y *= float(fraction)

    def set_state(self, state: np.ndarray) -> None:
        """Set the oscillators from a paper-frame state (18, 2) [u, v]."""
        self._uv_cache = None
        st = np.asarray(state, dtype=float)
        if st.shape != (N_OSC, 2):
            raise HexpipeError(f"CPG state must have shape (18, 2) [u, v], got {st.shape}")
        z = st[:, 0] + 1j * st[:, 1]
        s = s_from_theta(np.angle(z) % TWO_PI, self._table())
        self._y[:] = self._sqrt_sigma * np.abs(z) * np.exp(1j * s)

    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """The s <-> theta table for the current duty cycle (cached)."""
        if getattr(self, "_table_duty", None) != self._duty:
            self._table_cache = warp_table(self._duty, self.params.freq_form,
                                           self.params.sigmoid_a)
            self._table_duty = self._duty
        return self._table_cache

    # ---- integration ---------------------------------------------------------------------
    def step(self, n_steps: int = 1, rate_cpm: float | None = None) -> None:
        """Advance ``n_steps`` substeps of cpg_dt_s at rate N = ``rate_cpm`` if given (else
        the gait's nominal rate, which moves during a transition)."""
        self._uv_cache = None
        if n_steps < 1:
            return
        k1 = self._k[0]
        turns = 0.0  # phase advance over the substeps [cycles]
        if self._transition is None:
            rate = self._rate_nominal if rate_cpm is None else rate_cpm
            turns = rate / 60.0 * self.cpg_dt_s * n_steps
            self._deriv(self._y, k1)
            if np.abs(k1).max() > self._on_cycle_tol:  # else on the cycle: RK4 is a no-op
                self._rk4(have_k1=True)
                for _ in range(n_steps - 1):
                    self._rk4()
        else:
            for i in range(n_steps):
                self._update_transition(self._t_s + i * self.cpg_dt_s)
                rate = self._rate_nominal if rate_cpm is None else rate_cpm
                turns += rate / 60.0 * self.cpg_dt_s
                self._rk4()
        self._y *= cmath.exp(1j * TWO_PI * turns)
        self._t_s += n_steps * self.cpg_dt_s
        if self._transition is not None:  # read-outs (duty, warp) at the current time
            self._update_transition(self._t_s)

    def _rk4(self, have_k1: bool = False) -> None:
        """One classic RK4 substep of y' = F(y), in place (k1 given if ``have_k1``)."""
        y, K, tmp = self._y, self._K, self._tmp
        k1, k2, k3, k4 = self._k
        h, h2, deriv = self._h, self._h2, self._deriv
        if not have_k1:
            deriv(y, k1)
        np.multiply(k1, h2, out=tmp)
        tmp += y
        deriv(tmp, k2)
        np.multiply(k2, h2, out=tmp)
        tmp += y
        deriv(tmp, k3)
        np.multiply(k3, h, out=tmp)
        tmp += y
        deriv(tmp, k4)
        np.dot(self._rk_weights, K, out=tmp)
        y += tmp

    def _deriv(self, y: np.ndarray, out: np.ndarray) -> None:
        """F(y) = A y - |y|^2 y (y = sqrt(sigma) zeta), written into ``out``."""
        sq = np.conjugate(y, out=self._sq)
        sq *= y
        np.multiply(sq, y, out=self._cub)
        np.matmul(self._A, y, out=out)
        out -= self._cub

    # ---- read-out ------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Time since reset [s]."""
        return self._t_s

    @property
    def gait(self) -> Gait:
        """The target gait (the one a transition is heading to)."""
        return self._gait

    @property
    def in_transition(self) -> bool:
        return self._transition is not None

    @property
    def duty(self) -> float:
        """Current duty cycle epsilon (moves during a transition)."""
        return self._duty

    @property
    def rate_cpm(self) -> float:
        """Current nominal rate N [cycles/min] (moves during a transition)."""
        return self._rate_nominal

    @property
    def phase_diffs_rad(self) -> np.ndarray:
        """Current target phase differences phi_12..phi_61 (6,) [rad] in [0, 2 pi)."""
        return (self._psi - np.roll(self._psi, -1)) % TWO_PI

    def gait_phases(self) -> np.ndarray:
        """Gait phase s (18,) [rad] in [0, 2 pi): 0 = swing onset, 2 pi (1 - eps) touchdown."""
        return np.angle(self._y) % TWO_PI

    def hip_phases(self) -> np.ndarray:
        """Gait phase s of the six hip oscillators (6,) [rad], LEGS order."""
        return self.gait_phases()[0::3]

    def measured_phase_diffs_rad(self) -> np.ndarray:
        """Phase differences the hips actually have, s_k - s_{k+1} (6,) [rad] in [0, 2 pi)."""
        s = self.hip_phases()
        return (s - np.roll(s, -1)) % TWO_PI

    def uv(self) -> tuple[np.ndarray, np.ndarray]:
        """Paper-frame oscillator outputs (u, v), each (18,). Cached until the state changes
        (the joint targets and the stance query read it in the same period): do not modify."""
        cached = self.__dict__.get("_uv_cache")
        if cached is not None:
            return cached
        r = np.abs(self._y)
        r *= 1.0 / self._sqrt_sigma
        theta = theta_from_s(np.angle(self._y) % TWO_PI, self._table())
        self._uv_cache = (r * np.cos(theta), r * np.sin(theta))
        return self._uv_cache

    @property
    def state(self) -> np.ndarray:
        """Paper-frame state (18, 2) [u, v]."""
        u, v = self.uv()
        return np.stack((u, v), axis=1)

    def hip_radius_frac(self) -> float:
        """The smallest hip oscillator radius over R [-]: ~0 at rest, 1 on the limit cycle."""
        u, v = self.uv()
        return float(np.hypot(u[0::3], v[0::3]).min()) / self.params.amplitude_R

    def hip_in_stance(self) -> np.ndarray:
        """(6,) bool: hip oscillator in its stance half (v < 0)."""
        return self.uv()[1][0::3] < 0.0
