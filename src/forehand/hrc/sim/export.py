"""Export simulated workcell episodes as an Ego4D FHP dataset (clips + annotations).

Each episode: the person's hands (:mod:`forehand.hrc.sim.people`) and a robot touring inspection
poses (or holding home), rendered frame by frame by the overhead camera of a
:class:`~forehand.hrc.sim.scene.SimScene` in lock-step with simulation time at 30 fps (never wall
time). Per episode the appearance is randomised (``random_appearance``) and the camera's
position and look-at point are jittered; the jittered camera goes into the episode's Workcell,
so the renderer and the annotation pixels (``Camera.project`` of the palm centres) agree.

The pick-to-light cue is on by default (``ExportConfig.cue``): before every contact the
workpiece the hand will touch lights up in that hand's colour (cyan left, magenta right), about
2 s ahead (:func:`~forehand.hrc.sim.people.cue_schedule`, drawn by :meth:`SimScene.set_cue
<forehand.hrc.sim.scene.SimScene.set_cue>`). Without it nothing in the frames precedes a reach, so
the future the FHP samples ask for cannot be seen in their 2 s of video and a model trained on
them learns no more than that hands mostly stay put. :func:`render_frames` applies it, so the
export, :func:`~forehand.hrc.sim.replay.replay_episode` and the planning loop's
:func:`~forehand.hrc.scenario.forecast_sources.render_episode` show the same lights for the same episode.

Layout under ``out_dir`` (``annotations/`` is written last, so its presence means complete):

- ``annotations/fho_hands_{train,val,test_unannotated}.json`` and
  ``annotations/fho_hands_test_groundtruth.json``, ``cropped_videos_ant/<sample_id>.mp4``:
  the *contact* samples: for every contact, ``pre_frame = contact - randint(0..30)``,
  ``pre_15/30/45 = pre_frame - 15/30/45``, the clip is the 60 frames before ``pre_45``; a hand that is withdrawn or outside the image is
  missing in all three Ego4D ways (absent from ``boxes``, no ``boxes``, no ``contact_frame``).
  The test file has no boxes and no ``contact_frame``; its ground truth is the separate file.
- ``loop/`` is a second complete FHP dataset root with the same file names: the *loop* samples
  the robot's planning loop sees, one every ``loop_stride`` frames regardless of contacts. The
  observed window is frames ``e-60 .. e-1``; ``pre_45, pre_30, pre_15, pre_frame`` are
  ``e, e+15, e+30, e+45`` (+1/+16/+31/+46 from the window's last frame) and ``contact_frame``
  is the next contact of either hand at or after ``pre_45`` within ``loop_horizon`` frames,
  absent when none follows. (A separate root, because the FHP readers only know the standard
  split names; ``read_annotations(out_dir / "loop" / "annotations" / ...)`` reads it.)
- ``episodes/<clip_uid>.npz``: each episode's hand ground truth (:func:`~.episode.save_episode`);
  ``cameras.json``: per clip_uid its split, clip_id, frame offset and jittered camera;
  ``frame_sizes.json`` (clip_uid -> [height, width]); ``export_config.json``; ``workcell.toml``.

Episodes are split by index: the last ``round(test_fraction * n)`` are test, the
``round(val_fraction * n)`` before them val (at least one of each from 3 episodes on, one val
from 2), the rest train. Each episode is one canonical clip and one video.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from forehand.atomic import write_atomic
from forehand.forecasting.annotations import (
    annotation_document,
    sample_record,
    write_annotations,
    write_json_atomic,
)
from forehand.forecasting.fhp_format import (
    CLIP_FRAMES,
    FPS,
    KEYFRAME_OFFSETS_FRAMES,
    KEYFRAMES,
    MAX_CONTACT_LEAD,
    PRE_FRAME_OFFSET,
    TEST_GROUNDTRUTH,
    annotation_filename,
    pick_pre45,
    sample_id,
)
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.episode import pixels, save_episode, visible
from forehand.hrc.sim.people import (
    CueConfig,
    HandEpisode,
    PeopleConfig,
    cue_schedule,
    elbows,
    generate_episode,
)

CONFIG_FILE = "export_config.json"
BUSY_PERSON = PeopleConfig(rest_seconds=(0.5, 2.5), rest_probability=0.15, chain_probability=0.3)
SPLIT_FILES = ("train", "val", "test_unannotated")
LOOP_DIR = "loop"  # the loop samples: a second FHP dataset inside the first


@dataclass(frozen=True)
class ExportConfig:
    """Settings of :func:`export_fhp`. Sizes in pixels, durations in seconds, lengths in metres.

    ``loop_stride``: frames between loop samples (0: no loop samples); ``loop_horizon``: frames
    after ``pre_45`` within which a contact counts as the loop sample's ``contact_frame``;
    ``robot``: "inspect" (tour random inspection poses) or "home" (stand still);
    ``contact_dropout``: chance that a sample's ``contact_frame`` key is left out;
    ``cue``: the pick-to-light cue rendered into the frames (``CueConfig(enabled=False)``: none).
    """

    width: int = 320
    height: int = 240
    episode_seconds: float = 20.0
    val_fraction: float = 0.15
    test_fraction: float = 0.15
    loop_stride: int = 15
    loop_horizon: int = 90
    camera_position_jitter: float = 0.03
    camera_look_at_jitter: float = 0.03
    layout_jitter: float = 0.03  # metres: each workpiece moved by up to this along x and y
    randomise_appearance: bool = True
    # Shadows take about two thirds of the CPU rendering time; bulk export leaves them off.
    shadows: bool = False
    robot: str = "inspect"
    contact_dropout: float = 0.05
    crf: int = 18
    # A person working flat out (a hand at some workpiece 75 % of the time): more reaches and
    # contacts per rendered second than the loop's default person, so more to learn from.
    people: PeopleConfig = field(default_factory=lambda: BUSY_PERSON)
    # On by default: without it the frames do not show where a hand will go (module docstring).
    cue: CueConfig = field(default_factory=CueConfig)

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 32 or value % 2:
                raise ValueError(f"{name} must be an even integer >= 32, got {value!r}")
        shortest = (CLIP_FRAMES + PRE_FRAME_OFFSET + MAX_CONTACT_LEAD + 1) / FPS
        if not self.episode_seconds >= shortest:
            raise ValueError(
                f"episode_seconds must be at least {shortest:.2f} so that one sample fits, "
                f"got {self.episode_seconds}"
            )
        for name in ("val_fraction", "test_fraction", "contact_dropout"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.val_fraction + self.test_fraction >= 1.0:
            raise ValueError("val_fraction + test_fraction must be below 1 (some train)")
        for name in ("loop_stride", "loop_horizon", "crf"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        for name in ("camera_position_jitter", "camera_look_at_jitter", "layout_jitter"):
            if not 0.0 <= getattr(self, name) <= 0.2:
                raise ValueError(f"{name} must be in [0, 0.2] metres, got {getattr(self, name)}")
        if self.robot not in ("inspect", "home"):
            raise ValueError(f"robot must be 'inspect' or 'home', got {self.robot!r}")
        if isinstance(self.people, dict):
            object.__setattr__(self, "people", PeopleConfig(**self.people))
        if isinstance(self.cue, dict):  # as read back from export_config.json
            object.__setattr__(self, "cue", CueConfig(**self.cue))
        if not isinstance(self.cue, CueConfig):
            raise ValueError(f"cue must be a CueConfig, got {self.cue!r}")

    @property
    def episode_frames(self) -> int:
        return int(round(self.episode_seconds * FPS))

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_fhp` wrote and how fast it rendered."""

    out_dir: Path
    episodes: int
    frames_rendered: int
    render_seconds: float  # summed over the rendering processes
    total_seconds: float
    samples: dict[str, int]  # contact samples per split file
    loop_samples: dict[str, int]

    @property
    def frames_per_second(self) -> float:
        """Rendered frames per second of rendering time (per process, with several workers)."""
        return self.frames_rendered / self.render_seconds if self.render_seconds > 0 else 0.0

    @property
    def samples_per_minute(self) -> float:
        """Exported samples (contact + loop) per minute of the whole export."""
        total = sum(self.samples.values()) + sum(self.loop_samples.values())
        return 60.0 * total / self.total_seconds if self.total_seconds > 0 else 0.0


