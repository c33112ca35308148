"""Export simulated shifts as an FHP dataset: the video forecaster's frames as the loop sees them.

The shipped video forecaster was trained on the old episodes (:mod:`forehand.hrc.sim.export`:
one fixed cell, the pick-to-light cue on). The benchmark's shifts run in the redrawn cells of
the layout family (:func:`~forehand.hrc.cell.layouts.make_layout`) and show no cue. This module
makes training and test data from the shifts themselves:

- every seed is one shift (:func:`~forehand.hrc.scenario.shift.run_shift`, ``units`` units) with a
  recording robot (``planners[seed % 3]``) in a safety mode (``modes[(seed // 3) % 3]``), so
  the arm in the frames moves as the planners make it move;
- after the shift its frames are rendered by the loop's own renderer
  (:class:`~forehand.hrc.scenario.shift_frames.ShiftFrames`: the person's hands and the arm where
  it was, at the forecaster's 160 x 120, default appearance, no shadows, no cue);
- the samples are the loop's planning instants: one every ``stride`` frames of loop time from
  the robot's start, the observed window the 60 frames ending at the instant (exactly the frames
  :class:`~forehand.hrc.scenario.forecast_sources.LearnedForecast` hands the forecaster then), and
  the labels, computed from the shift's own future (training labels only: nothing a model sees
  is computed from it), the FHP loop samples' rule of :mod:`forehand.hrc.sim.export`:
  ``pre_45, pre_30, pre_15, pre_frame`` = ``e, e+15, e+30, e+45`` with ``e`` the frame after the
  window, both palm centres projected by the forecaster's camera (a hand absent or outside the
  image is missing), and ``contact_frame`` the next arrival of either hand (a step's ``arrive``
  frame, :class:`~forehand.hrc.sim.worker.StepRecord`) at or after ``pre_45`` within
  ``loop_horizon`` frames, missing when none follows;
- only the frames the forecaster's test-time sampler reads are rendered (the union of its 2
  temporal views of 8 frames, :func:`~forehand.hrc.scenario.forecast_sources.sampled_frames`:
  8 frames a second of shift, a quarter of them); a clip's other frames repeat the nearest
  rendered one (the training sampler, TSN, draws any frame of a segment: it then sees a frame
  at most 2 frames (67 ms) from the one it asked for).

Splits: dev seeds are ``train`` (and the last ``val_fraction`` of them ``val``); held-out seeds
are ``test``. Layout under ``out``: ``loop/`` is the FHP dataset root the training code reads
(``loop/annotations/fho_hands_{train,val,test_unannotated,test_groundtruth}.json``,
``loop/cropped_videos_ant/<sample_id>.mp4``); the root has the same files with no samples (the
old export's contact samples: a shift has no such thing); ``shifts/shift_<seed>.npz`` one per
shift (its truth, arrivals, the arm, the samples), written atomically after the shift's clips:
an interrupted export resumes with the shifts not yet there, and :func:`export_shifts` reuses
the shifts of a folder whose ``shift_export_config.json`` matches (a shift's recording does not
depend on its split or on the other seeds asked for). The annotations, of the seeds of the last
call, are written last.

It runs shifts, so it lies in the scenario (``tests/test_layout.py``); it reuses the FHP export
of :mod:`forehand.hrc.sim.export`.
"""

from __future__ import annotations

import dataclasses
import json
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forehand.atomic import atomic_path
from forehand.forecasting.annotations import write_json_atomic
from forehand.forecasting.fhp_format import (
    CLIP_FRAMES,
    FPS,
    KEYFRAMES,
    PRE_FRAME_OFFSET,
    sample_id,
)
from forehand.hrc.runtime.specs import VIDEO_FRAME
from forehand.hrc.scenario.episode_frames import with_image_size
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.scenario.shift_frames import ShiftFrames
from forehand.hrc.sim.export import LOOP_DIR, _Episode, _Sample, _write_annotations

CONFIG_FILE = "shift_export_config.json"
SHIFTS_DIR = "shifts"
SHIFT_CHECKPOINT = "forecaster_shift_xxs.pt"  # the video forecaster trained on these shifts
RECORDING_PLANNERS = ("reactive", "static", "proactive:knowable")
RECORDING_MODES = ("pfl", "ssm", "strict")


