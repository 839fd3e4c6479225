"""JSON Schemas of hexpipe's JSON channels, so Foxglove (and any jsonschema tool) can type them.

A channel's schema is inferred from its first message (field names and JSON types; numbers may
be null, which is how a NaN is stored) and carries a description of the known fields. Nothing is
`required` and extra fields are allowed, so later messages with more fields still validate.
"""

from __future__ import annotations

from typing import Any

DRAFT = "https://json-schema.org/draft/2020-12/schema"

DESCRIPTIONS: dict[str, dict[str, str]] = {
    "/hexpipe/observation": {
        "": "The policy's observation vector and the estimator's parts of it.",
        "obs": "Observation vector (46 floats, the layout of hexpipe.control.observation).",
        "stance": "Stance flag per leg (LF, RF, LM, RM, LR, RR).",
        "lin_vel_est_mps": "Estimated body linear velocity [m/s] (body frame).",
        "v_leg_mps": "Leg-odometry body velocity [m/s].",
        "tilt_deg": "Body tilt from vertical [deg].",
    },
    "/hexpipe/action": {
        "": "The policy's raw action and the CPG command it maps to.",
        "action": "Raw policy action (tanh-squashed, in [-1, 1]).",
        "rate_cpm": "Gait rate command [cycles/min].",
        "hip_scale": "Hip amplitude scale per side.",
        "policy": "True when a policy ran (false: open-loop CPG).",
        "safety_state": "State of the safety layer.",
    },
    "/hexpipe/cpg_state": {
        "": "CPG oscillator states, gait parameters and the joint targets [rad].",
        "targets_rad": "Joint targets from the CPG, 18 joints in hexpipe order [rad].",
    },
    "/hexpipe/safety": {"": "Safety layer events: state changes, trips and their reasons."},
    "/hexpipe/ground_truth": {"": "Sim only: world position, velocity and contacts."},
    "/hexpipe/joint_read_stamps": {
        "": "When each joint reading of the /joint_states message with the same stamp was "
            "taken (the servo bus reads joints round-robin, so readings differ in age).",
        "read_offset_s": "Per joint (the /joint_states message's name order), read time minus "
                         "that message's header stamp [s]; >= 0 (the header stamp is the oldest "
                         "reading); null: never read.",
    },
    "/hexpipe/terrain": {
        "": "Terrain classifier decision each tick and the policy acting (policy switching).",
        "tick": "Control tick since the start.",
        "label": "Terrain the classifier picks this tick (null until its window is full).",
        "labels": "The classifier's labels, the order of `probabilities`.",
        "probabilities": "Classifier output per label (null until its window is full).",
        "active_policy": "Terrain whose policy acts (changes after N consistent decisions).",
        "switched": "True on the tick the active policy changed.",
        "blend_weight": "Share of the active policy in the action (< 1 while cross-fading).",
        "window_full": "True once the classifier's window holds enough ticks.",
    },
}

_NUM = {"type": ["number", "null"]}
# Channels whose first message may hold nulls: their schema is written out, not inferred.
FIXED: dict[str, dict] = {
    "/hexpipe/terrain": {"type": "object", "properties": {
        "tick": _NUM, "label": {"type": ["string", "null"]},
        "labels": {"type": "array", "items": {"type": "string"}},
        "probabilities": {"type": ["array", "null"], "items": _NUM},
        "active_policy": {"type": "string"}, "switched": {"type": "boolean"},
        "blend_weight": _NUM, "window_full": {"type": "boolean"}}},
}


def _schema_of(value: Any) -> dict:
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": ["number", "null"]}
    if isinstance(value, float):
        return {"type": ["number", "null"]}
    if value is None:
        return {}  # unknown yet: any value
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, dict):
        return {"type": "object",
                "properties": {str(k): _schema_of(v) for k, v in value.items()}}
    if isinstance(value, (list, tuple)):
        items = [_schema_of(v) for v in value]
        if items and all(i == items[0] for i in items):
            return {"type": "array", "items": items[0]}
        return {"type": "array"}
    return {}


def infer(topic: str, message: dict) -> dict:
    """The JSON Schema of `topic` from its first (already JSON-decoded) message."""
    schema = FIXED.get(topic) or _schema_of(message)
    schema = {"$schema": DRAFT, "title": topic, **schema}
    notes = DESCRIPTIONS.get(topic, {})
    if notes.get(""):
        schema["description"] = notes[""]
    if "properties" in schema:  # copies: FIXED stays as written
        schema["properties"] = {name: ({**prop, "description": notes[name]} if name in notes
                                       else prop)
                                for name, prop in schema["properties"].items()}
    return schema
