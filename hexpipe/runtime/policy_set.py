"""One observation for a set of per-terrain policies (switching, classifier data collection).

Policies of one switched set share the CPG network, the loop rate and the action mapping
(`runtime.terrain.load_policy_set` checks that) but may differ in their attitude input
(`sensors.attitude_obs`) and in their CPG joint mapping (the gait shape: a rocky policy may
take longer strides; `joint_mappings`, run by the switcher on the one CPG).
`shared_observation(policies)` gives the one observation spec the pipeline then runs and each
policy's view of it; `base_env(policies, spec)` the env settings a
simulation of that set runs with: the first policy's resolved training env (its action filter,
CPG, periods, sensors) with the shared attitude input. `hexpipe eval --policies` and
`hexpipe train-classifier`'s rollouts both drive the policies through it, so the classifier
learns from the driving it will see.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hexpipe.control.quaternion import remove_yaw


class HeadingFreeView:
    """A heading-free policy behind a pipeline that observes the full attitude: its quaternion
    slot gets the yaw removed, exactly what its own pipeline would have given (the swing is
    quadratic in q, so the sign canonicalisation does not matter)."""

    def __init__(self, policy) -> None:
        self._policy = policy

    def __getattr__(self, name):  # path, metadata, spec, ... of the wrapped policy
        return getattr(self._policy, name)

    def __call__(self, obs):
        obs = np.array(obs, dtype=np.float32)
        obs[0:4] = remove_yaw(obs[0:4].astype(np.float64))
        return self._policy(obs)


def shared_observation(policies: dict):
    """(policies, spec): the one observation the set shares and the policies behind it. With
    mixed attitude inputs the shared pipeline observes heading_relative (when any policy does:
    the bias-corrected filter, yaw from the walk's start) or the full quaternion, and each
    heading-free policy gets its view of it (`HeadingFreeView`)."""
    specs = {lab: p.spec for lab, p in policies.items()}
    modes = {s.sensors.attitude_obs for s in specs.values()}
    spec = next(iter(specs.values()))
    if len(modes) == 1:
        return dict(policies), spec
    shared = "heading_relative" if "heading_relative" in modes else "quat"
    if shared == "heading_relative":
        spec = next(s for s in specs.values() if s.sensors.attitude_obs == shared)
    spec = replace(spec, sensors=replace(spec.sensors, attitude_obs=shared))
    return ({lab: (HeadingFreeView(p) if specs[lab].sensors.attitude_obs == "heading_free"
                   else p) for lab, p in policies.items()}, spec)


def base_env(policies: dict, spec) -> dict:
    """The env settings (a dict for `merge`) that simulate `policies` (from `shared_observation`)
    as the robot runs them: the first policy's resolved training env with the shared attitude
    input; {} for an empty set (the open-loop CPG alone)."""
    if not policies:
        return {}
    first = next(iter(policies.values()))
    env = dict((first.metadata.get("hexpipe.config") or {}).get("resolved_env") or {})
    env.pop("terrain", None)
    sensors = dict(env.get("sensors") or {})
    sensors["attitude_obs"] = spec.sensors.attitude_obs
    sensors["gyro_bias_samples"] = spec.sensors.gyro_bias_samples
    return {**env, "sensors": sensors}


def joint_mappings(policies: dict) -> dict:
    """{label: the CPG JointMapping the policy trained with}, or {} when they all share one (the
    CPG then never changes its mapping: the switched run is what it was before mappings could
    differ, to the last bit)."""
    maps = {lab: p.spec.make_cpg().mapping for lab, p in policies.items()}
    return maps if len(set(maps.values())) > 1 else {}


def nominal_rates(policies: dict) -> dict:
    """{label: the nominal gait rate [cycles/min] the policy trained at}, or {} when they all
    share one (the CPG's own N0 then never changes: the switched run is what it was before
    rates could differ, to the last bit)."""
    rates = {lab: p.spec.nominal_rate_cpm for lab, p in policies.items()}
    return rates if len(set(rates.values())) > 1 else {}
