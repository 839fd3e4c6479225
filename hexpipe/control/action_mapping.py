"""The action mapping: 2 policy outputs in [-1, 1] -> the two CPG parameters the policy tunes.

The paper says the policy fine-tunes "specific parameters" of the CPG without naming them. We
pick the pair that gives the policy both forward speed and heading:

| action | CPG parameter                 | mapping                                               |
|--------|-------------------------------|-------------------------------------------------------|
| a[0]   | gait rate N [cycles/min]      | N = N0 * (1 + rate_span * a0), N0 = the gait's rate   |
| a[1]   | left/right stride asymmetry d | hip amplitude scale: left 1 - turn_span * a1,         |
|        |                               |                      right 1 + turn_span * a1         |

a = (0, 0) is the open-loop CPG (the baseline every policy must beat). a1 > 0 lengthens the
right legs' stride, which yaws the robot to the left (counter-clockwise seen from above).
Speed is roughly proportional to N (stride length times step frequency) and heading rate to d,
so the two outputs are close to decoupled. Actions are clipped to [-1, 1].

`filter_alpha` < 1 puts a first-order low-pass (`ActionFilter`) between the policy and the
mapping: y_k = y_(k-1) + alpha (a_k - y_(k-1)), from y = 0 (the open-loop command) at the start.
Both CPG parameters are gait-level quantities (a cycle is 1 s at 60 cycles/min), and a SAC policy
sampled at 50 Hz changes them every 20 ms: the shipped policies of 2026-12-15 moved a by 0.24
(std) from one period to the next, and that jitter alone made their roll / pitch angular
accelerations larger than the open-loop CPG's (docs/method.md "Action filter"). alpha 1 (the
default) passes the action through unchanged, the behaviour of every policy trained before.

`heading_gain` > 0 adds a proportional heading hold to the policy's a1:
a1 <- clip(a1 - heading_gain * yaw), yaw [rad] the heading in the observation's quaternion
(relative to the start heading under `sensors.attitude_obs: heading_relative`), positive to the
left. The shipped policies learned next to no heading feedback: on rocky terrain seed 900035 the
rocky policy's a1 stays at +0.06 to +0.16 while a rock field turns it 100 degrees to the left,
and it walks on sideways (docs/method.md "Heading hold"). It belongs to the policy, not to the
CPG: `HeadingHold` wraps the policy callable wherever one runs (`hexpipe run`, `hexpipe eval`,
a switched set, the classifier's drivers), so the open-loop CPG, which has no policy, stays
the plain baseline. It is set after a training (`scripts/set_heading_gain.py`), like the
filter, or in a train config, where the trainer runs it in the loop (`learn.wrappers.
HeadingHoldInLoop`). 0 (the default) leaves a1 as the policy gave it.

`start_gate_radius` g > 0 is a start gate for a standing start (the CPG at rest, growing onto
its cycle): the CPG runs open loop (command 0) until every hip oscillator's radius reaches g R,
then the filter state jumps to the policy's action of that period. The idea: the policy
observes no CPG radius, and one trained without the filter in its loop never learned what to
command while the gait grows (its command then hardly moves the robot, so nothing shaped it):
the shipped low-grass policy asks for half the gait rate for 0.5 s, and the filter (alpha 0.1)
carries that into its first steps. Measured on 60 terrain seeds it does not shorten that
policy's time from standstill (docs/method.md "Low grass from standstill"), so no shipped
policy sets it. It sits in `ActionFilter`, so the env, `ControlLoop` and the replay run the same
gate; a start on the limit cycle never closes it. 0 (the default): no gate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexpipe.cpg.command import CPGCommand
from hexpipe.robot.names import LEFT_LEGS, RIGHT_LEGS

__all__ = ["ACTION_SIZE", "ActionFilter", "ActionMapping", "CPGCommand", "HeadingHold"]

ACTION_SIZE = 2
_LEFT_MASK = np.isin(np.arange(6), LEFT_LEGS).astype(np.float64)
_RIGHT_MASK = np.isin(np.arange(6), RIGHT_LEGS).astype(np.float64)
_SIDE_SIGN = _RIGHT_MASK - _LEFT_MASK  # -1 left, +1 right


@dataclass(frozen=True)
class ActionMapping:
    rate_span: float = 0.5  # a0 = +-1 -> N0 * (1 +- 0.5)
    turn_span: float = 0.4  # a1 = +-1 -> stride 1 -+ 0.4 on the left, 1 +- 0.4 on the right
    filter_alpha: float = 1.0  # ActionFilter gain per policy period; 1: no filter
    heading_gain: float = 0.0  # a1 -= heading_gain * yaw [1/rad] before the filter; 0: off
    start_gate_radius: float = 0.0  # standing start: open-loop until hips >= this x R; 0: off

    def make_filter(self) -> ActionFilter:
        """The low-pass this mapping's actions go through (one per episode / run; `reset` it)."""
        return ActionFilter(self.filter_alpha, self.start_gate_radius)

    def steer(self, action: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The policy's action with the heading hold on a1 (module docstring), from the
        observation the policy acted on; the action itself when heading_gain is 0."""
        if self.heading_gain == 0.0:
            return action
        a = np.asarray(action, dtype=np.float64).reshape(ACTION_SIZE).copy()
        a[1] = min(max(a[1] - self.heading_gain * yaw_rad(obs), -1.0), 1.0)
        return a

    def apply(self, action: np.ndarray, nominal_rate_cpm: float) -> CPGCommand:
        a0, a1 = np.asarray(action, dtype=np.float64).reshape(ACTION_SIZE).tolist()
        a0, a1 = min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)
        rate = nominal_rate_cpm * (1.0 + self.rate_span * a0)
        # left 1 - turn_span a1, right 1 + turn_span a1 (the same floats, in two numpy ops)
        scale = (self.turn_span * a1) * _SIDE_SIGN
        scale += 1.0
        return CPGCommand(rate_cpm=float(rate), hip_scale=scale)

    def to_dict(self) -> dict:
        return {"type": "rate_and_turn", "rate_span": self.rate_span,
                "turn_span": self.turn_span, "filter_alpha": self.filter_alpha,
                "heading_gain": self.heading_gain,
                "start_gate_radius": self.start_gate_radius,
                "a0": "gait rate N = N0 * (1 + rate_span * a0)",
                "a1": "hip stride scale left 1 - turn_span * a1, right 1 + turn_span * a1",
                "filter": "a -> y += filter_alpha * (clip(a) - y) per period, y = 0 at start",
                "start_gate": "standing start: command 0 until every hip radius >= "
                              "start_gate_radius * R, then y = clip(a)"}


class HeadingHold:
    """A policy (obs -> action) with `mapping.steer` on its output; every other attribute is the
    policy's own (a switcher's `decision`, an OnnxPolicy's `metadata`)."""

    def __init__(self, policy, mapping: ActionMapping) -> None:
        self.policy, self.mapping = policy, mapping

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.mapping.steer(self.policy(obs), obs), dtype=np.float32)

    def __getattr__(self, name: str):
        return getattr(self.__dict__["policy"], name)

    @staticmethod
    def wrap(policy, mapping: ActionMapping):
        """`policy` itself when there is none or the gain is 0 (the same floats as before)."""
        if policy is None or mapping.heading_gain == 0.0:
            return policy
        return HeadingHold(policy, mapping)