def shift_checkpoint() -> Path:
    """Where the video forecaster trained on the shifts' frames ships (absent unless it beat
    the baselines: ``scripts/train_shift_forecaster.py``); ``proactive:video`` should plan on
    it when it is there, the old ``forecaster_sim_xxs.pt`` staying reachable by path."""
    from importlib import resources

    return Path(str(resources.files("forehand") / "data" / SHIFT_CHECKPOINT))


@dataclass(frozen=True)
class ShiftExportConfig:
    """Settings of :func:`export_shifts` (frames, seconds)."""

    units: int = 8  # the benchmark's workload
    stride: int = 15  # frames between samples (0.5 s)
    loop_horizon: int = 90  # frames after pre_45 within which an arrival is the contact
    width: int = 160  # the video forecaster's camera (forehand.hrc.runtime.specs.VIDEO_FRAME)
    height: int = 120
    num_frames: int = 8  # the forecaster's sampler: frames per view, test-time views
    num_views: int = 2
    val_fraction: float = 0.15
    crf: int = 18
    planners: tuple[str, ...] = RECORDING_PLANNERS
    modes: tuple[str, ...] = RECORDING_MODES

    def __post_init__(self) -> None:
        for name in ("units", "stride", "loop_horizon", "num_frames", "num_views"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        object.__setattr__(self, "planners", tuple(self.planners))
        object.__setattr__(self, "modes", tuple(self.modes))
        if not self.planners or not self.modes:
            raise ValueError("planners and modes must not be empty")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))


@dataclass(frozen=True)
class ShiftExportReport:
    out_dir: Path
    shifts: int
    made: int  # shifts recorded by this call (the others were there already)
    frames_rendered: int  # by this call
    seconds: float
    samples: dict[str, int]


