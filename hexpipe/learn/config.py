"""Training configuration (resolved and written as `config.yaml` beside every run)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hexpipe.config import bounded
from hexpipe.errors import HexpipeError
from hexpipe.sim.randomization import VALIDATION_TERRAIN_SEED_BASE

ALGOS = ("sac", "ppo", "crossq")
CONTROLLERS = ("cpg", "joints")


def _check_ent_coef(algo: str, value) -> None:
    """SB3's entropy temperature: "auto" (learned, from 1), "auto_X" (learned, from X) or a fixed
    X > 0; anything else would only fail when the model is built, after the env is up."""
    text = str(value)
    if text == "auto":
        return
    number = text[len("auto_"):] if text.startswith("auto_") else text
    try:
        ok = float(number) > 0
    except ValueError:
        ok = False
    if not ok:
        raise HexpipeError(f"{algo}.ent_coef {value!r} is not valid; use auto, auto_X (learned, "
                           "starting at X > 0) or a fixed X > 0, e.g. 0.01")


@dataclass(frozen=True)
class SACConfig:
    """SAC hyperparameters: Wang et al. 2025, Table 1, except tau (see below)."""

    learning_rate: float = bounded(3e-4, gt=0, le=1)  # Table 1
    batch_size: int = bounded(256, ge=1, le=65536)  # Table 1
    buffer_size: int = bounded(1_000_000, ge=1, le=100_000_000)  # Table 1
    gamma: float = bounded(0.99, ge=0, le=1)  # Table 1
    # Table 1 prints tau = 0.85, almost surely a typo: with Polyak averaging that would make the
    # target nets nearly the online nets. 0.005 is SAC's published default.
    tau: float = bounded(0.005, gt=0, le=1)
    ent_coef: str = "auto"  # automatic entropy temperature (target entropy -dim(A))
    net_arch: tuple[int, ...] = bounded((256, 256), ge=1, le=4096)  # actor and both critics
    learning_starts: int = bounded(1000, ge=0, le=100_000_000)  # random-action warm-up [env steps]
    train_freq: int = bounded(1, ge=1, le=1_000_000)  # env steps between updates
    gradient_steps: int = bounded(1, ge=1, le=1000)  # gradient steps per update


@dataclass(frozen=True)
class CrossQConfig:
    """CrossQ (Bhatt et al. 2024, sb3-contrib): SAC without target networks, batch-renormalized
    critics. sb3-contrib's defaults (the paper's) except the critic width.

    Critic width: the paper's 2048-wide critics run at 8.9 env steps/s on this project's CPU
    (rocky, one torch thread, batch 256) against SB3 SAC's 81; 512-wide 22, 256-wide 52
    (measured for the issue that added `--algo crossq`). 256 is the default; widen it only if
    the sample efficiency pays for the wall-clock.
    """

    learning_rate: float = bounded(1e-3, gt=0, le=1)  # sb3-contrib / paper default
    batch_size: int = bounded(256, ge=1, le=65536)
    buffer_size: int = bounded(1_000_000, ge=1, le=100_000_000)
    gamma: float = bounded(0.99, ge=0, le=1)
    ent_coef: str = "auto"
    policy_delay: int = bounded(3, ge=1, le=1000)  # critic updates per actor update (paper: 3)
    actor_net_arch: tuple[int, ...] = bounded((256, 256), ge=1, le=4096)
    critic_net_arch: tuple[int, ...] = bounded((256, 256), ge=1, le=4096)
    learning_starts: int = bounded(1000, ge=0, le=100_000_000)  # as SAC here (random warm-up)
    train_freq: int = bounded(1, ge=1, le=1_000_000)
    gradient_steps: int = bounded(1, ge=1, le=1000)


@dataclass(frozen=True)
class PPOConfig:
    """An Azayev-style proprioceptive PPO baseline (SB3 defaults where not stated)."""

    learning_rate: float = bounded(3e-4, gt=0, le=1)
    n_steps: int = bounded(2048, ge=1, le=1_000_000)
    batch_size: int = bounded(64, ge=1, le=65536)
    n_epochs: int = bounded(10, ge=1, le=1000)
    gamma: float = bounded(0.99, ge=0, le=1)
    gae_lambda: float = bounded(0.95, ge=0, le=1)
    clip_range: float = bounded(0.2, gt=0, le=10)
    ent_coef: float = bounded(0.0, ge=0, le=10)
    net_arch: tuple[int, ...] = bounded((256, 256), ge=1, le=4096)


@dataclass(frozen=True)
class HandoverConfig:
    """Episodes that start mid-walk under another terrain's policy (`learn.handover`)."""

    # ONNX policies that lead before the handover: a model folder (its policy.onnx) or a .onnx
    # file each; resolved to files, and pinned by `policies_sha256`, when the run starts
    policies: tuple[str, ...] = ()
    policies_sha256: tuple[str, ...] = ()
    prob: float = bounded(0.0, ge=0, le=1)  # share of training episodes that start by a handover
    min_s: float = bounded(1.0, ge=0, le=3600)  # leading time, uniform in [min_s, max_s] [s]
    max_s: float = bounded(4.0, ge=0, le=3600)
    # the cross-fade [policy ticks]: stages.switching.open_switching's default, what a switched
    # set runs with on the course and on the robot
    blend_ticks: int = bounded(10, ge=0, le=1000)

    @property
    def enabled(self) -> bool:
        return self.prob > 0 and bool(self.policies)


