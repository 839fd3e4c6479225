"""Policy switching for `hexpipe run` / `hexpipe eval`: the classifier + one policy per terrain.

`open_switching(policies_dir, classifier)` loads the classifier (`runtime.terrain`), the policy
for each of its labels from `policies_dir` (one line when a label has none, or when the policies
disagree on the CPG / loop rate), and returns the `PolicySwitcher`, the shared policy contract
and the metadata to record. With `oracle=True` the sim's ground-truth terrain stands in for the
classifier (`OracleClassifier`): an upper bound for switching, for evaluation only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hexpipe.control.action_mapping import HeadingHold
from hexpipe.errors import HexpipeError


class OracleClassifier:
    """Ground truth in place of the classifier (`hexpipe eval ... --oracle`, sim only): the
    probabilities are one-hot on `truth`, the terrain under the torso the eval sets each tick
    from the env's `terrain_label`. A window of one row and hysteresis 1: the policy changes on
    the first tick past a boundary (the cross-fade as with the classifier). What switching
    scores with it bounds what any classifier can reach with these policies."""

    window = 1

    def __init__(self, labels, rate_hz: float, n_features: int) -> None:
        self.labels = tuple(labels)
        self.rate_hz, self.n_features = float(rate_hz), int(n_features)
        self.metadata = {"labels": list(self.labels), "window": 1, "hysteresis": 1,
                         "rate_hz": self.rate_hz, "model": "oracle (ground-truth terrain)"}
        self.truth: str | None = None
        self._probs = np.zeros(len(self.labels), dtype=np.float32)

    def __call__(self, window) -> np.ndarray:
        if self.truth in self.labels:  # off the labels (none yet): the last truth holds
            self._probs[:] = 0.0
            self._probs[self.labels.index(self.truth)] = 1.0
        elif not self._probs.any():
            self._probs[0] = 1.0
        return self._probs.copy()


def open_switching(policies_dir: str | Path, classifier_path: str | Path,
                   hysteresis: int | None = None, blend_ticks: int = 10, phase=None,
                   initial: str | None = None, oracle: bool = False):
    """`oracle`: the classifier's labels, but ground truth decides (`OracleClassifier`)."""
    from hexpipe.runtime.policy_set import joint_mappings, nominal_rates, shared_observation
    from hexpipe.runtime.terrain import PolicySwitcher, TerrainClassifier, load_policy_set

    clf = TerrainClassifier(classifier_path)
    if oracle:
        clf = OracleClassifier(clf.labels, clf.rate_hz, clf.n_features)
        hysteresis = 1
    policies = load_policy_set(policies_dir, clf.labels)
    policies, spec = shared_observation(policies)
    # one action mapping for the set (load_policy_set checks it): each policy's heading hold
    policies = {lab: HeadingHold.wrap(p, spec.action_mapping) for lab, p in policies.items()}
    rate_hz = 1.0 / spec.control.policy_dt_s
    if abs(rate_hz - clf.rate_hz) > 1e-6:
        raise HexpipeError(f"classifier {classifier_path} runs at {clf.rate_hz:g} Hz but the "
                           f"policies at {rate_hz:g} Hz; retrain it for this rate")
    hyst = int(hysteresis if hysteresis is not None else clf.metadata.get("hysteresis", 5))
    switcher = PolicySwitcher(policies, clf, phase or (lambda: 0.0), hysteresis=hyst,
                              blend_ticks=blend_ticks, initial=initial,
                              mappings=joint_mappings(policies), rates=nominal_rates(policies))
    meta = {"hexpipe.classifier": clf.metadata,
            "hexpipe.policies": {lab: {"path": str(p.path), "metadata": p.metadata}
                                 for lab, p in policies.items()},
            "hexpipe.switching": {"hysteresis": hyst, "blend_ticks": blend_ticks,
                                  "initial": switcher.logic.initial, "oracle": bool(oracle)}}
    return switcher, spec, meta