@dataclass(frozen=True)
class _Sample:
    """One sample of an episode: its ``pre_45`` clip frame, contact frame (or None) and how its
    missing hands are written (``empty_boxes[k]``: ``"boxes": []`` rather than no key)."""

    sample_id: str
    pre45: int
    contact: int | None
    empty_boxes: tuple[bool, ...]
    contact_key: bool

    @property
    def keyframes(self) -> tuple[int | None, ...]:
        return (*(self.pre45 + offset for offset in KEYFRAME_OFFSETS_FRAMES), self.contact)


@dataclass(frozen=True, eq=False)
class _Episode:
    split: str
    clip_id: int
    clip_uid: str
    video_uid: str
    frame_offset: int
    workcell: Workcell
    hands: HandEpisode
    pixels: np.ndarray  # (T, 2, 2)
    visible: np.ndarray  # (T, 2)
    samples: tuple[_Sample, ...]
    loop_samples: tuple[_Sample, ...]


SceneFactory = Callable[[Workcell, Any], Any]


def export_fhp(
    out_dir: str | Path,
    episodes: int,
    seed: int = 0,
    workcell: Workcell | None = None,
    config: ExportConfig | None = None,
    overwrite: bool = False,
    progress: bool = True,
    scene_factory: SceneFactory | None = None,
    workers: int = 1,
) -> ExportReport:
    """Simulate, render and export ``episodes`` episodes as an FHP dataset under ``out_dir``.

    Refuses a folder that already holds a dataset (``annotations/``) unless ``overwrite``.
    ``scene_factory(workcell, appearance)`` makes the renderer (default
    :class:`~forehand.hrc.sim.scene.SimScene`); it needs ``set_robot``, ``set_hands`` and
    ``render``, and ``set_cue`` while ``config.cue`` is enabled. Deterministic in ``seed``,
    whatever ``workers``: with more than one, episodes render in that many spawned processes
    (each episode draws only from its own seeds; a CPU renderer uses about one core), and
    ``scene_factory`` must then be picklable (a class or a module-level function).
    """
    from tqdm.auto import tqdm

    started = time.perf_counter()
    config = config or ExportConfig()
    workcell = workcell or Workcell()
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    out = Path(out_dir)
    _prepare(out, overwrite)
    splits = split_episodes(episodes, config)
    first_clip_id = int(np.random.default_rng([seed, 7]).integers(100, 900))
    jobs = [
        _Job(
            out, seed, index, workcell, config, splits[index], first_clip_id + index, scene_factory
        )
        for index in range(episodes)
    ]
    done: list[_Episode] = []
    frames_rendered, render_seconds = 0, 0.0
    bar = tqdm(total=episodes, desc="sim FHP export", unit="episode", disable=not progress)
    with _job_runner(workers) as run:
        for episode, frames, seconds in run(_export_episode, jobs):  # in index order
            done.append(episode)
            frames_rendered += frames
            render_seconds += seconds
            bar.update()
            bar.set_postfix(fps=f"{frames_rendered / max(render_seconds, 1e-9):.1f}")
    bar.close()
    _write_metadata(out, done, workcell, config)
    loop = _write_annotations(out / LOOP_DIR, done, seed, loop=True)
    samples = _write_annotations(out, done, seed, loop=False)
    return ExportReport(
        out_dir=out,
        episodes=episodes,
        frames_rendered=frames_rendered,
        render_seconds=render_seconds,
        total_seconds=time.perf_counter() - started,
        samples=samples,
        loop_samples=loop,
    )