@dataclass(frozen=True)
class TrainConfig:
    terrain: str = "rocky"
    algo: str = "sac"
    controller: str = "cpg"
    steps: int = bounded(50_000, ge=1, le=1_000_000_000)  # total env steps
    seed: int = bounded(0, ge=0, le=2**32 - 1)
    n_envs: int = bounded(1, ge=1, le=256)
    torch_threads: int = bounded(1, ge=1, le=256)  # 2 cores: one for physics, one for the gradient (see benchmark)
    # env steps between checkpoints (model + replay buffer)
    checkpoint_every: int = bounded(10_000, ge=1, le=1_000_000_000)
    # also keep every checkpoint's policy as snapshots/model_<steps>.zip (no replay buffer):
    # what benchmarks/bench_train.py scores against the acceptance, step count by step count
    keep_snapshots: bool = False
    # Fine-tuning (`hexpipe train --init-from`): start from this policy's weights (a model
    # folder's policy.zip, a run's best_model.zip, or an SB3 zip) instead of random ones, with
    # a fresh replay buffer and optimizers; `init_from_sha256` pins the file it was.
    init_from: str | None = None
    init_from_sha256: str | None = None
    eval_every: int = bounded(5_000, ge=1, le=1_000_000_000)  # env steps between deterministic evaluations
    eval_episodes: int = bounded(3, ge=1, le=1000)
    eval_episode_s: float = bounded(10.0, gt=0, le=3600)
    # terrain (and reset) seeds of the periodic evaluation: base + k. The validation range, not
    # `hexpipe eval`'s (sim.randomization.VALIDATION_TERRAIN_SEED_BASE says why)
    eval_seed_base: int = bounded(VALIDATION_TERRAIN_SEED_BASE, ge=0, le=2**31)
    # Success threshold: tracks v_tar within 20 %, no falls, and beats the open-loop CPG reward.
    success_speed_tolerance: float = bounded(0.2, ge=0, le=1)
    env: dict = field(default_factory=lambda: {"randomization": {"enabled": True}})
    # episodes that start mid-walk under another terrain's policy (learn.handover); off: none
    handover: HandoverConfig = field(default_factory=HandoverConfig)
    sac: SACConfig = field(default_factory=SACConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    crossq: CrossQConfig = field(default_factory=CrossQConfig)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise HexpipeError(f"unknown algo {self.algo!r}; use one of {', '.join(ALGOS)}")
        if self.controller not in CONTROLLERS:
            raise HexpipeError(f"unknown controller {self.controller!r}; use one of "
                               f"{', '.join(CONTROLLERS)}")
        if self.steps <= 0:
            raise HexpipeError(f"--steps must be positive, got {self.steps}")
        if self.n_envs < 1:
            raise HexpipeError(f"n_envs must be >= 1, got {self.n_envs}")
        for algo in ("sac", "crossq"):
            _check_ent_coef(algo, getattr(self, algo).ent_coef)

    @property
    def env_id(self) -> str:
        return "hexpipe/HexapodCPG-v0" if self.controller == "cpg" else "hexpipe/HexapodJoints-v0"
