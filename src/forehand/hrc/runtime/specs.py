"""What a planner or forecaster spec names, and the forecaster it resolves to: the one place.

Planner specs (:func:`parse_planner`): ``static``, ``reactive``, ``gate-first`` (=
``priority:gate``, the fixed baseline that serves the inspection the person waits for first),
``priority:RULE[+DELAYs]`` and ``proactive:FORECAST``. A forecaster spec (the ``FORECAST``
part, ``forehand bench collab --forecaster``, ``[demo] forecaster``) is one of:

- a simulation forecast, :data:`FORECASTS` (``routine``, ``knowable``, ``perfect``,
  ``constant-velocity``): made from the simulated shift by
  :func:`forehand.hrc.scenario.shift_forecasts.make_forecast`, never in a real cell;
- ``track`` or a track forecaster's checkpoint ``.pt`` (:func:`is_track_forecaster`): the track
  forecaster (:mod:`forehand.hrc.tracks`), :func:`track_forecaster` for a workcell;
- ``video`` / ``default`` or a video forecaster's checkpoint ``.pt``
  (:func:`is_video_forecaster`): the video forecaster on overhead frames,
  :func:`video_forecaster` (one per process) or :func:`load_forecaster` (``perfect`` there: no
  forecaster, the paper scenario's true future).

A ``.pt`` is told apart by what it holds (:func:`checkpoint_kind`). Loading imports torch, so
it happens only when a forecaster is asked for, never when this module is imported.
"""

from __future__ import annotations

import warnings
from importlib import resources
from pathlib import Path

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.occupancy_config import OccupancyConfig

BASE_PLANNERS = ("static", "reactive", "gate-first")
# Priority rules that need nothing but the planning state: buildable from their spec alone.
STATE_RULES = ("fifo", "tour", "gate")
# The forecasts a simulated shift makes from its own truth (forehand.hrc.scenario.shift_forecasts)
FORECASTS = ("routine", "knowable", "perfect", "constant-velocity")
VIDEO_FRAME = (160, 120)  # the shipped video forecaster's camera size (as forehand demo renders)
# The occupancy's uncertainty growth on the video forecaster's forecasts: its test M.Disp of
# about 12 px at 160 x 120 is about 0.1 m on the table.
LEARNED_OCCUPANCY = OccupancyConfig(uncertainty_growth=0.05, max_growth=0.10)
DEFAULT_CHECKPOINT = "forecaster_sim_xxs.pt"  # the shipped video forecaster, in forehand/data


def parse_planner(spec: str) -> tuple[str, str | None]:
    """``"proactive:routine"`` -> ``("proactive", "routine")``; ValueError naming the spec."""
    name, _, arg = spec.partition(":")
    if name == "gate-first" and not arg:  # the fixed baseline of the cell's work
        return "priority", "gate"
    if name in BASE_PLANNERS and not arg:
        return name, None
    if name == "proactive":
        if arg not in FORECASTS and not is_video_forecaster(arg) and not is_track_forecaster(arg):
            raise ValueError(
                f"planner {spec!r}: proactive needs a forecast, one of {', '.join(FORECASTS)}, "
                f"'track' (the shipped track forecaster), 'video' (the shipped video "
                f"forecaster) or a checkpoint .pt (e.g. proactive:track)"
            )
        return name, arg
    if name == "priority" and arg:
        return name, arg
    raise ValueError(
        f"unknown planner {spec!r}; known: static, reactive, gate-first, priority:RULE, "
        f"proactive:FORECAST ({', '.join(FORECASTS)})"
    )


def is_track_forecaster(arg: str) -> bool:
    """``track`` (the shipped checkpoint) or a track forecaster's checkpoint file."""
    if arg == "track":
        return True
    return arg.endswith(".pt") and checkpoint_kind(arg) == "track"


def is_video_forecaster(arg: str) -> bool:
    """``video``/``default`` (the shipped checkpoint) or a video forecaster's checkpoint."""
    if arg in ("default", "video"):
        return True
    return arg.endswith(".pt") and checkpoint_kind(arg) != "track"


_KINDS: dict[str, str] = {}


def checkpoint_kind(path: str) -> str:
    """"track" or "video" (a file that cannot be read counts as video: its loader says why)."""
    if path not in _KINDS:
        from forehand.forecasting.checkpoint import load_weights  # torch
        from forehand.forecasting.track_train import CHECKPOINT_KIND  # torch

        try:
            state = load_weights(path)
            kind = "track" if isinstance(state, dict) and state.get("kind") == CHECKPOINT_KIND else "video"
        except (OSError, ValueError):
            kind = "video"
        _KINDS[path] = kind
    return _KINDS[path]


def track_checkpoint(arg: str) -> str:
    """The checkpoint file of a track forecaster spec."""
    if arg == "track":
        from forehand.hrc.tracks.forecaster import DEFAULT_TRACK_CHECKPOINT  # torch

        if not DEFAULT_TRACK_CHECKPOINT.is_file():
            raise FileNotFoundError(f"{DEFAULT_TRACK_CHECKPOINT}: no track forecaster ships "
                                    "with this install")  # fmt: skip
        return str(DEFAULT_TRACK_CHECKPOINT)
    return arg


_TRACK_MODELS: dict[str, object] = {}  # loaded once per process


def track_forecaster(arg: str, workcell: Workcell):
    """The TrackForecaster of spec ``arg`` for ``workcell``, sharing one loaded network per
    checkpoint."""
    from forehand.hrc.tracks.forecaster import TrackForecaster  # torch

    path = track_checkpoint(arg)
    if path not in _TRACK_MODELS:
        _TRACK_MODELS[path] = TrackForecaster(path, workcell)
    shared = _TRACK_MODELS[path]
    return shared.for_workcell(workcell)


def default_checkpoint() -> Path:
    """Where the shipped default forecaster lies (it may be absent in a source checkout)."""
    return Path(str(resources.files("forehand") / "data" / DEFAULT_CHECKPOINT))


def load_forecaster(spec: str, threads: int | None = None):
    """(forecaster or None for perfect forecasts, a description). ``spec``: "perfect",
    "default" (the shipped checkpoint; perfect with a warning when it is absent) or a path
    (FileNotFoundError / ValueError naming it when missing or not a matching checkpoint)."""
    if spec == "perfect":
        return None, "perfect forecasts (the true future at the key times)"
    path = default_checkpoint() if spec == "default" else Path(spec)
    if spec == "default" and not path.is_file():
        warnings.warn(
            f"no default forecaster at {path} (make it with `python "
            "scripts/train_default_forecaster.py`); the demo uses perfect forecasts",
            RuntimeWarning,
            stacklevel=2,
        )
        return None, "perfect forecasts (no default forecaster shipped)"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: forecaster checkpoint not found")
    import torch

    from forehand.forecasting.predictor import Forecaster  # torch

    if threads is not None:
        torch.set_num_threads(threads)
    return Forecaster.from_checkpoint(path, device="cpu"), f"learned forecaster {path.name}"


_FORECASTERS: dict[str, object] = {}  # loaded once per process


def video_forecaster(arg: str):
    """The video forecaster of spec ``arg`` (``video``/``default`` or a checkpoint), loaded
    once per process on one torch thread."""
    if arg not in _FORECASTERS:
        forecaster, _ = load_forecaster("default" if arg == "video" else arg, threads=1)
        if forecaster is None:
            raise FileNotFoundError("no default forecaster ships with this install")
        _FORECASTERS[arg] = forecaster
    return _FORECASTERS[arg]