@dataclass(frozen=True)
class _Job:
    """Everything one episode's export needs, picklable for a worker process."""

    out: Path
    seed: int
    index: int
    workcell: Workcell
    config: ExportConfig
    split: str
    clip_id: int
    scene_factory: SceneFactory | None


def _export_episode(job: _Job) -> tuple[_Episode, int, float]:
    """Simulate, render and write episode ``job.index``: (episode, frames, render seconds)."""
    config = job.config
    factory, appearance_of = _renderer(job.scene_factory)
    seeds = np.random.SeedSequence([job.seed, job.index]).spawn(5)
    streams = [np.random.default_rng(s) for s in seeds]
    cell = jitter_layout(jitter_camera(job.workcell, config, streams[0]), config, streams[0])
    hands = generate_episode(cell, config.people, config.episode_seconds, FPS, streams[1])
    appearance = appearance_of(streams[2], len(cell.workpieces), config)
    robot = _robot_path(cell, config, hands.num_frames, streams[3])
    tick = time.perf_counter()
    frames = render_frames(cell, hands, robot, factory(cell, appearance), config.cue)
    seconds = time.perf_counter() - tick
    episode = _make_episode(cell, hands, job.split, job.clip_id, streams[4], config)
    _write_clips(job.out, episode, frames, config)
    save_episode(job.out / "episodes" / f"{episode.clip_uid}.npz", hands, overwrite=True)
    return episode, len(frames), seconds


