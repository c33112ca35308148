"""The channels of a session recording: topic names, encodings and the JSON schemas.

Two kinds of channel. *Exact* channels carry the loop's contracts as JSON
(:mod:`forehand.hrc.recording.codec`; message encoding ``json``, schema encoding
``jsonschema``, which Foxglove shows as a tree) and are what replay and the training-data
exports read. *Visual* channels carry the same moments as Foxglove's protobuf schemas
(``foxglove.CompressedImage``, ``foxglove.SceneUpdate``, ...), so the Foxglove app draws them in
its Image and 3D panels without anything from forehand. The workcell's TOML text is an MCAP
attachment (:data:`WORKCELL_ATTACHMENT`), the session's metadata an MCAP metadata record
(:data:`METADATA_NAME`); :data:`WORKCELL` stands for the attachment where channels are named.
"""

from __future__ import annotations

import json

# exact (JSON)
HAND_REPORT = "/hands/report"
FORECAST_DATA = "/forecast/data"
PLAN = "/plan"
ROBOT_STATE = "/robot/state"
ROBOT_COMMAND = "/robot/command"
SUPERVISOR_EVENT = "/supervisor/event"
LATENCY = "/latency"
# visual (Foxglove protobuf)
CAMERA_IMAGE = "/camera/image"  # foxglove.CompressedImage, JPEG
CAMERA_CALIBRATION = "/camera/calibration"  # foxglove.CameraCalibration, once per frame size
HANDS_SCENE = "/hands"  # foxglove.SceneUpdate: a sphere at each palm seen
FORECAST_SCENE = "/forecast"  # foxglove.SceneUpdate: per hand its key points as a line strip
ROBOT_JOINTS = "/robot/joints"  # foxglove.JointStates
ROBOT_TOOL = "/robot/tool"  # foxglove.FrameTransform world -> flange
LOG = "/log"  # foxglove.Log: the supervisor's events, for Foxglove's Log panel
CAMERA_HANDS = "/camera/hands"  # foxglove.ImageAnnotations: a circle at each palm seen
CAMERA_FORECAST = "/camera/forecast"  # foxglove.ImageAnnotations: per hand its key points
CELL_SCENE = "/cell"  # foxglove.SceneUpdate: the table and the workpieces, at the start
ROBOT_ARM = "/robot/arm"  # foxglove.SceneUpdate: the arm's capsules (the supervisor's)
# not a channel: the attachment holding the workcell
WORKCELL = "/workcell"
WORKCELL_ATTACHMENT = "workcell.toml"
METADATA_NAME = "forehand.session"

WORLD_FRAME = "world"
CAMERA_FRAME = "camera"
TOOL_FRAME = "flange"

_NUMBER = {"type": ["number", "null", "string"], "description": "null: NaN"}
_NUMBERS = {"type": "array", "items": _NUMBER}
_MATRIX = {"type": "array", "items": _NUMBERS}
_CUBE = {"type": "array", "items": _MATRIX}
_COMMAND = {
    "type": "object",
    "properties": {
        "type": {
            "type": "string",
            "enum": ["MoveJ", "Dwell", "Pause", "Resume", "Stop", "SetSpeed"],
        },  # fmt: skip
        "q": _NUMBERS,
        "speed": _NUMBER,
        "acceleration": _NUMBER,
        "seconds": _NUMBER,
        "fraction": _NUMBER,
    },
    "required": ["type"],
}
_FORECAST = {
    "type": "object",
    "properties": {
        "t0": _NUMBER,
        "key_names": {"type": "array", "items": {"type": "string"}},
        "key_offsets": _NUMBERS,
        "positions_px": _CUBE,
        "existence": _MATRIX,
        "contact_probability": _NUMBER,
        "frame_size": {"type": "array", "items": {"type": "integer"}},
        "positions_m": {"type": ["array", "null"]},
        "uncertainty_m": {"type": ["array", "null"]},
        "occupancy": {"type": ["object", "null"]},
    },
    "required": [
        "t0",
        "key_offsets",
        "positions_px",
        "existence",
        "contact_probability",
        "frame_size",
    ],  # fmt: skip
}


def _object(title: str, properties: dict) -> dict:
    return {"title": title, "type": "object", "properties": properties,
            "required": list(properties)}  # fmt: skip


SCHEMAS: dict[str, dict] = {
    HAND_REPORT: _object("forehand.HandReport", {
        "time": _NUMBER, "positions_m": _MATRIX,
        "visible": {"type": "array", "items": {"type": "boolean"}}, "confidence": _NUMBERS,
    }),
    FORECAST_DATA: _object("forehand.TimedHandForecast", {"time": _NUMBER, "forecast": _FORECAST}),
    PLAN: _object("forehand.Plan", {
        "time": _NUMBER,
        "state": {"type": "object", "properties": {
            "time": _NUMBER, "robot_node": {"type": "integer"},
            "remaining": {"type": "array", "items": {"type": "integer"}},
            "hands_now_m": _MATRIX, "forecast": {"type": ["object", "null"]},
            "robot_q": {"type": ["array", "null"]}, "moving_to": {"type": ["integer", "null"]},
        }},
        "decision": {"type": "object", "properties": {
            "order": {"type": "array", "items": {"type": "integer"}},
            "planned_starts": _NUMBERS,
            "infeasible": {"type": "array", "items": {"type": "integer"}},
            "depart_at": _NUMBER, "retarget": {"type": "boolean"}, "note": {"type": "string"},
            "solve_seconds": _NUMBER, "extras": {"type": "object"},
        }},
    }),
    ROBOT_STATE: _object("forehand.RobotObservation", {
        "time": _NUMBER, "q": _NUMBERS, "qd": _NUMBERS, "tcp_pose": _MATRIX,
        "paused": {"type": "boolean"}, "stopping": {"type": "boolean"},
        "busy": {"type": "boolean"}, "current": {"type": "string"}, "speed_fraction": _NUMBER,
        "events": {"type": "array", "items": {"type": "object", "properties": {
            "time": _NUMBER, "kind": {"type": "string"}, "command": _COMMAND}}},
    }),
    ROBOT_COMMAND: _object("forehand.RobotCommand", {"time": _NUMBER, "command": _COMMAND}),
    SUPERVISOR_EVENT: _object("forehand.SupervisorEvent", {
        "time": _NUMBER, "kind": {"type": "string"}, "text": {"type": "string"},
        "fields": {"type": "object"},
    }),
    LATENCY: _object("forehand.Latency", {
        "time": _NUMBER, "stage": {"type": "string"}, "seconds": _NUMBER,
    }),
}  # fmt: skip

EXACT_CHANNELS = tuple(SCHEMAS)


def schema_bytes(topic: str) -> bytes:
    """The JSON Schema of an exact channel, as the MCAP schema record's data."""
    return json.dumps(SCHEMAS[topic], separators=(",", ":")).encode("utf-8")
