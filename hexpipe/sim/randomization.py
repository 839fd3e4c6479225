"""Domain randomization: one pure sampler, one applier.

`sample_params(cfg, rng)` draws one physical parameter set (`hexpipe.sim.params.PhysicalParams`)
from the ranges in `RandomizationConfig`; `apply_params(model, params, nominal)` writes it into an
MjModel, starting from the nominal values each time so repeated resets never compound. The same
set is what `hexpipe randomize` writes to disk, what the env reports (as a dict) in
`info["randomization"]`, and what `hexpipe run --backend sim --params FILE` loads as the "real"
robot.

Centred randomization (`center`, e.g. `hexpipe train --params calibration.yaml`): the ranges
are drawn as usual, then moved onto the centre parameter set keeping their widths relative to
it: scale-type fields multiply (kp 0.72 with kp_scale (0.8, 1.2) -> U(0.576, 0.864), per
joint), friction too (relative to the robot's nominal foot friction: friction 0.45 with
(0.5, 1.25) around 1.0 -> U(0.225, 0.5625)), offsets and latencies add (CoM offset, gyro bias,
`action_latency_steps` 1 with (0, 1) -> U{1, 2}); the centre's per-kind damping / armature /
frictionloss scales (what calibrate fits) are kept. Pushes and the terrain seed are not
centred. With `enabled: false` and a centre, every episode gets the centre itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexpipe.config import bounded
from hexpipe.robot.names import JOINT_NAMES
from hexpipe.sim.params import PhysicalParams, as_params

# Evaluation terrain seeds start here (training draws its seeds from the episode rng, so these
# are held out in practice): `hexpipe eval --seed S` scores episode k on EVAL_TERRAIN_SEED_BASE
# + S + k.
EVAL_TERRAIN_SEED_BASE = 900_000
# Validation terrain seeds: the trainer's periodic evaluation, which picks best_model.zip, runs
# on VALIDATION_TERRAIN_SEED_BASE + k, so `hexpipe eval` scores a checkpoint on terrain it was
# not chosen on. Until 2026-12-20 the trainer used the eval seeds (900000..): every shipped
# model's best checkpoint was chosen partly on 3 of its 10 acceptance seeds, and a rocky
# candidate picked as the best of 23 there was no faster on 20 fresh seeds (docs/method.md).
# 100 000 below the eval base: room for any `--seed` + episodes of either range.
VALIDATION_TERRAIN_SEED_BASE = 800_000


@dataclass(frozen=True)
class RandomizationConfig:
    enabled: bool = True
    friction: tuple[float, float] = bounded((0.5, 1.25), gt=0, le=10)  # ground/foot sliding friction: U(0.5, 1.25)
    torso_mass_scale: tuple[float, float] = bounded((0.85, 1.2), gt=0, le=10)  # torso mass x U(0.85, 1.2)
    torso_com_offset_m: float = bounded(0.015, ge=0, le=0.1)  # torso CoM shift in x and y: U(-1.5, 1.5) cm
    link_mass_scale: tuple[float, float] = bounded((0.9, 1.1), gt=0, le=10)  # each leg link mass x U(0.9, 1.1)
    damping_scale: tuple[float, float] = bounded((0.5, 2.0), gt=0, le=100)  # joint damping x logU(0.5, 2)
    frictionloss_scale: tuple[float, float] = bounded((0.5, 2.0), gt=0, le=100)  # joint friction x logU(0.5, 2)
    kp_scale: tuple[float, float] = bounded((0.8, 1.2), gt=0, le=10)  # servo kp x U(0.8, 1.2) (per joint)
    torque_scale: tuple[float, float] = bounded((0.8, 1.05), gt=0, le=10)  # motor strength x U(0.8, 1.05)
    obs_latency_steps: tuple[int, int] = bounded((0, 1), ge=0, le=10)  # observation delay: integer U{0, 1} steps
    action_latency_steps: tuple[int, int] = bounded((0, 1), ge=0, le=10)  # action delay: integer U{0, 1} steps
    sensor_noise_scale: tuple[float, float] = bounded((0.5, 1.5), ge=0, le=10)  # sensor noise std x U(0.5, 1.5)
    gyro_bias_radps: float = bounded(0.02, ge=0, le=1)  # constant gyro bias per axis: U(-0.02, 0.02) rad/s
    push_interval_s: tuple[float, float] = bounded((4.0, 8.0), gt=0, le=3600)  # time between pushes: U(4, 8) s
    push_force_n: float = bounded(6.0, ge=0, le=200)  # horizontal push on the torso: |F| ~ U(0, 6) N
    push_duration_s: float = bounded(0.1, ge=0, le=10)  # each push lasts 0.1 s
    terrain_seed_range: tuple[int, int] = bounded((0, 1_000_000), ge=0)  # new terrain seed: U{0, 1e6}
    # The parameter set the ranges centre on (module docstring; None: the nominal model), and
    # where it came from (recorded with the run's config: `hexpipe train --params FILE`).
    center: PhysicalParams | None = None
    center_source: str | None = None


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def nominal_params() -> PhysicalParams:
    """The parameter set that leaves the model at its nominal values."""
    return PhysicalParams()


def centred(sample: PhysicalParams, center: PhysicalParams) -> PhysicalParams:
    """`sample` (drawn around the nominal model) moved onto `center` (module docstring)."""
    from hexpipe.robot.spec import JETHEXA

    def mul(a, b):
        return tuple(float(x) * float(y) for x, y in zip(a, b))

    def add(a, b):
        return tuple(float(x) + float(y) for x, y in zip(a, b))

    friction = sample.friction
    if center.friction is not None:
        base = JETHEXA.foot_friction if friction is None else friction
        friction = float(base) * float(center.friction) / float(JETHEXA.foot_friction)
    com = tuple(float(np.clip(v, -0.1, 0.1)) for v in add(sample.torso_com_offset_m,
                                                          center.torso_com_offset_m))
    return PhysicalParams(
        friction=friction,
        torso_mass_scale=float(sample.torso_mass_scale * center.torso_mass_scale),
        torso_com_offset_m=com,
        link_mass_scale=mul(sample.link_mass_scale, center.link_mass_scale),
        damping_scale=float(sample.damping_scale * center.damping_scale),
        frictionloss_scale=float(sample.frictionloss_scale * center.frictionloss_scale),
        kp_scale=mul(sample.kp_scale, center.kp_scale),
        kind_damping_scale=mul(sample.kind_damping_scale, center.kind_damping_scale),
        kind_armature_scale=mul(sample.kind_armature_scale, center.kind_armature_scale),
        kind_frictionloss_scale=mul(sample.kind_frictionloss_scale,
                                    center.kind_frictionloss_scale),
        torque_scale=float(sample.torque_scale * center.torque_scale),
        obs_latency_steps=min(int(sample.obs_latency_steps + center.obs_latency_steps), 10),
        action_latency_steps=min(int(sample.action_latency_steps
                                     + center.action_latency_steps), 10),
        sensor_noise_scale=float(sample.sensor_noise_scale * center.sensor_noise_scale),
        gyro_bias_radps=add(sample.gyro_bias_radps, center.gyro_bias_radps),
        push_interval_s=sample.push_interval_s, push_force_n=sample.push_force_n,
        push_duration_s=sample.push_duration_s, terrain_seed=sample.terrain_seed)


def sample_params(cfg: RandomizationConfig, rng: np.random.Generator) -> PhysicalParams:
    """Draw one physical parameter set. Pure: the result depends only on cfg and rng."""
    if not cfg.enabled:
        return cfg.center if cfg.center is not None else nominal_params()
    sample = _sample_nominal(cfg, rng)
    return sample if cfg.center is None else centred(sample, cfg.center)


def _sample_nominal(cfg: RandomizationConfig, rng: np.random.Generator) -> PhysicalParams:
    for name in ("friction", "torso_mass_scale", "link_mass_scale", "damping_scale",
                 "frictionloss_scale", "kp_scale", "torque_scale", "obs_latency_steps",
                 "action_latency_steps", "sensor_noise_scale", "push_interval_s",
                 "terrain_seed_range"):
        lo, hi = getattr(cfg, name)
        if lo > hi:
            from hexpipe.errors import HexpipeError

            raise HexpipeError(f"randomization.{name} = {[lo, hi]} is not a range; give [low, high]"
                               " with low <= high")
    return PhysicalParams(**{
        "friction": float(rng.uniform(*cfg.friction)),
        "torso_mass_scale": float(rng.uniform(*cfg.torso_mass_scale)),
        "torso_com_offset_m": tuple(rng.uniform(-cfg.torso_com_offset_m, cfg.torso_com_offset_m,
                                                2).tolist()),
        "link_mass_scale": tuple(rng.uniform(*cfg.link_mass_scale, 18).tolist()),
        "damping_scale": _log_uniform(rng, *cfg.damping_scale),
        "frictionloss_scale": _log_uniform(rng, *cfg.frictionloss_scale),
        "kp_scale": tuple(rng.uniform(*cfg.kp_scale, 18).tolist()),
        "torque_scale": float(rng.uniform(*cfg.torque_scale)),
        "obs_latency_steps": int(rng.integers(cfg.obs_latency_steps[0],
                                              cfg.obs_latency_steps[1] + 1)),
        "action_latency_steps": int(rng.integers(cfg.action_latency_steps[0],
                                                 cfg.action_latency_steps[1] + 1)),
        "sensor_noise_scale": float(rng.uniform(*cfg.sensor_noise_scale)),
        "gyro_bias_radps": tuple(rng.uniform(-cfg.gyro_bias_radps, cfg.gyro_bias_radps, 3).tolist()),
        "push_interval_s": float(rng.uniform(*cfg.push_interval_s)),
        "push_force_n": float(cfg.push_force_n),
        "push_duration_s": float(cfg.push_duration_s),
        "terrain_seed": int(rng.integers(*cfg.terrain_seed_range)),
    })


class NominalModel:
    """A copy of the model fields that randomization touches, to restore before each apply."""

    FIELDS = ("geom_friction", "body_mass", "body_inertia", "body_ipos", "dof_damping",
              "dof_armature", "dof_frictionloss", "actuator_gainprm", "actuator_biasprm", "actuator_forcerange")

    def __init__(self, model) -> None:
        self.values = {name: getattr(model, name).copy() for name in self.FIELDS}

    def restore(self, model) -> None:
        for name, value in self.values.items():
            getattr(model, name)[:] = value


def apply_params(model, params: PhysicalParams | dict | None,
                 nominal: NominalModel | None = None) -> None:
    """Write a parameter set into `model` (in place). Physics fields only; latency, noise,
    pushes and terrain seed are read by the sim robot (`hexpipe.sim.robot`) from the same set."""
    import mujoco

    if nominal is not None:
        nominal.restore(model)
    p = as_params(params)
    if p.friction is not None:
        model.geom_friction[:, 0] = float(p.friction)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    scale = float(p.torso_mass_scale)
    model.body_mass[torso] *= scale
    model.body_inertia[torso] *= scale
    model.body_ipos[torso, :2] += np.asarray(p.torso_com_offset_m, dtype=float)
    for j, name in enumerate(JOINT_NAMES):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        body = model.jnt_bodyid[jid]
        model.body_mass[body] *= p.link_mass_scale[j]
        model.body_inertia[body] *= p.link_mass_scale[j]
        dof = model.jnt_dofadr[jid]
        kind = j % 3  # JOINT_NAMES: hip, knee, ankle per leg
        model.dof_damping[dof] *= p.damping_scale * p.kind_damping_scale[kind]
        model.dof_frictionloss[dof] *= p.frictionloss_scale * p.kind_frictionloss_scale[kind]
        model.dof_armature[dof] *= p.kind_armature_scale[kind]
        act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        kp = model.actuator_gainprm[act, 0] * p.kp_scale[j]
        model.actuator_gainprm[act, 0] = kp
        model.actuator_biasprm[act, 1] = -kp  # position servo: bias = -kp * q - kv * qdot
        model.actuator_forcerange[act] *= p.torque_scale