@contextlib.contextmanager
def _job_runner(workers: int):
    """``run(fn, jobs)`` yielding results in job order: here, or in ``workers`` processes.

    Spawned, not forked: a forked child would inherit any GL context the parent holds.
    """
    if workers == 1:
        yield map
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield pool.map


def split_episodes(count: int, config: ExportConfig) -> list[str]:
    """The split ("train", "val" or "test") of each episode index."""
    test = max(int(count >= 3), round(config.test_fraction * count))
    val = max(int(count >= 2), round(config.val_fraction * count))
    if config.test_fraction == 0:
        test = 0
    if config.val_fraction == 0:
        val = 0
    train = max(0, count - val - test)
    val = min(val, count - test)
    return ["train"] * train + ["val"] * val + ["test"] * (count - train - val)


def jitter_camera(workcell: Workcell, config: ExportConfig, rng: np.random.Generator) -> Workcell:
    """The workcell with its camera at the export size and its pose randomly offset."""
    camera = workcell.camera
    position = np.add(camera.position, rng.uniform(-1, 1, 3) * config.camera_position_jitter)
    look_at = np.add(camera.look_at, rng.uniform(-1, 1, 3) * config.camera_look_at_jitter)
    jittered = dataclasses.replace(
        camera,
        position=tuple(position),
        look_at=tuple(look_at),
        width=config.width,
        height=config.height,
    )
    return dataclasses.replace(workcell, camera=jittered)


def jitter_layout(workcell: Workcell, config: ExportConfig, rng: np.random.Generator) -> Workcell:
    """The workcell with every workpiece moved by up to ``layout_jitter`` along x and y.

    A draw that puts a piece off the table, on another or out of reach is redrawn (20 tries,
    then the layout stays as it was), so every exported layout passes the workcell's checks.
    """
    if config.layout_jitter <= 0:
        return workcell
    for _ in range(20):
        offsets = rng.uniform(-1, 1, (len(workcell.workpieces), 2)) * config.layout_jitter
        pieces = tuple(
            dataclasses.replace(piece, position=tuple(np.add(piece.position, offset)))
            for piece, offset in zip(workcell.workpieces, offsets)
        )
        try:
            return dataclasses.replace(workcell, workpieces=pieces)
        except ValueError:
            continue
    return workcell


DEFAULT_CUE = CueConfig()


