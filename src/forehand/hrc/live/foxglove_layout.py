"""The Foxglove layout shipped as ``configs/foxglove_layout.json``, built here from the channels.

Panels: the camera frame with the palms and forecast key points drawn on it (Image panel:
``/camera/image`` with its calibration and the ``/camera/hands`` and ``/camera/forecast``
annotations); the 3D scene of the table and workpieces (``/cell``), the arm's capsules
(``/robot/arm``), the palms (``/hands``) and the forecast paths (``/forecast``) in the ``world``
frame; the newest plan (Raw Messages on ``/plan.decision``) with its solve time and next
workpiece plotted; the stage latencies plotted; the supervisor's events (Log panel).

The JSON is the app's own layout format (``configById`` panels and a ``layout`` split tree), what
*Import from file...* in the Foxglove app's layout menu reads. ``python -m
forehand.hrc.live.foxglove_layout > configs/foxglove_layout.json`` writes it again; a test checks
the shipped file is this module's output.
"""

from __future__ import annotations

import json
from typing import Any

from forehand.hrc.recording import channels as ch

STAGES = ("capture_to_report", "perception", "plan", "forecast", "forecast_age", "loop_interval")


def _series(value: str, label: str) -> dict[str, Any]:
    return {"value": value, "label": label, "enabled": True, "timestampMethod": "receiveTime"}


def layout() -> dict[str, Any]:
    """The layout as the app's JSON (module docstring)."""
    image = {
        "imageMode": {
            "imageTopic": ch.CAMERA_IMAGE,
            "calibrationTopic": ch.CAMERA_CALIBRATION,
            "annotations": {ch.CAMERA_HANDS: {"visible": True},
                            ch.CAMERA_FORECAST: {"visible": True}},  # fmt: skip
        },
    }
    scene = {
        "followTf": ch.WORLD_FRAME,
        "scene": {"enableStats": False},
        "cameraState": {"distance": 2.6, "perspective": True, "phi": 55.0, "thetaOffset": -30.0,
                        "target": [0.0, 0.1, 0.0], "targetOffset": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01,
                        "far": 50.0},  # fmt: skip
        "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid",
                            "frameId": ch.WORLD_FRAME, "size": 2.0, "divisions": 20,
                            "position": [0.0, 0.0, -0.001]}},  # fmt: skip
        "topics": {topic: {"visible": True}
                   for topic in (ch.CELL_SCENE, ch.ROBOT_ARM, ch.HANDS_SCENE, ch.FORECAST_SCENE,
                                 ch.ROBOT_TOOL)},  # fmt: skip
    }
    plan = {"topicPath": f"{ch.PLAN}.decision", "expansion": "all", "diffEnabled": False}
    plan_plot = {
        "paths": [_series(f"{ch.PLAN}.decision.solve_seconds", "solve (s)"),
                  _series(f"{ch.PLAN}.decision.order[0]", "next workpiece")],  # fmt: skip
        "showLegend": True, "xAxisVal": "timestamp", "followingViewWidth": 60,
    }  # fmt: skip
    latency_plot = {
        "paths": [_series(f'{ch.LATENCY}{{stage=="{stage}"}}.seconds', stage) for stage in STAGES],
        "showLegend": True, "xAxisVal": "timestamp", "followingViewWidth": 30,
    }  # fmt: skip
    log = {"topicToRender": ch.LOG, "minLogLevel": 1}
    return {
        "configById": {
            "Image!camera": image,
            "3D!cell": scene,
            "RawMessages!plan": plan,
            "Plot!plan": plan_plot,
            "Plot!latency": latency_plot,
            "Log!events": log,
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "column",
            "splitPercentage": 62,
            "first": {"direction": "row", "splitPercentage": 50,
                      "first": "Image!camera", "second": "3D!cell"},  # fmt: skip
            "second": {
                "direction": "row", "splitPercentage": 34,
                "first": {"direction": "column", "splitPercentage": 60,
                          "first": "RawMessages!plan", "second": "Plot!plan"},
                "second": {"direction": "row", "splitPercentage": 60,
                           "first": "Plot!latency", "second": "Log!events"},
            },  # fmt: skip
        },
    }


def layout_json() -> str:
    return json.dumps(layout(), indent=2) + "\n"


def topics_used(value: Any = None) -> set[str]:
    """Every channel the layout names (topics and the topics of message paths)."""
    value = layout() if value is None else value
    found: set[str] = set()
    if isinstance(value, dict):
        for key, item in value.items():
            if isinstance(key, str) and key.startswith("/"):
                found.add(key)
            found |= topics_used(item)
    elif isinstance(value, list):
        for item in value:
            found |= topics_used(item)
    elif isinstance(value, str) and value.startswith("/"):
        topic = value.split("{")[0].split(".")[0]
        found.add(topic)
    return found


if __name__ == "__main__":
    print(layout_json(), end="")
