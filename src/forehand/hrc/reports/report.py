"""The demo's pictures: Gantt charts, key-frame panels and an annotated video of one episode.

* :func:`gantt_png`: per workpiece, the true hand occupancy (grey) against the robot's visits
  (travel light blue, service green) and the supervisor's pauses (red), over simulation time.
* :func:`keyframes_png`: overhead frames at a few planning instants, like the paper's Figure 1:
  the true hands at the five key times in green, the forecast in blue (numbered 1..5 = p3, p2,
  p1, p, contact), the planned order written on top.
* :func:`episode_video`: the episode rendered with the robot where it really was, the latest
  forecast and the plan drawn over every frame.

Only the frames shown are rendered, without the key light's shadows by default: on the CPU
(Mesa llvmpipe) a shadowed frame takes three times as long (about 40 ms against 12 ms, with
a 1024 shadow map), shadows at these image sizes are blocky and add nothing the charts
need, and the forecaster's own frames have none either, so the report shows what it saw.

matplotlib (Agg) draws the charts; the video overlay is drawn with Pillow, which matplotlib
depends on. Both are imported only here, so ``forehand --help`` stays fast.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Executor
from pathlib import Path

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.run import EpisodeLog, true_future
from forehand.hrc.runtime.timing import TimeLedger
from forehand.hrc.scenario.episode_frames import EpisodeFrames

# Forecasts are table points, drawn at palm height.
from forehand.hrc.scenario.forecast_sources import PALM_HEIGHT
from forehand.hrc.sim.people import HandEpisode

TRUE_RGB = (40, 200, 60)
FORECAST_RGB = (40, 110, 255)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _runs(mask: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """(start, duration) in seconds of every run of True in a per-frame mask."""
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]]).astype(np.int8)
    edges = np.diff(padded)
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(a * dt, (b - a) * dt) for a, b in zip(starts, ends)]


def gantt_png(
    path: Path, log: EpisodeLog, episode: HandEpisode, workcell: Workcell, title: str
) -> Path:
    """Robot visits against hand occupancy per workpiece (see the module docstring)."""
    plt = _pyplot()
    names = [piece.name for piece in workcell.workpieces]
    end = log.makespan if math.isfinite(log.makespan) else float(log.times[-1])
    fig, ax = plt.subplots(figsize=(10, 0.6 * len(names) + 1.6))
    for w in range(len(names)):
        y = len(names) - 1 - w
        ax.broken_barh(_runs(episode.occupancy[:, w], 1 / episode.fps), (y - 0.4, 0.8),
                       color="0.75", label="hand occupancy" if w == 0 else None)  # fmt: skip
    previous_end = 0.0
    for k, visit in enumerate(log.visits):
        y = len(names) - 1 - visit.workpiece
        ax.broken_barh([(previous_end, visit.arrival - previous_end)], (y - 0.15, 0.3),
                       color="#9ecae1", label="travel (and waiting)" if k == 0 else None)  # fmt: skip
        ax.broken_barh([(visit.service_start, visit.end - visit.service_start)], (y - 0.25, 0.5),
                       color="#31a354", label="inspection" if k == 0 else None)  # fmt: skip
        previous_end = visit.end
    first = True
    for target in range(len(names)):
        mask = log.paused & (log.target == target)
        runs = _runs(mask, log.dt)
        if runs:
            y = len(names) - 1 - target
            ax.broken_barh(runs, (y + 0.3, 0.12), color="#de2d26",
                           label="paused by the supervisor" if first else None)  # fmt: skip
            first = False
    ax.axvline(end, color="k", lw=1, ls="--", label=f"makespan {end:.1f} s")
    ax.set_yticks(range(len(names)), names[::-1])
    ax.set_xlabel("simulation time (s)")
    ax.set_xlim(0, max(end, 1.0) + 1.0)
    ax.set_title(f"{title}: {log.safety_stops} safety stops, {log.paused_seconds:.1f} s paused")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=5, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def forecast_pixels(forecast: HandForecast, camera: Camera) -> np.ndarray:
    """(2, 5, 2) the forecast's key points in ``camera``'s pixels (NaN where unknown or unlikely):
    its table-plane metres when filled (any camera), else its own pixels."""
    likely = np.asarray(forecast.existence) >= 0.5
    if forecast.positions_m is not None:
        points = np.asarray(forecast.positions_m, dtype=np.float64)
        world = np.concatenate([points, np.full(points.shape[:-1] + (1,), PALM_HEIGHT)], -1)
        pixels = camera.project(world)
    else:
        scale = np.array([camera.size[1] / forecast.frame_size[1],
                          camera.size[0] / forecast.frame_size[0]])  # fmt: skip
        pixels = np.asarray(forecast.positions_px, dtype=np.float64) * scale
    return np.where(likely[..., None], pixels, np.nan)


def true_pixels(episode: HandEpisode, time: float, camera: Camera) -> np.ndarray:
    """(2, 5, 2) the true hands at the five key times after ``time`` (NaN = absent)."""
    frame = min(int(round(time * episode.fps)), episode.num_frames - 1)
    points, _ = true_future(episode, frame)  # (5, 2, 3)
    return camera.project(points).transpose(1, 0, 2)


def _order_text(log: EpisodeLog, time: float, names: Sequence[str]) -> str:
    decisions = [d for t, d in log.decisions if t <= time + 1e-9]
    if not decisions:
        return "plan: -"
    order = " > ".join(names[w] for w in decisions[-1].order) or "home"
    return f"plan: {order}"


def keyframes_png(
    path: Path,
    frames: Sequence[np.ndarray],
    times: Sequence[float],
    episode: HandEpisode,
    forecasts: Sequence[HandForecast | None],
    log: EpisodeLog,
    camera: Camera,
    workcell: Workcell,
) -> Path:
    """Panels of overhead frames: true future hands green, the forecast blue (module docstring)."""
    plt = _pyplot()
    names = [piece.name for piece in workcell.workpieces]
    fig, axes = plt.subplots(1, len(frames), figsize=(3.6 * len(frames), 3.4), squeeze=False)
    for ax, image, time, forecast in zip(axes[0], frames, times, forecasts):
        ax.imshow(image)
        ax.set_xlim(0, image.shape[1])
        ax.set_ylim(image.shape[0], 0)  # points outside the image stay outside the panel
        truth = true_pixels(episode, time, camera)
        for h in range(2):
            ax.plot(*truth[h].T, "o-", color=np.array(TRUE_RGB) / 255, ms=4, lw=1)
            if forecast is not None:
                guess = forecast_pixels(forecast, camera)[h]
                ax.plot(*guess.T, "s--", color=np.array(FORECAST_RGB) / 255, ms=4, lw=1)
                for k, (u, v) in enumerate(guess):
                    if np.isfinite(u):
                        ax.annotate(str(k + 1), (u, v), color="white", fontsize=6,
                                    ha="center", va="center")  # fmt: skip
        ax.set_title(f"t = {time:.1f} s   {_order_text(log, time, names)}", fontsize=8)
        ax.set_axis_off()
    fig.suptitle("true future hands (green) and forecast (blue), key times 1-5", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _latest(history: Sequence[tuple[float, HandForecast | None]], time: float):
    latest = None
    for t, forecast in history:
        if t > time + 1e-9:
            break
        latest = forecast
    return latest


def episode_video(
    path: Path,
    workcell: Workcell,
    episode: HandEpisode,
    log: EpisodeLog,
    history: Sequence[tuple[float, HandForecast | None]],
    seconds: float | None = None,
    progress=None,
    shadows: bool = False,
    ledger: TimeLedger | None = None,
    fps: float | None = None,
    executor: Executor | None = None,
    parts: int = 2,
) -> Path:
    """The episode with the robot's real joint path, the latest forecast and the plan drawn on
    (``workcell``'s camera sets the size; ``seconds`` caps the length). ``fps``: frames per
    second of the video (default the episode's; fewer shows the episode frame nearest each
    video frame's time, and only those are rendered). Frames are rendered a second at a time
    as they are written; ``shadows``: the key light's shadows (three times the rendering time
    on the CPU); ``ledger`` counts the rendering as ``render``. ``executor``: a spawned process
    pool to render and draw the frames on, in ``parts`` consecutive stretches at once (the
    same frames, byte for byte: each frame is rendered from the episode and the log alone)."""
    from forehand.forecasting.video import write_clip

    end = log.makespan + 1.0 if math.isfinite(log.makespan) else float(log.times[-1])
    if seconds is not None:
        end = min(end, seconds)
    count = min(int(end * episode.fps), episode.num_frames)
    fps = episode.fps if fps is None else float(fps)
    if not 0 < fps <= episode.fps:
        raise ValueError(f"video fps must be in (0, {episode.fps:g}], the episode's, got {fps}")
    shown = np.round(np.arange(int(count * fps / episode.fps)) * episode.fps / fps).astype(int)
    shown = shown[shown < count]
    if executor is None or parts < 2 or len(shown) < 2 * parts:
        frames = _video_frames(workcell, episode, log, history, shown, shadows, ledger,
                               chunk=max(int(round(fps)), 1), progress=progress)  # fmt: skip
        return write_clip(path, frames, fps=fps)
    stretches = np.array_split(shown, parts)
    futures = [executor.submit(_video_stretch, (workcell, episode, log, tuple(history),
                                                stretch, shadows))
               for stretch in stretches]  # fmt: skip
    rendered = []
    waiting = ledger.start("render") if ledger is not None else None  # (and drawing on them)
    for future, stretch in zip(futures, stretches):
        rendered.append(future.result())
        if progress is not None:
            for _ in stretch:
                progress()
    if waiting is not None:
        ledger.stop(waiting)
    return write_clip(path, (frame for images in rendered for frame in images), fps=fps)


def _video_stretch(job) -> np.ndarray:
    """A worker's stretch of the video: its annotated frames."""
    workcell, episode, log, history, shown, shadows = job
    return np.stack(list(_video_frames(workcell, episode, log, history, shown, shadows, None)))


def _video_frames(workcell, episode, log, history, shown, shadows, ledger, chunk: int = 15,
                  progress=None):  # fmt: skip
    """The annotated frames ``shown`` (episode frame numbers), rendered ``chunk`` at a time."""
    from PIL import Image, ImageDraw

    camera = workcell.make_camera()
    names = [piece.name for piece in workcell.workpieces]
    steps = _log_steps(episode, log, np.arange(episode.num_frames))
    frames = _episode_frames(workcell, episode, log.q[steps], shadows, ledger)

    def annotate(frame: np.ndarray, f: int) -> np.ndarray:
        time = f / episode.fps
        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image)
        forecast = _latest(history, time)
        if forecast is not None:
            for u, v in forecast_pixels(forecast, camera).reshape(-1, 2):
                if np.isfinite(u):
                    draw.rectangle([u - 3, v - 3, u + 3, v + 3], outline=FORECAST_RGB, width=2)
        for u, v in true_pixels(episode, time, camera)[:, 0]:
            if np.isfinite(u):
                draw.ellipse([u - 3, v - 3, u + 3, v + 3], outline=TRUE_RGB, width=2)
        status = "PAUSED" if log.paused[steps[f]] else ""
        draw.rectangle([0, 0, image.width, 14], fill=(0, 0, 0))
        draw.text((3, 1), f"{time:5.1f} s  {_order_text(log, time, names)}  {status}",
                  fill=(255, 255, 255))  # fmt: skip
        return np.asarray(image)

    try:
        for first in range(0, len(shown), chunk):
            batch = shown[first : first + chunk]
            for f, frame in zip(batch, frames.render(batch)):
                yield annotate(frame, int(f))
                if progress is not None:
                    progress()
    finally:
        frames.close()