def render_frames(
    workcell: Workcell,
    hands: HandEpisode,
    robot: np.ndarray,
    scene: Any,
    cue: CueConfig = DEFAULT_CUE,
    lights: np.ndarray | None = None,
) -> np.ndarray:
    """Render every frame once, in simulation time: (T, H, W, 3) uint8.

    ``cue`` (on by default) lights each contact's workpiece before the contact through
    ``scene.set_cue``; a scene without ``set_cue`` can only render with ``cue.enabled`` False.
    ``lights`` (T, n): the cue's state per frame, given instead of derived from ``hands`` (for
    frames picked out of a longer episode, whose contacts lie outside them).
    """
    from forehand.hrc.sim.scene import HandPose

    if lights is None:
        lights = cue_schedule(hands, cue)  # all dark when the cue is off
    elif np.shape(lights) != (hands.num_frames, len(workcell.workpieces)):
        raise ValueError(
            f"lights must be ({hands.num_frames}, {len(workcell.workpieces)}), got "
            f"{np.shape(lights)}"
        )
    can_light = callable(getattr(scene, "set_cue", None))
    if cue.enabled and not can_light:
        raise TypeError(
            f"{type(scene).__name__} has no set_cue(lit), so it cannot show the pick-to-light "
            "cue: give a scene that has one, or render with CueConfig(enabled=False)"
        )
    camera = workcell.camera
    frames = np.empty((hands.num_frames, camera.height, camera.width, 3), dtype=np.uint8)
    elbow = elbows(workcell, hands.positions)
    forearm = hands.positions - elbow
    wrist_yaw = _wrap(hands.yaw - np.arctan2(forearm[..., 1], forearm[..., 0]))
    try:
        for t in range(hands.num_frames):
            scene.set_robot(robot[t])
            poses = [
                HandPose(hands.positions[t, h], float(wrist_yaw[t, h]), elbow[t, h])
                if hands.present[t, h]
                else None
                for h in (0, 1)
            ]
            scene.set_hands(*poses)
            if can_light:  # also when off, so a scene lit by an earlier use goes dark
                scene.set_cue(lights[t])
            image = scene.render("overhead")
            if image.shape != frames.shape[1:]:
                raise RuntimeError(f"the scene rendered {image.shape}, expected {frames.shape[1:]}")
            frames[t] = image
    finally:
        close = getattr(scene, "close", None)
        if close is not None:
            close()
    return frames


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _renderer(scene_factory: SceneFactory | None):
    """The scene factory and how to draw an appearance for it (None without SimScene)."""
    if scene_factory is not None:

        def appearance(rng, count, config):
            return None

        return scene_factory, appearance
    from forehand.hrc.sim.scene import Appearance, SimScene, random_appearance

    def appearance(rng, count, config):
        look = random_appearance(rng, count) if config.randomise_appearance else Appearance()
        return replace(look, shadows=config.shadows)

    return SimScene, appearance


def _robot_path(
    workcell: Workcell, config: ExportConfig, frames: int, rng: np.random.Generator
) -> np.ndarray:
    """(T, 6) joint angles: home, or tours of inspection poses in random order, repeated."""
    home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
    if config.robot == "home":
        return np.repeat(home[None], frames, axis=0)
    from forehand.hrc.arm.ik import inspection_joints
    from forehand.hrc.arm.motion import timeline

    try:
        poses = inspection_joints(workcell)
    except ValueError:  # an inspection pose the arm cannot reach: the robot stays home
        return np.repeat(home[None], frames, axis=0)
    times = np.arange(frames) / FPS
    path = np.empty((frames, 6))
    start = 0.0
    while start <= times[-1]:
        order = rng.permutation(len(poses))[: rng.integers(1, len(poses) + 1)]
        visits = [(poses[k], workcell.workpieces[k].service_time) for k in order]
        tour = timeline(home, visits, workcell.robot.speed, workcell.robot.acceleration, start)
        mine = (times >= start) & (times <= tour.end)
        path[mine] = tour.position(times[mine])
        start = tour.end + rng.uniform(0.5, 2.0)
        idle = (times > tour.end) & (times < start)
        path[idle] = home
    return path


# ---------------------------------------------------------------------------------------------
# Samples