def robot_of(seed: int, config: ShiftExportConfig) -> tuple[str, str]:
    """(recording planner, safety mode) of shift ``seed``."""
    n = len(config.planners)
    return config.planners[seed % n], config.modes[(seed // n) % len(config.modes)]


def seed_splits(dev: Sequence[int], heldout: Sequence[int], val_fraction: float) -> dict[int, str]:
    """{seed: "train" | "val" | "test"}: held-out seeds test, the last ``val_fraction`` of the
    dev seeds (at least one from 2 on) val, the rest train."""
    dev = [int(s) for s in dev]
    val = 0 if val_fraction == 0 else max(int(len(dev) >= 2), round(val_fraction * len(dev)))
    out = {s: "train" for s in dev[: len(dev) - val]}
    out |= {s: "val" for s in dev[len(dev) - val :]}
    out |= {int(s): "test" for s in heldout}
    if len(out) != len(dev) + len(heldout):
        raise ValueError("a seed is both dev and held-out, or given twice")
    return out


def sample_frames(shift_frames: int, warm: int, config: ShiftExportConfig) -> list[int]:
    """The ``pre_45`` shift frames of the samples: the frame after the window the loop reads at
    loop time ``k * stride / fps`` (k = 0, 1, ...), while ``pre_frame`` is in the shift."""
    return [
        e
        for e in range(warm + 1, shift_frames, config.stride)
        if e - CLIP_FRAMES >= 0 and e + PRE_FRAME_OFFSET < shift_frames
    ]


def view_offsets(config: ShiftExportConfig) -> np.ndarray:
    """The clip frames the forecaster's test-time views read (as the loop samples them)."""
    from forehand.forecasting.sampling import EvenViewSampler

    sampler = EvenViewSampler(num_frames=config.num_frames, num_views=config.num_views,
                              clip_frames=CLIP_FRAMES)  # fmt: skip
    return np.unique(np.concatenate([sampler(v) for v in range(config.num_views)]))


def next_arrival(arrivals: np.ndarray, frame: int, horizon: int) -> int | None:
    """The first of the sorted ``arrivals`` at or after ``frame``, within ``horizon`` frames."""
    k = int(np.searchsorted(arrivals, frame))
    if k < len(arrivals) and arrivals[k] - frame <= horizon:
        return int(arrivals[k])
    return None


class _ArmRecorder:
    """An observer of :func:`run_shift`: the arm's joints at every hand read (once a step)."""

    def __init__(self) -> None:
        self.path: list[np.ndarray] = []

    def __call__(self, workcell, worker, board, hands, robot) -> None:
        self.robot = robot
        hands.listeners.append(self._heard)

    def _heard(self, now: float, report) -> None:
        self.path.append(self.robot.q.copy())


Renderer = Callable[[Any, Any, list, int, list[int]], np.ndarray]


def loop_renderer(cell, worker, arm_path, warm, frames):
    """The loop's frames (:class:`~forehand.hrc.scenario.shift_frames.ShiftFrames`) at ``frames``."""
    shift_frames = ShiftFrames(cell, worker, arm_path, warm)
    try:
        return shift_frames[np.asarray(frames, dtype=int)]
    finally:
        shift_frames.close()


def forecaster_cell(seed: int, family=None):
    """The layout of shift ``seed`` with the video forecaster's camera size."""
    from forehand.hrc.cell.layouts import LayoutFamily, make_layout

    return with_image_size(make_layout(int(seed), family or LayoutFamily()), VIDEO_FRAME)


def record_shift(out: Path, seed: int, split: str, config: ShiftExportConfig,
                 render: Renderer | None = None, family=None) -> int:  # fmt: skip
    """Run, render and write shift ``seed`` (module docstring); returns the frames rendered."""
    from forehand.forecasting.video import write_clip

    render = render or loop_renderer
    cell = forecaster_cell(seed, family)
    if (cell.camera.width, cell.camera.height) != (config.width, config.height):
        raise ValueError(f"the loop's video frames are {cell.camera.width}x"
                         f"{cell.camera.height}, the config asks {config.width}x{config.height}")  # fmt: skip
    planner, mode = robot_of(seed, config)
    recorder = _ArmRecorder()
    shift = ShiftConfig(units=config.units)
    run = run_shift(cell, seed, planner, shift, safety_mode=mode, observer=recorder)
    worker = run.worker
    warm = int(round(shift.warmup_seconds * worker.fps))
    history = np.array(worker.history, dtype=np.float64).reshape(-1, 2, 3)
    arrivals = np.array(sorted(r.arrive for r in worker.steps
                               if 0 <= r.arrive < len(history)), dtype=int)  # fmt: skip
    pre45 = sample_frames(len(history), warm, config)
    offsets = view_offsets(config)
    wanted = sorted({int(e - CLIP_FRAMES + o) for e in pre45 for o in offsets})
    images = dict(zip(wanted, render(cell, worker, recorder.path, warm, wanted))) if wanted else {}
    rng = np.random.default_rng([int(seed), 0x5E1F])
    contacts, empty = [], []
    clips = out / LOOP_DIR / "cropped_videos_ant"
    clips.mkdir(parents=True, exist_ok=True)
    rendered = np.array(wanted, dtype=int)
    for e in pre45:
        contacts.append(next_arrival(arrivals, e, config.loop_horizon))
        empty.append(rng.random(len(KEYFRAMES)) < 0.5)
        window = np.arange(e - CLIP_FRAMES, e)
        # every clip frame: the nearest rendered frame of this window (itself where rendered)
        mine = rendered[(rendered >= window[0]) & (rendered <= window[-1])]
        nearest = mine[np.abs(window[:, None] - mine[None, :]).argmin(axis=1)]
        write_clip(clips / f"{sample_id(int(seed), e)}.mp4", [images[int(g)] for g in nearest],
                   crf=config.crf)  # fmt: skip
    camera = json.dumps(dataclasses.asdict(cell.camera))
    record = {
        "seed": np.array(int(seed)), "split": np.array(split), "planner": np.array(planner),
        "mode": np.array(mode), "warm": np.array(warm), "history": history,
        "arrivals": arrivals, "arm": np.array(recorder.path, dtype=np.float64).reshape(-1, 6),
        "pre45": np.array(pre45, dtype=int),
        "contact": np.array([-1 if c is None else c for c in contacts], dtype=int),
        "empty_boxes": np.array(empty, dtype=bool).reshape(-1, len(KEYFRAMES)),
        "camera": np.array(camera), "finished": np.array(bool(run.board.finished)),
        "loop_seconds": np.array(float(run.log.times[-1])),
    }  # fmt: skip
    path = out / SHIFTS_DIR / f"shift_{int(seed)}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, **record)
    return len(wanted)


def load_shift(path: str | Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _episode(record: dict[str, Any]) -> _Episode:
    """The export's episode of one shift record (the loop samples only)."""
    from forehand.hrc.cell.camera import Camera, CameraConfig

    seed = int(record["seed"])
    camera = Camera(CameraConfig(**json.loads(str(record["camera"]))))
    history = record["history"]
    pixels = camera.project(history)
    present = np.isfinite(history).all(axis=-1)
    seen = present & camera.in_image(pixels)
    rng = np.random.default_rng([seed, 0x0C11])
    clip_uid, video_uid = (str(uuid.UUID(int=int.from_bytes(rng.bytes(16), "big"), version=4))
                           for _ in range(2))  # fmt: skip
    samples = tuple(
        _Sample(
            sample_id=sample_id(seed, int(e)),
            pre45=int(e),
            contact=None if not 0 <= c < len(history) else int(c),
            empty_boxes=tuple(bool(v) for v in empty),
            contact_key=bool(0 <= c < len(history)),
        )
        for e, c, empty in zip(record["pre45"], record["contact"], record["empty_boxes"])
    )
    return _Episode(split=str(record["split"]), clip_id=seed, clip_uid=clip_uid,
                    video_uid=video_uid, frame_offset=0, workcell=None, hands=None,
                    pixels=pixels, visible=seen, samples=(), loop_samples=samples)  # fmt: skip


def export_shifts(
    out: str | Path,
    dev_seeds: Sequence[int],
    heldout_seeds: Sequence[int],
    config: ShiftExportConfig | None = None,
    workers: int = 1,
    progress: bool = True,
    render: Renderer | None = None,
    family=None,
) -> ShiftExportReport:
    """Record the shifts of ``dev_seeds`` (train/val) and ``heldout_seeds`` (test) into
    ``out`` (module docstring). A folder holding an export made with other settings is
    refused; shifts already recorded there are kept. ``render(cell, worker, arm_path, warm,
    frames)`` -> (n, H, W, 3) uint8 replaces the loop's renderer (tests). ``workers`` > 1
    records shifts in that many spawned processes (``render`` must then be picklable)."""
    from tqdm.auto import tqdm

    started = time.perf_counter()
    config = config or ShiftExportConfig()
    out = Path(out)
    splits = seed_splits(dev_seeds, heldout_seeds, config.val_fraction)
    config_path = out / CONFIG_FILE
    if config_path.is_file() and json.loads(config_path.read_text()) != config.to_dict():
        raise FileExistsError(f"{config_path}: {out} holds a shift export made with other "
                              "settings; pick another folder")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(config_path, config.to_dict())
    for root in (out, out / LOOP_DIR):  # complete only once annotations/ is written again
        for path in (root / "annotations").glob("fho_hands_*.json"):
            path.unlink()
    todo = [s for s in splits if not (out / SHIFTS_DIR / f"shift_{s}.npz").is_file()]
    jobs = [(out, s, splits[s], config, render, family) for s in todo]
    frames = 0
    bar = tqdm(total=len(jobs), desc="shift FHP export", unit="shift", disable=not progress)
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            frames += _record_job(job)
            bar.update()
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            for made in pool.map(_record_job, jobs):
                frames += made
                bar.update()
    bar.close()
    # a shift's recording does not depend on its split: the split is this call's
    records = [load_shift(out / SHIFTS_DIR / f"shift_{s}.npz") | {"split": np.array(splits[s])}
               for s in splits]  # fmt: skip
    episodes = [_episode(r) for r in records]
    sizes = {e.clip_uid: [config.height, config.width] for e in episodes}
    cameras = {e.clip_uid: {"split": e.split, "clip_id": e.clip_id, "frame_offset": 0,
                            "camera": json.loads(str(r["camera"])), "planner": str(r["planner"]),
                            "mode": str(r["mode"])}
               for e, r in zip(episodes, records)}  # fmt: skip
    write_json_atomic(out / "cameras.json", cameras)
    for root in (out, out / LOOP_DIR):
        write_json_atomic(root / "frame_sizes.json", sizes)
    (out / "cropped_videos_ant").mkdir(exist_ok=True)
    samples = _write_annotations(out / LOOP_DIR, episodes, 0, loop=True)
    _write_annotations(out, [dataclasses.replace(e, loop_samples=()) for e in episodes], 0,
                       loop=True)  # fmt: skip
    return ShiftExportReport(out, len(splits), len(todo), frames,
                             time.perf_counter() - started, samples)  # fmt: skip


def _record_job(job) -> int:
    out, seed, split, config, render, family = job
    return record_shift(out, seed, split, config, render, family)
