"""Policy switching for `hexpipe run` / `hexpipe eval`: the classifier + one policy per terrain.

`open_switching(policies_dir, classifier)` loads the classifier (`runtime.terrain`), the policy
for each of its labels from `policies_dir` (one line when a label has none, or when the policies
disagree on the CPG / loop rate), and returns the `PolicySwitcher`, the shared policy contract
and the metadata to record.
"""

from __future__ import annotations

from pathlib import Path

from hexpipe.errors import HexpipeError


def open_switching(policies_dir: str | Path, classifier_path: str | Path,
                   hysteresis: int | None = None, blend_ticks: int = 10, phase=None,
                   initial: str | None = None):
    from hexpipe.runtime.terrain import PolicySwitcher, TerrainClassifier, load_policy_set

    clf = TerrainClassifier(classifier_path)
    policies = load_policy_set(policies_dir, clf.labels)
    spec = next(iter(policies.values())).spec
    rate_hz = 1.0 / spec.control.policy_dt_s
    if abs(rate_hz - clf.rate_hz) > 1e-6:
        raise HexpipeError(f"classifier {classifier_path} runs at {clf.rate_hz:g} Hz but the "
                           f"policies at {rate_hz:g} Hz; retrain it for this rate")
    hyst = int(hysteresis if hysteresis is not None else clf.metadata.get("hysteresis", 5))
    switcher = PolicySwitcher(policies, clf, phase or (lambda: 0.0), hysteresis=hyst,
                              blend_ticks=blend_ticks, initial=initial)
    meta = {"hexpipe.classifier": clf.metadata,
            "hexpipe.policies": {lab: {"path": str(p.path), "metadata": p.metadata}
                                 for lab, p in policies.items()},
            "hexpipe.switching": {"hysteresis": hyst, "blend_ticks": blend_ticks,
                                  "initial": switcher.logic.initial}}
    return switcher, spec, meta