def _make_episode(
    workcell: Workcell,
    hands: HandEpisode,
    split: str,
    clip_id: int,
    rng: np.random.Generator,
    config: ExportConfig,
) -> _Episode:
    camera = Camera(workcell.camera)
    clip_uid, video_uid = _uuid(rng), _uuid(rng)
    frame_offset = int(rng.integers(0, 9000))
    seen = visible(hands, camera)
    return _Episode(
        split=split,
        clip_id=clip_id,
        clip_uid=clip_uid,
        video_uid=video_uid,
        frame_offset=frame_offset,
        workcell=workcell,
        hands=hands,
        pixels=pixels(hands, camera),
        visible=seen,
        samples=_contact_samples(hands, seen, clip_id, frame_offset, rng, config),
        loop_samples=_loop_samples(hands, clip_id, frame_offset, rng, config),
    )


def _uuid(rng: np.random.Generator) -> str:
    return str(uuid.UUID(int=int.from_bytes(rng.bytes(16), "big"), version=4))


def _contact_samples(
    hands: HandEpisode,
    seen: np.ndarray,
    clip_id: int,
    frame_offset: int,
    rng: np.random.Generator,
    config: ExportConfig,
) -> tuple[_Sample, ...]:
    """One sample per contact whose pre_45 has 60 frames before it; pre_45 frames unique."""
    samples: dict[int, _Sample] = {}
    for contact in hands.contacts:
        pre45 = pick_pre45(contact.frame, rng, samples)
        if pre45 is None:
            continue
        drop = rng.random() < config.contact_dropout or (
            not seen[contact.frame].any() and rng.random() < 1 / 3
        )
        samples[pre45] = _Sample(
            sample_id=sample_id(clip_id, pre45 + frame_offset),
            pre45=pre45,
            contact=contact.frame,
            empty_boxes=tuple(bool(v) for v in rng.random(len(KEYFRAMES)) < 0.5),
            contact_key=not drop,
        )
    return tuple(samples[key] for key in sorted(samples))


def _loop_samples(
    hands: HandEpisode,
    clip_id: int,
    frame_offset: int,
    rng: np.random.Generator,
    config: ExportConfig,
) -> tuple[_Sample, ...]:
    """A sample every ``loop_stride`` frames; contact = the next one within the horizon."""
    if config.loop_stride == 0:
        return ()
    samples = []
    for pre45 in range(CLIP_FRAMES, hands.num_frames - PRE_FRAME_OFFSET, config.loop_stride):
        contact = hands.next_contact(pre45, config.loop_horizon)
        samples.append(
            _Sample(
                sample_id=sample_id(clip_id, pre45 + frame_offset),
                pre45=pre45,
                contact=None if contact is None else contact.frame,
                empty_boxes=tuple(bool(v) for v in rng.random(len(KEYFRAMES)) < 0.5),
                contact_key=contact is not None,
            )
        )
    return tuple(samples)


# ---------------------------------------------------------------------------------------------
# Files


def _prepare(out: Path, overwrite: bool) -> None:
    prepare_fhp_folder(out, overwrite, CONFIG_FILE, extra=("episodes/*.npz",))


def prepare_fhp_folder(out: Path, overwrite: bool, config_file: str,
                       extra: tuple[str, ...] = ()) -> None:  # fmt: skip
    """Make the folders of an FHP dataset (contact and loop samples) under ``out``. A dataset
    already there is refused unless ``overwrite``; with it, when ``config_file`` says the
    dataset is forehand's own, the files its last run wrote are removed first (their samples
    would mix with the new ones), and so are the files of each ``extra`` glob (whose folder is
    made too)."""
    holds = [p for p in (out / "annotations", out / LOOP_DIR / "annotations") if p.exists()]
    if holds and not overwrite:
        raise FileExistsError(
            f"{out} already holds a dataset ({holds[0].relative_to(out)}/ exists); "
            "pass overwrite=True to replace it"
        )
    if holds and (out / config_file).is_file():  # ours: remove what the last run wrote
        for root in (out, out / LOOP_DIR):
            for path in (root / "annotations").glob("fho_hands_*.json"):
                path.unlink()
            for path in (root / "cropped_videos_ant").glob("*.mp4"):
                path.unlink()
        for pattern in extra:
            for path in out.glob(pattern):
                path.unlink()
    folders = ("cropped_videos_ant", f"{LOOP_DIR}/cropped_videos_ant")
    for folder in (*folders, *(str(Path(p).parent) for p in extra)):
        (out / folder).mkdir(parents=True, exist_ok=True)


