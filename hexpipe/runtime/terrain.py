"""Blind terrain classification and policy switching on the robot (numpy + onnxruntime only).

One feature row per policy tick, the same in training (`hexpipe train-classifier` collects
them in the sim env) and on the robot (`PolicySwitcher`, called by the control loop):

| index  | feature                                            | unit        |
|--------|----------------------------------------------------|-------------|
| 0..45  | the policy's observation (control.observation), its quaternion heading-free | see there |
| 46, 47 | sin, cos of the CPG's gait phase (LF hip, 0 = swing onset) | -    |
| 48, 49 | the action applied on the previous tick            | [-1, 1]     |
| 50..52 | the accelerometer (specific force, body frame), the last IMU frame | m/s^2 |

The quaternion slot is made heading-free (`remove_yaw`) whatever the policies observe, so the
classifier reads the same numbers under a full-quaternion and a heading-free policy set (yaw
says nothing about the ground). The accelerometer is not in the policy's observation; it is the
sharpest blind cue for the ground's roughness (per 1 s window, low vs tall grass: d' 0.9-1.3 on
its std, against <= 0.6 for any observation feature). The commanded-minus-measured joint angle
was measured and left out: the drag of tall grass shows in the true hip tracking error (d' 2.0
on its per-window mean) but not through the robot's sensing (round-robin reads, servo
resolution and noise: d' 0.3, also with each read aligned to the command in force then; again
on the issue-14 rollout cache: the CPG reference minus the bus-read angle, per joint, mean / std /
mean |.| over 1 s windows, d' <= 0.16 against 1.14 for the accelerometer's x std:
`scripts/tracking_error_dprime.py runs/classifier-rollouts.npz`).

`FeatureRing` keeps the last `window` rows (1-2 gait cycles) contiguous, oldest first, so the
classifier's input is a view, not a copy. `TerrainClassifier` loads the exported ONNX
(input `window` (1, W, F) float32, output `probs` (1, L)) and checks its metadata
(`hexpipe.classifier`: labels, window, n_features, feature layout, rate) against the graph.
`PolicySwitcher` is the loop's policy callable: it classifies every tick, switches the action
source after `hysteresis` consistent decisions, and cross-fades the two policies' actions over
`blend_ticks` (the CPG keeps running; only the action source changes). Its `decision` dict is
what the loop records on /hexpipe/terrain.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hexpipe.control.observation import OBS_SIZE, layout_table
from hexpipe.errors import HexpipeError

METADATA_KEY = "hexpipe.classifier"
INPUT_NAME = "window"
OUTPUT_NAME = "probs"
PHASE_SLICE = slice(OBS_SIZE, OBS_SIZE + 2)  # sin, cos of the gait phase
ACTION_SLICE = slice(OBS_SIZE + 2, OBS_SIZE + 4)
ACCEL_SLICE = slice(OBS_SIZE + 4, OBS_SIZE + 7)
N_FEATURES = OBS_SIZE + 7
FEATURE_NAMES: tuple[str, ...] = (
    *(f"obs.{r['field']}.{r['component']}" for r in layout_table()),
    "cpg.phase_sin", "cpg.phase_cos", "prev_action.0", "prev_action.1",
    "imu.accel.x", "imu.accel.y", "imu.accel.z")
assert len(FEATURE_NAMES) == N_FEATURES


def cpg_phase_rad(cpg) -> float:
    """The gait phase [rad] of the CPG's LF hip (0 = swing onset): the classifier's clock."""
    network = getattr(cpg, "network", cpg)
    return float(network.hip_phases()[0])


def feature_row(obs: np.ndarray, phase_rad: float, prev_action: np.ndarray,
                accel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """One feature row (N_FEATURES,) float32 (layout in the module docstring)."""
    from hexpipe.control.quaternion import remove_yaw

    row = np.empty(N_FEATURES, dtype=np.float32) if out is None else out
    row[:OBS_SIZE] = np.asarray(obs).reshape(OBS_SIZE)
    row[0:4] = remove_yaw(row[0:4])
    row[OBS_SIZE] = math.sin(phase_rad)
    row[OBS_SIZE + 1] = math.cos(phase_rad)
    row[ACTION_SLICE] = np.asarray(prev_action).reshape(2)
    row[ACCEL_SLICE] = np.asarray(accel).reshape(3)
    return row


def pipeline_accel(pipeline) -> np.ndarray:
    """The accelerometer of the frame the observation pipeline last saw [m/s^2]."""
    return pipeline.accel


class FeatureRing:
    """The last `window` feature rows, contiguous and oldest first, without copying.

    Every row is stored twice (at i and i + window), so rows [head, head + window) are always
    the window in order: `window()` is a view of shape (1, window, n_features).
    """

    def __init__(self, window: int, n_features: int = N_FEATURES) -> None:
        if window < 1:
            raise HexpipeError(f"classifier window must be >= 1 rows, got {window}")
        self.size, self.n_features = int(window), int(n_features)
        self._buf = np.zeros((2 * self.size, self.n_features), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        self._buf[:] = 0.0
        self._next = 0  # slot the next row goes to
        self.count = 0

    def push(self, row: np.ndarray) -> None:
        i = self._next
        self._buf[i] = row
        self._buf[i + self.size] = row
        self._next = (i + 1) % self.size
        self.count = min(self.count + 1, self.size)

    @property
    def full(self) -> bool:
        return self.count >= self.size

    def window(self) -> np.ndarray:
        """(1, window, n_features) float32 view, oldest row first."""
        start = self._next  # the oldest row once the ring is full
        return self._buf[start:start + self.size][None]


class TerrainClassifier:
    """The exported terrain classifier: a window of feature rows -> label probabilities."""

    def __init__(self, path: str | Path, intra_op_threads: int = 1) -> None:
        self.path = Path(path)
        if self.path.is_dir():  # a classifier folder (train-classifier --out) names its file
            if not (self.path / "classifier.onnx").is_file():
                raise HexpipeError(f"classifier folder {self.path} has no classifier.onnx; "
                                   "pass the .onnx file or the folder train-classifier wrote")
            self.path = self.path / "classifier.onnx"
        if not self.path.is_file():
            raise HexpipeError(f"classifier {self.path} does not exist; train one with "
                               "`hexpipe train-classifier --out models/classifier`")
        from hexpipe.runtime.policy import open_onnx_session

        self._session = open_onnx_session(self.path, intra_op_threads, "classifier ",
                                          "re-export it with `hexpipe train-classifier`")
        props = dict(self._session.get_modelmeta().custom_metadata_map)
        self.metadata = check_classifier_contract(
            self.path, props, [(i.name, i.shape) for i in self._session.get_inputs()],
            [(o.name, o.shape) for o in self._session.get_outputs()])
        self.labels: tuple[str, ...] = tuple(self.metadata["labels"])
        self.window = int(self.metadata["window"])
        self.n_features = int(self.metadata["n_features"])
        self.rate_hz = float(self.metadata["rate_hz"])
        self._out = np.zeros((1, len(self.labels)), dtype=np.float32)
        self._binding = None

    def __call__(self, window: np.ndarray) -> np.ndarray:
        """(1, window, n_features) float32 -> probabilities (n_labels,) float32."""
        x = np.ascontiguousarray(window, dtype=np.float32)
        if x.shape != (1, self.window, self.n_features):
            raise HexpipeError(f"classifier input has shape {x.shape}; {self.path.name} takes "
                               f"(1, {self.window}, {self.n_features})")
        return self._session.run([OUTPUT_NAME], {INPUT_NAME: x})[0][0]

    def describe(self) -> str:
        return (f"{self.path.name}: labels {list(self.labels)}, window {self.window} rows "
                f"x {self.n_features} features at {self.rate_hz:g} Hz")


def check_classifier_contract(path: Path, props: dict[str, str], inputs: list, outputs: list
                              ) -> dict:
    """The classifier's metadata (decoded), or one line saying why it does not fit the graph."""
    raw = props.get(METADATA_KEY)
    if raw is None:
        raise HexpipeError(f"classifier {path} carries no '{METADATA_KEY}' metadata; export it "
                           "with `hexpipe train-classifier`")
    try:
        meta = json.loads(raw)
    except json.JSONDecodeError:
        raise HexpipeError(f"classifier {path}: metadata '{METADATA_KEY}' is not JSON") from None
    missing = [k for k in ("labels", "window", "n_features", "rate_hz", "features")
               if k not in meta]
    if missing:
        raise HexpipeError(f"classifier {path}: metadata '{METADATA_KEY}' lacks "
                           f"{', '.join(missing)}; re-export it with `hexpipe train-classifier`")
    names_in = [n for n, _ in inputs]
    names_out = [n for n, _ in outputs]
    if names_in != [INPUT_NAME] or OUTPUT_NAME not in names_out:
        raise HexpipeError(f"classifier {path} has inputs {names_in} and outputs {names_out}; "
                           f"a hexpipe classifier takes '{INPUT_NAME}' and gives '{OUTPUT_NAME}'")
    shape = list(inputs[0][1])
    want = [meta["window"], meta["n_features"]]
    if len(shape) != 3 or shape[1:] != want:
        raise HexpipeError(f"classifier {path} takes input {shape} but its metadata says "
                           f"window {meta['window']} x {meta['n_features']} features; "
                           "re-export it with `hexpipe train-classifier`")
    if int(meta["n_features"]) != N_FEATURES or list(meta["features"]) != list(FEATURE_NAMES):
        raise HexpipeError(f"classifier {path} was trained on another feature layout "
                           f"({meta['n_features']} features) than this runtime builds "
                           f"({N_FEATURES}); retrain it with `hexpipe train-classifier`")
    out_shape = list(dict(outputs)[OUTPUT_NAME])
    if not out_shape or out_shape[-1] != len(meta["labels"]):
        raise HexpipeError(f"classifier {path} gives output {out_shape} for "
                           f"{len(meta['labels'])} labels {meta['labels']}")
    return meta