def yaw_rad(obs: np.ndarray) -> float:
    """Heading [rad] of the observation's body quaternion (obs[0:4], w x y z), left positive:
    its Z-Y-X Euler yaw (`quaternion.heading_twist`'s angle differs at second order in roll and
    pitch; the shipped gain was chosen with this one)."""
    w, x, y, z = (float(v) for v in np.asarray(obs)[0:4])
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class ActionFilter:
    """First-order low-pass on the clipped policy action (module docstring): the command the
    CPG sees is y_k = y_(k-1) + alpha (clip(a_k) - y_(k-1)), y = 0 after `reset`. alpha 1 returns
    the action itself, so an unfiltered policy's numbers are unchanged to the last bit.

    `start_gate_radius` g > 0 (module docstring, "start gate"): when the first command after
    `reset` finds the CPG's hips below g R (a standing start), the CPG gets the open-loop command
    (0) until every hip reaches g R; on that tick the filter state is set to the policy's action,
    so its command applies from then on without the filter's lag. A run that starts on the
    limit cycle never closes the gate: its numbers are the same floats as without one."""

    def __init__(self, alpha: float = 1.0, start_gate_radius: float = 0.0) -> None:
        alpha = float(alpha)
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"action filter_alpha must be in (0, 1], got {alpha}")
        gate = float(start_gate_radius)
        if not 0.0 <= gate < 1.0:
            raise ValueError(f"action start_gate_radius must be in [0, 1), got {gate}")
        self.alpha, self.start_gate_radius = alpha, gate
        self.reset()

    def reset(self) -> None:
        self._y = np.zeros(ACTION_SIZE)
        # "armed": the first command decides (a CPG at rest closes the gate); "open": filter
        self._gate = "armed" if self.start_gate_radius > 0.0 else "open"

    @property
    def value(self) -> np.ndarray:
        """The filtered action now (what the mapping received last)."""
        return self._y.copy()

    @property
    def needs_radius(self) -> bool:
        """Whether the next call reads `hip_radius_frac` (the gate is armed or closed); callers
        skip computing it otherwise (every period of a run without a gate)."""
        return self._gate != "open"

    def __call__(self, action: np.ndarray, hip_radius_frac: float = 1.0) -> np.ndarray:
        """The command for this period; `hip_radius_frac`: the smallest hip oscillator radius
        over R now (`CPGController.hip_radius_frac`), read only while the gate is not open."""
        if self._gate != "open":
            below = float(hip_radius_frac) < self.start_gate_radius
            if self._gate == "armed":
                self._gate = "closed" if below else "open"
            if self._gate == "closed":
                if below:
                    return np.zeros(ACTION_SIZE)
                self._gate = "open"
                self._y = np.clip(np.asarray(action, dtype=np.float64).reshape(ACTION_SIZE),
                                  -1.0, 1.0)
                return self._y.copy()
        if self.alpha == 1.0:
            return action
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(ACTION_SIZE), -1.0, 1.0)
        self._y = self._y + self.alpha * (a - self._y)
        return self._y.copy()


