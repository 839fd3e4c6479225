"""Measure a gait from joint-reference traces: period, stance fraction, phase pattern.

These look only at the hip references (what the servos get), not at the oscillators, so they
check the whole chain CPG -> mapping. With the mapping of ``mapping.py`` a hip moves backwards
during stance and forwards during swing, so swing onset (lift-off) is a hip minimum and
touchdown a hip maximum.
"""

from __future__ import annotations

import numpy as np

from hexpipe.robot.names import LEGS

TWO_PI = 2.0 * np.pi


def swing_onsets_s(t_s: np.ndarray, hip_rad: np.ndarray) -> np.ndarray:
    """Times [s] of the hip's local minima (swing onsets), refined by a parabola fit."""
    d = np.diff(hip_rad)
    idx = np.nonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))[0] + 1
    idx = idx[(idx > 0) & (idx < len(hip_rad) - 1)]
    y0, y1, y2 = hip_rad[idx - 1], hip_rad[idx], hip_rad[idx + 1]
    denom = y0 - 2.0 * y1 + y2
    shift = np.where(np.abs(denom) > 1e-15, 0.5 * (y0 - y2) / np.where(denom == 0, 1, denom), 0)
    dt = t_s[1] - t_s[0]
    return t_s[idx] + np.clip(shift, -0.5, 0.5) * dt


def gait_metrics(t_s: np.ndarray, joints_rad: np.ndarray, t_from_s: float | None = None,
                 t_to_s: float | None = None) -> dict:
    """Period, per-leg stance fraction and phase pattern measured on [t_from_s, t_to_s].

    ``joints_rad`` is (n, 18) in JOINT_NAMES order. The window is cut to a whole number of
    LF periods (between two LF swing onsets) so the stance fraction is not biased.
    Returns plain floats/lists (JSON-ready).
    """
    t_s = np.asarray(t_s, dtype=float)
    q = np.asarray(joints_rad, dtype=float)
    sel = np.ones(len(t_s), dtype=bool)
    if t_from_s is not None:
        sel &= t_s >= t_from_s
    if t_to_s is not None:
        sel &= t_s <= t_to_s
    t, hips = t_s[sel], q[sel][:, 0::3]
    onsets = [swing_onsets_s(t, hips[:, k]) for k in range(6)]
    lf = onsets[0]
    if len(lf) < 2:
        return {"ok": False, "reason": "fewer than two LF swing onsets in the window"}
    periods = np.diff(lf)
    period = float(periods.mean())
    t_a, t_b = lf[0], lf[-1]
    win = (t >= t_a) & (t < t_b)
    moving_back = np.diff(hips[win], axis=0) < 0.0  # (n-1, 6)
    stance = moving_back.mean(axis=0)
    # Swing onset of each leg after LF's first one, as a fraction of the period.
    offsets = []
    for k in range(6):
        later = onsets[k][onsets[k] >= t_a - 1e-9]
        offsets.append(float(((later[0] - t_a) / period) % 1.0) if len(later) else float("nan"))
    offsets_arr = np.array(offsets)
    diffs = (TWO_PI * (np.roll(offsets_arr, -1) - offsets_arr)) % TWO_PI
    return {
        "ok": True,
        "window_s": [float(t_a), float(t_b)],
        "n_periods": len(periods),
        "period_s": period,
        "period_spread_s": float(periods.max() - periods.min()),
        "stance_fraction": dict(zip(LEGS, stance.tolist())),
        "swing_offsets": dict(zip(LEGS, offsets)),
        "phase_diffs_rad": diffs.tolist(),
    }


def phase_error_rad(measured_diffs: np.ndarray, target_diffs: np.ndarray) -> np.ndarray:
    """Wrapped difference measured - target of phase differences, in [-pi, pi)."""
    d = np.asarray(measured_diffs, dtype=float) - np.asarray(target_diffs, dtype=float)
    return (d + np.pi) % TWO_PI - np.pi