class SwitchLogic:
    """Hysteresis: the active label changes after `hysteresis` consecutive decisions for
    another label (one stray window does not switch the policy)."""

    def __init__(self, labels, hysteresis: int = 5, initial: str | None = None) -> None:
        self.labels = tuple(labels)
        if hysteresis < 1:
            raise HexpipeError(f"hysteresis must be >= 1 consistent windows, got {hysteresis}")
        self.hysteresis = int(hysteresis)
        self.initial = initial or self.labels[0]
        if self.initial not in self.labels:
            raise HexpipeError(f"initial terrain '{self.initial}' is not one of "
                               f"{list(self.labels)}")
        self.reset()

    def reset(self) -> None:
        self.active = self.previous = self.initial
        self.candidate, self.count = None, 0

    def update(self, label: str) -> bool:
        """One decision; True when it switches the active label."""
        if label == self.active:
            self.candidate, self.count = None, 0
            return False
        if label == self.candidate:
            self.count += 1
        else:
            self.candidate, self.count = label, 1
        if self.count < self.hysteresis:
            return False
        self.previous, self.active = self.active, label
        self.candidate, self.count = None, 0
        return True


def fade_weight(ticks_left: int, blend_ticks: int) -> float:
    """The new policy's share of the action at a handover tick with `ticks_left` of
    `blend_ticks` to go: 1 / (blend_ticks + 1) on the switch tick, rising linearly to 1."""
    return 1.0 - ticks_left / (blend_ticks + 1)