def with_filter_alpha(config: dict, alpha: float, section: str = "resolved_env") -> dict:
    """A copy of a run's / model's config dict whose `section` env (resolved_env; `env` for a
    train.yaml) has `action_mapping.filter_alpha` = alpha: the filter set on a trained policy
    (it sits after the policy, so no retraining; scripts/set_action_filter.py ships it,
    bench_train and the action filter study evaluate with it). Raises ValueError out of (0, 1]."""
    ActionFilter(alpha)  # the range check
    env = dict(config.get(section) or {})
    env["action_mapping"] = {**(env.get("action_mapping") or {}), "filter_alpha": float(alpha)}
    return {**config, section: env}


HEADING_GAIN_MAX = 10.0  # [1/rad] the env config's bound (sim.env_config: heading_gain)


def with_heading_gain(config: dict, gain: float, section: str = "resolved_env") -> dict:
    """A copy of a run's / model's config dict whose `section` env has
    `action_mapping.heading_gain` = gain: the heading hold set on a trained policy
    (scripts/set_heading_gain.py ships it, bench_train --ship-heading-gain evaluates with it).
    Raises ValueError out of [0, HEADING_GAIN_MAX]."""
    gain = float(gain)
    if not 0.0 <= gain <= HEADING_GAIN_MAX:
        raise ValueError(f"heading_gain must be in [0, {HEADING_GAIN_MAX:g}] 1/rad, got {gain}")
    env = dict(config.get(section) or {})
    env["action_mapping"] = {**(env.get("action_mapping") or {}), "heading_gain": gain}
    return {**config, section: env}
