"""Episodes that start mid-walk under another terrain's policy (train config `handover`).

Why: on a course (and on the robot) a per-terrain policy rarely starts its walk. The switcher
(`runtime.terrain.PolicySwitcher`) hands it the loop mid-stride, with the CPG's phase, rate and
stride, the action filter's state and the body's motion left by the previous terrain's policy.
A policy trained only from its own starts never meets those states in training
(docs/method.md "Sixth round" measured what training with them changes for a CrossQ rocky
policy).

`HandoverStart` makes that part of training: on a share `prob` of resets it drives the env with
one of the `policies` (exported ONNX policies, each behind its own heading hold and running its
own CPG joint mapping, as the switcher runs them) for a random `min_s`-`max_s`, then hands over
exactly as the switcher does: the action cross-faded from the leading policy's to the agent's
over `blend_ticks` policy ticks (`PolicySwitcher`'s linear weights) and the CPG mapping with it.
The agent never sees the leading steps; its episode starts at the handover. The trainer's own
evaluation and its open-loop baseline stay plain starts.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from hexpipe.cpg.mapping import blend_mappings, blend_rates
from hexpipe.errors import HexpipeError
from hexpipe.learn.config import HandoverConfig
from hexpipe.runtime.terrain import fade_weight, spec_contract

# Leading runs that fall before the handover are redrawn (a new reset) this many times, then
# the episode starts plain: a leading policy that cannot walk the terrain must not stall training.
LEAD_TRIES = 3
# The wrapper's own rng stream (seeded with the reset seed and this): the env's draws (terrain,
# start, randomization) stay what they are without a handover.
RNG_STREAM = 0x48414E44


def policy_onnx(entry: str) -> Path:
    """The policy.onnx a `handover.policies` entry names (a model folder or a .onnx file)."""
    path = Path(entry)
    cand = path / "policy.onnx" if path.is_dir() else path
    if not cand.is_file() or cand.suffix != ".onnx":
        raise HexpipeError(f"handover policy {entry} is not an exported policy; give a model "
                           "folder with policy.onnx (e.g. models/low-grass) or a .onnx file "
                           "(`hexpipe export`)")
    return cand


def resolve_handover(cfg: HandoverConfig) -> HandoverConfig:
    """`cfg` with its policies as files and their sha256 (checked against pinned ones, as a
    resumed run's): a missing or changed leading policy is refused in one line."""
    from dataclasses import replace

    from hexpipe.hashing import sha256_file

    if cfg.min_s > cfg.max_s:
        raise HexpipeError(f"handover.min_s {cfg.min_s} is above handover.max_s {cfg.max_s}; "
                           "give min_s <= max_s")
    if cfg.prob > 0 and not cfg.policies:
        raise HexpipeError("handover.prob > 0 needs handover.policies (model folders or .onnx "
                           "files of the policies that lead before the handover)")
    if not cfg.policies:
        return cfg
    files = [policy_onnx(p) for p in cfg.policies]
    shas = [sha256_file(f) for f in files]
    if cfg.policies_sha256:
        if len(cfg.policies_sha256) != len(files):
            raise HexpipeError("handover.policies_sha256 pins a different number of policies "
                               "than handover.policies; drop it (it is filled in) or fix it")
        for f, got, want in zip(files, shas, cfg.policies_sha256):
            if got != want:
                raise HexpipeError(f"handover policy {f} changed since the run started "
                                   f"(sha256 {got[:12]}... vs pinned {want[:12]}...); restore "
                                   "it or start a new run")
    return replace(cfg, policies=tuple(str(f) for f in files), policies_sha256=tuple(shas))


class _Lead:
    """One leading policy as the switcher runs it: behind its own heading hold, with its CPG
    joint mapping."""

    def __init__(self, path: Path, own_spec) -> None:
        from hexpipe.control.action_mapping import HeadingHold
        from hexpipe.runtime.policy import OnnxPolicy

        policy = OnnxPolicy(path)
        # the heading gain may differ: each policy runs its own hold (set after training too);
        # so may the nominal gait rate: the CPG runs the lead's while it leads, as the switcher
        want, got = (spec_contract(spec, also_free=("heading_gain",), free_rate=True)
                     for spec in (own_spec, policy.spec))
        for key in want:
            if got[key] != want[key]:
                raise HexpipeError(f"handover policy {path} has {key} {got[key]} but this run "
                                   f"trains with {want[key]}; a switched set shares one CPG and "
                                   "loop rate, so lead with a policy of this run's set")
        if policy.spec.sensors.attitude_obs != own_spec.sensors.attitude_obs:
            raise HexpipeError(f"handover policy {path} observes attitude "
                               f"'{policy.spec.sensors.attitude_obs}' but this run "
                               f"'{own_spec.sensors.attitude_obs}'; lead with a policy that "
                               "observes what this run does")
        self.path = path
        # a model folder's name (its terrain), or the file's own
        self.name = path.parent.name if path.name == "policy.onnx" else path.stem
        self.act = HeadingHold.wrap(policy, policy.spec.action_mapping)
        self.mapping = policy.spec.make_cpg().mapping
        self.rate_cpm = policy.spec.nominal_rate_cpm


class HandoverStart(gym.Wrapper):
    """Resets that hand over mid-walk from a leading policy (module docstring). Wrap the env
    inside the heading hold in the loop: the cross-fade mixes the agent's steered action with
    the leading policy's steered one, as the switcher mixes its held policies."""

    def __init__(self, env: gym.Env, cfg: HandoverConfig, own_spec) -> None:
        super().__init__(env)
        self.cfg = cfg
        self.leads = [_Lead(Path(p), own_spec) for p in cfg.policies]
        self.own_mapping = self.env.unwrapped.cpg.mapping
        self.own_rate_cpm = self.env.unwrapped.cpg.nominal_rate_cpm  # the gait's, every reset
        self._rng = np.random.default_rng(RNG_STREAM)
        self._lead: _Lead | None = None
        self._blend_left = 0
        self._obs = None
        self.lead_steps = 0  # the last reset's leading steps (0: a plain start)
        self.lead_name = ""

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), RNG_STREAM])
        obs, info = self.env.reset(seed=seed, options=options)
        self._lead, self._blend_left, self.lead_steps, self.lead_name = None, 0, 0, ""
        if not self.leads or self._rng.random() >= self.cfg.prob:
            return obs, info
        dt_s = self.env.unwrapped.dt
        cpg = self.env.unwrapped.cpg
        for _ in range(LEAD_TRIES):
            lead = self.leads[int(self._rng.integers(len(self.leads)))]
            steps = int(round(self._rng.uniform(self.cfg.min_s, self.cfg.max_s) / dt_s))
            cpg.set_mapping(lead.mapping)
            cpg.set_nominal_rate(lead.rate_cpm)
            for _ in range(steps):
                obs, _, term, trunc, info = self.env.step(lead.act(obs))
                if term or trunc:
                    break
            else:  # it walked the whole lead: hand over (step() fades, then runs our mapping)
                self._lead, self._blend_left, self._obs = lead, self.cfg.blend_ticks, obs
                self.lead_steps, self.lead_name = steps, lead.name
                return obs, info
            obs, info = self.env.reset(options=options)  # the env's rng goes on: a new start
        return obs, info

    def step(self, action):
        if self._blend_left > 0:  # PolicySwitcher's cross-fade: the lead's share falls linearly
            weight = fade_weight(self._blend_left, self.cfg.blend_ticks)
            old = np.asarray(self._lead.act(self._obs), np.float32).reshape(-1)
            action = (weight * np.asarray(action, np.float32).reshape(-1)
                      + (1.0 - weight) * old).astype(np.float32)
            cpg = self.env.unwrapped.cpg
            cpg.set_mapping(blend_mappings(self._lead.mapping, self.own_mapping, weight))
            cpg.set_nominal_rate(blend_rates(self._lead.rate_cpm, self.own_rate_cpm, weight))
            self._blend_left -= 1
        elif self._lead is not None:
            self.env.unwrapped.cpg.set_mapping(self.own_mapping)
            self.env.unwrapped.cpg.set_nominal_rate(self.own_rate_cpm)
            self._lead = None
        obs, reward, term, trunc, info = self.env.step(action)
        self._obs = obs
        return obs, reward, term, trunc, info