class PolicySwitcher:
    """The control loop's policy: classify the terrain every tick, act with that terrain's policy.

    Args:
        policies: one policy callable (obs -> action) per classifier label.
        classifier: a `TerrainClassifier` (or any callable window -> probs with `labels`,
            `window`, `n_features`).
        phase: callable giving the CPG's gait phase [rad] now (`cpg_phase_rad(cpg)`).
        accel: callable giving the last frame's accelerometer [m/s^2] (`pipeline.accel`);
            `bind(cpg, pipeline)` sets both from the loop's CPG and observation pipeline.
        hysteresis: consecutive decisions for a new label before the switch.
        blend_ticks: ticks over which the action cross-fades from the old policy to the new.
        initial: the label whose policy acts until the first switch (default: the first label).
        mappings: each label's CPG joint mapping (its gait shape: hip stroke, knee lift), when
            the policies trained with different ones (`runtime.policy_set.joint_mappings`); the
            bound CPG runs the active policy's, cross-faded over the handover as the action is.
            None / {}: one mapping for all (the CPG's own is never touched).
        rates: each label's nominal gait rate N0 [cycles/min], when the policies trained at
            different ones (`runtime.policy_set.nominal_rates`, e.g. a tuned CPG beside
            policies): the bound CPG's N0 (`CPGController.set_nominal_rate`) is the active
            policy's, cross-faded linearly with the action. None / {}: the CPG's own.
    """

    def __init__(self, policies: Mapping[str, Callable[[np.ndarray], np.ndarray]], classifier,
                 phase: Callable[[], float], *, hysteresis: int = 5, blend_ticks: int = 10,
                 initial: str | None = None,
                 accel: Callable[[], np.ndarray] | None = None,
                 mappings: Mapping | None = None, rates: Mapping | None = None) -> None:
        labels = tuple(classifier.labels)
        missing = [lab for lab in labels if lab not in policies]
        if missing:
            raise HexpipeError(f"no policy for terrain {', '.join(missing)} (the classifier can "
                               f"output {', '.join(labels)}; policies given: "
                               f"{', '.join(sorted(policies)) or 'none'})")
        if blend_ticks < 0:
            raise HexpipeError(f"blend_ticks must be >= 0, got {blend_ticks}")
        self.labels, self.policies, self.classifier = labels, dict(policies), classifier
        self.phase, self.accel, self.blend_ticks = phase, accel, int(blend_ticks)
        self.logic = SwitchLogic(labels, hysteresis, initial)
        self.mappings = dict(mappings or {})
        self.rates = {lab: float(r) for lab, r in (rates or {}).items()}
        for what, given in (("CPG joint mapping", self.mappings), ("nominal rate", self.rates)):
            absent = [lab for lab in labels if given and lab not in given]
            if absent:
                raise HexpipeError(f"no {what} for terrain {', '.join(absent)}; give one per "
                                   "classifier label or none")
        self._cpg = None
        self.ring = FeatureRing(classifier.window, classifier.n_features)
        self._row = np.zeros(classifier.n_features, dtype=np.float32)
        self.reset()

    @property
    def active(self) -> str:
        return self.logic.active

    def bind(self, cpg, pipeline) -> None:
        """Read the gait phase from `cpg` and the accelerometer from `pipeline` (the loop's or
        the env's ObservationPipeline): the one CPG runs on through every switch."""
        self.phase = lambda: cpg_phase_rad(cpg)
        self.accel = lambda: pipeline.accel
        self._cpg = cpg
        self._set_mapping(1.0)

    def _set_mapping(self, weight: float) -> None:
        """The bound CPG runs the active policy's mapping and nominal rate (`weight` of the way
        from the previous policy's during a handover)."""
        if self._cpg is None:
            return
        from hexpipe.cpg.mapping import blend_mappings, blend_rates

        fading = weight < 1.0 and self.logic.previous is not None
        active, previous = self.logic.active, self.logic.previous
        if self.rates:
            rate = self.rates[active]
            if fading:
                rate = blend_rates(self.rates[previous], rate, weight)
            self._cpg.set_nominal_rate(rate)
        if self.mappings:
            new = self.mappings[active]
            if fading:
                new = blend_mappings(self.mappings[previous], new, weight)
            self._cpg.set_mapping(new)

    def reset(self) -> None:
        self.ring.reset()
        self.logic.reset()
        self.blend_left = 0
        self.prev_action = np.zeros(2, dtype=np.float32)
        self.switches: list[dict] = []
        self.tick = 0
        self.decision: dict | None = None
        self._set_mapping(1.0)

    def observe(self, obs: np.ndarray) -> np.ndarray | None:
        """Push this tick's feature row; the label probabilities once the window is full."""
        if self.accel is None:
            raise HexpipeError("PolicySwitcher has no accelerometer source; bind it to the "
                               "loop's CPG and observation pipeline (switcher.bind(cpg, "
                               "pipeline))")
        feature_row(obs, self.phase(), self.prev_action, self.accel(), out=self._row)
        self.ring.push(self._row)
        return self.classifier(self.ring.window()) if self.ring.full else None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        probs = self.observe(obs)
        label = None if probs is None else self.labels[int(np.argmax(probs))]
        switched = label is not None and self.logic.update(label)
        if switched:
            self.blend_left = self.blend_ticks
            self.switches.append({"tick": self.tick, "from": self.logic.previous,
                                  "to": self.logic.active})
        action = np.asarray(self.policies[self.logic.active](obs), np.float32).reshape(-1)
        weight = 1.0
        if self.blend_left > 0:  # cross-fade: the old policy's share falls to 0 linearly
            weight = fade_weight(self.blend_left, self.blend_ticks)
            old = np.asarray(self.policies[self.logic.previous](obs), np.float32).reshape(-1)
            action = (weight * action + (1.0 - weight) * old).astype(np.float32)
            self.blend_left -= 1
        if self.mappings or self.rates:  # a no-op but on switches and handovers
            self._set_mapping(weight)
        self.prev_action = action
        self.decision = {
            "tick": self.tick, "label": label, "labels": list(self.labels),
            "probabilities": None if probs is None else [float(p) for p in probs],
            "active_policy": self.logic.active, "switched": bool(switched),
            "blend_weight": float(weight), "window_full": probs is not None}
        self.tick += 1
        return action