def _log_steps(episode: HandEpisode, log: EpisodeLog, frames: np.ndarray) -> np.ndarray:
    """The log's step at each of the episode's ``frames`` (the last step after the log ends)."""
    return np.clip(np.round(np.asarray(frames) / episode.fps / log.dt).astype(int), 0,
                   len(log.q) - 1)  # fmt: skip


def _episode_frames(workcell, episode, robot_path, shadows: bool, ledger) -> EpisodeFrames:
    from forehand.hrc.sim.scene import Appearance

    return EpisodeFrames(workcell, episode, robot_path, Appearance(shadows=shadows), ledger=ledger)


def frames_at(
    workcell: Workcell,
    episode: HandEpisode,
    log: EpisodeLog,
    times: Sequence[float],
    shadows: bool = False,
    ledger: TimeLedger | None = None,
) -> np.ndarray:
    """(len(times), H, W, 3) overhead frames at ``times``, the robot where the log has it (just
    those frames are rendered; ``shadows`` and ``ledger`` as for :func:`episode_video`)."""
    frames = np.clip(np.round(np.asarray(times) * episode.fps).astype(int), 0,
                     episode.num_frames - 1)  # fmt: skip
    steps = _log_steps(episode, log, np.arange(episode.num_frames))
    with _episode_frames(workcell, episode, log.q[steps], shadows, ledger) as source:
        return source.render(frames)
