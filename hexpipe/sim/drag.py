"""Vegetation drag that depends on where a body is: `DragField`, applied by `SimRobot`.

On a single tall-grass scene the vegetation is MuJoCo's global viscous medium (`option
viscosity`, see hexpipe.terrain.scene_xml). On a course it must act only inside its segments, so
the scene carries a drag profile mu(x) [Pa*s] (piecewise linear in x, `<custom>` fields written by
hexpipe.terrain.course) and this module applies, every physics step, exactly MuJoCo's viscous
inertia-box force to every body with mass, with mu taken at the body's centre of mass:

    F_b = -3 pi mu(x_b) d_b v_b        T_b = -pi mu(x_b) d_b^3 w_b

(v_b the velocity of the body's centre of mass, w_b its angular velocity, d_b the mean side of
its equivalent inertia box: MuJoCo's `mj_inertiaBoxFluidModel` with density 0). The force goes
in through `xfrc_applied` between `mj_step1` and `mj_step2`, so it is computed from the state
being integrated (as MuJoCo's passive forces are), not from the previous step. Pushes and fault
torques that `SimRobot` writes into `xfrc_applied` are kept: the drag is added for the step and
taken out again after it.

Why not `mjcb_passive`: that callback is one global per process (every model, every env in the
process would run it, and a Python callback inside mj_step costs a GIL round trip per step and
per finite-difference evaluation); it also breaks `mujoco.rollout`'s threads. The one difference
from MuJoCo's own viscosity: the implicit integrator does not differentiate an applied force, so
the drag is explicit in time (time constants >= 30 ms against a 2 ms step; measured in
benchmarks/drag_vs_viscosity.py).
"""

from __future__ import annotations

import mujoco
import numpy as np

MIN_MASS = 1e-9  # MuJoCo's mjMINVAL: bodies lighter than this feel no fluid force


class DragField:
    """Per-body viscous drag with a viscosity that varies along world x."""

    def __init__(self, x_m: np.ndarray, drag_pa_s: np.ndarray) -> None:
        self.x_m = np.asarray(x_m, dtype=np.float64)
        self.drag_pa_s = np.asarray(drag_pa_s, dtype=np.float64)
        self.uniform = bool(len(self.drag_pa_s) and np.all(self.drag_pa_s == self.drag_pa_s[0]))
        self.active = bool(np.any(self.drag_pa_s > 0))
        self._force = None

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> DragField | None:
        """The scene's drag profile (a course), or None when it has none."""
        from hexpipe.terrain.course import drag_profile_of

        profile = drag_profile_of(model)
        if profile is None:
            return None
        field = cls(*profile)
        return field if field.active else None

    def bind(self, model: mujoco.MjModel) -> None:
        """Per-body coefficients from the model's current masses and inertias (call again after
        the parameters changed them, e.g. at every reset)."""
        mass = model.body_mass[1:]
        inertia = model.body_inertia[1:]
        i0, i1, i2 = inertia[:, 0], inertia[:, 1], inertia[:, 2]
        safe = np.maximum(mass, MIN_MASS)
        box = np.sqrt(np.maximum(np.stack([i1 + i2 - i0, i0 + i2 - i1, i0 + i1 - i2], axis=1),
                                 MIN_MASS) / safe[:, None] * 6.0)
        diam = box.mean(axis=1)
        keep = mass > MIN_MASS
        self._lin = np.where(keep, 3.0 * np.pi * diam, 0.0)  # N per (Pa*s * m/s)
        self._ang = np.where(keep, np.pi * diam**3, 0.0)  # N*m per (Pa*s * rad/s)
        self._root = model.body_rootid[1:].copy()
        self._force = np.zeros((model.nbody - 1, 6))
        self._saved = np.zeros((model.nbody - 1, 6))

    def viscosity_at(self, x_m: np.ndarray) -> np.ndarray:
        if self.uniform:
            return np.full(np.shape(x_m), self.drag_pa_s[0])
        return np.interp(x_m, self.x_m, self.drag_pa_s)

    def forces(self, data: mujoco.MjData) -> np.ndarray:
        """(nbody-1, 6) world force (0:3) and torque (3:6) on bodies 1.. at their centres of
        mass, from the current kinematics (after mj_step1 / mj_forward)."""
        if self._force is None:
            raise RuntimeError("DragField.bind(model) first")
        xipos = data.xipos[1:]
        cvel = data.cvel[1:]  # (ang, lin) about the subtree com of each body's root
        ang = cvel[:, 0:3]
        offset = xipos - data.subtree_com[self._root]
        lin = cvel[:, 3:6] + np.cross(ang, offset)
        mu = self.viscosity_at(xipos[:, 0])
        f = self._force
        np.multiply(lin, (-mu * self._lin)[:, None], out=f[:, 0:3])
        np.multiply(ang, (-mu * self._ang)[:, None], out=f[:, 3:6])
        return f

    def step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """One physics step with the drag applied (replaces mujoco.mj_step)."""
        mujoco.mj_step1(model, data)
        xfrc = data.xfrc_applied[1:]
        self._saved[:] = xfrc
        xfrc += self.forces(data)
        mujoco.mj_step2(model, data)
        xfrc[:] = self._saved