def policy_file(policies_dir: Path, label: str) -> Path | None:
    """DIR/<label>/policy.onnx (a model folder) or DIR/<label>.onnx (a deploy bundle)."""
    for cand in (Path(policies_dir) / label / "policy.onnx", Path(policies_dir) / f"{label}.onnx"):
        if cand.is_file():
            return cand
    return None


def load_policy_set(policies_dir: str | Path, labels, loader=None) -> dict:
    """One `OnnxPolicy` per label from `policies_dir`; one line if a label has none or the
    policies disagree on what the shared CPG and loop must be (periods, CPG network, action
    mapping, controller): one CPG keeps running through every switch (`spec_contract`)."""
    policies_dir = Path(policies_dir)
    if not policies_dir.is_dir():
        raise HexpipeError(f"--policies {policies_dir} is not a folder; give the folder that "
                           "holds <terrain>/policy.onnx for each terrain (e.g. models/)")
    if loader is None:
        from hexpipe.runtime.policy import OnnxPolicy as loader
    paths = {lab: policy_file(policies_dir, lab) for lab in labels}
    missing = [lab for lab, p in paths.items() if p is None]
    if missing:
        raise HexpipeError(f"--policies {policies_dir} has no policy for terrain "
                           f"{', '.join(missing)} (the classifier can output "
                           f"{', '.join(labels)}; expected {policies_dir}/<terrain>/policy.onnx)")
    policies = {lab: loader(p) for lab, p in paths.items()}
    first_label = next(iter(policies))
    # each policy runs at its own nominal rate (PolicySwitcher(rates=...))
    ref = spec_contract(policies[first_label].spec, free_rate=True)
    for lab, pol in policies.items():
        got = spec_contract(pol.spec, free_rate=True)
        for key in ref:
            if got[key] != ref[key]:
                raise HexpipeError(f"policy {paths[lab]} has {key} {got[key]} but "
                                   f"{paths[first_label]} has {ref[key]}; switched policies "
                                   "must share one CPG and one loop rate")
    return policies