def _write_clips(out: Path, episode: _Episode, frames: np.ndarray, config: ExportConfig) -> None:
    from forehand.forecasting.video import write_clip

    for root, samples in ((out, episode.samples), (out / LOOP_DIR, episode.loop_samples)):
        for sample in samples:
            observed = frames[sample.pre45 - CLIP_FRAMES : sample.pre45]
            write_clip(root / "cropped_videos_ant" / f"{sample.sample_id}.mp4", observed,
                       crf=config.crf)  # fmt: skip


def _write_metadata(
    out: Path, episodes: list[_Episode], workcell: Workcell, config: ExportConfig
) -> None:
    cameras = {
        e.clip_uid: {
            "split": e.split,
            "clip_id": e.clip_id,
            "frame_offset": e.frame_offset,
            "camera": json.loads(json.dumps(dataclasses.asdict(e.workcell.camera))),
        }
        for e in episodes
    }
    sizes = {e.clip_uid: [e.workcell.camera.height, e.workcell.camera.width] for e in episodes}
    write_json_atomic(out / "cameras.json", cameras)
    for root in (out, out / LOOP_DIR):
        write_json_atomic(root / "frame_sizes.json", sizes)
    write_json_atomic(out / CONFIG_FILE, config.to_dict())
    write_atomic(out / "workcell.toml", workcell.to_toml())


def _write_annotations(root: Path, episodes: list[_Episode], seed: int, loop: bool) -> dict:
    kind = "loop" if loop else "contact"
    description = f"forehand simulated workcell FHP data, {kind} samples (seed {seed})"

    def clips(split: str, annotated: bool) -> list[dict[str, Any]]:
        return [_clip_record(e, loop, annotated) for e in episodes if e.split == split]

    documents = {
        "train": clips("train", True),
        "val": clips("val", True),
        "test_unannotated": clips("test", False),
    }
    counts = {}
    for split, records in documents.items():
        document = annotation_document(split, records, description=description)
        write_annotations(root / "annotations" / annotation_filename(split), document, True)
        counts[split] = sum(len(clip["frames"]) for clip in records)
    groundtruth = annotation_document("test", clips("test", True), description=description)
    write_annotations(root / "annotations" / TEST_GROUNDTRUTH, groundtruth, overwrite=True)
    return counts


def _clip_record(episode: _Episode, loop: bool, annotated: bool) -> dict[str, Any]:
    samples = episode.loop_samples if loop else episode.samples
    return {
        "clip_id": episode.clip_id,
        "clip_uid": episode.clip_uid,
        "video_uid": episode.video_uid,
        "frames": [_frame_record(episode, sample, annotated) for sample in samples],
    }


def _frame_record(episode: _Episode, sample: _Sample, annotated: bool) -> dict[str, Any]:
    """Ego4D's frame record; unannotated: no boxes, no contact_frame, action ends at pre_frame."""
    keyframes = list(sample.keyframes)
    if not sample.contact_key:
        keyframes[-1] = None
    pre_frame = sample.pre45 + PRE_FRAME_OFFSET
    end = sample.contact if annotated and sample.contact is not None else pre_frame

    def hands(frame: int):
        return tuple(
            episode.pixels[frame, h] if episode.visible[frame, h] else None for h in (0, 1)
        )

    return sample_record(
        keyframes, hands, episode.frame_offset, end, annotated, sample.empty_boxes, FPS
    )