def spec_contract(policy_spec, also_free: tuple[str, ...] = (), free_rate: bool = False) -> dict:
    """What one CPG and loop need the policies to agree on: the controller, the periods, the
    oscillator network (gait, rate, Hopf parameters, CPG step) and the action mapping but its
    start gate (and the `also_free` action-mapping keys a caller lets differ, e.g. the
    handover's heading_gain). Their joint mappings (gait shape: hip stroke, knee lift) may
    differ: the switcher runs the active policy's (`PolicySwitcher(mappings=...)`); so may the
    gait's rate with `free_rate` (`PolicySwitcher(rates=...)`)."""
    spec = policy_spec.to_dict()
    cpg = policy_spec.make_cpg().to_config()
    cpg.pop("mapping")
    if free_rate:
        cpg["gait"] = {k: v for k, v in cpg["gait"].items() if k not in ("rate_cpm", "period_s")}
    # The start gate acts only while a standing start's gait grows (~0.7 s), before the
    # classifier's first window is full: the run's loop takes the first policy's (one trained
    # with the filter in its loop, e.g. the shipped rocky one, has none).
    free = ("start_gate_radius", *also_free)
    mapping = {k: v for k, v in spec["action_mapping"].items() if k not in free}
    return {"controller": spec["controller"], "control": spec["control"], "cpg": cpg,
            "action_mapping": mapping}
