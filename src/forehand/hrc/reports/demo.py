"""``forehand demo``: a held-out shift per planner, then every planner on the paper's scenario.

First a short held-out shift of a person with a routine for static, reactive, and the
proactive planner on the shipped track forecaster (``forehand/data/track_forecaster.pt``, made
by ``scripts/train_track_forecaster.py``) and on knowable forecasts
(:mod:`forehand.hrc.reports.demo_shifts`: ``shift_gantt.png``, ``shift_comparison.md`` and ``deviation_gain.png``, the benchmark's
throughput gain over reactive against the deviation rate). Then the paper's scenario: the
default workcell (4 workpieces, the paper's layout), seeded hand episodes, and the five
planners (static, reactive, paper, proactive, oracle) under the same safety supervisor. The
forecast-driven planners use the default forecaster that ships with the package
(``forehand/data/forecaster_sim_xxs.pt``, trained on the simulated workcell by
``scripts/train_default_forecaster.py``) on frames rendered from the overhead camera, or
perfect forecasts (``forecaster = "perfect"``; also the fallback, with a warning, when no
checkpoint ships). The report folder holds:

* ``summary.json`` (settings, per-planner aggregates, per-episode metrics, loop-step timing,
  and where the demo's time went: render, forecast, plan, report, other) and ``summary.csv``
  (one row per planner and episode), ``comparison.md`` (the table printed);
* ``gantt_<planner>.png``: robot visits against hand occupancy per workpiece, first episode;
* ``keyframes.png``: overhead frames of the first episode with true (green) and forecast (blue)
  hands at the five key times, and the proactive plan;
* ``episode.mp4``: the first episode with the proactive robot, forecast and plan overlaid
  (``video_seconds`` at ``video_fps``).

Rendering is what a demo on the CPU spends its time on, so only what is looked at is
rendered: the frames the forecaster samples (8 of every 2 s window, at the 160 x 120 it was
trained on, each episode once for all planners), the key frames and the video's frames,
without shadows unless ``video_shadows`` (see :mod:`forehand.hrc.reports.report`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import statistics
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forehand.hrc.bench.suite import PLANNER_NAMES, SuiteRun, run_suite, spawn_pool
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.paper_mapping import PAPER_NUM_REGIONS
from forehand.hrc.reports.demo_shifts import SubmittedShifts, run_shifts, write_shift_report
from forehand.hrc.reports.report import episode_video, frames_at, gantt_png, keyframes_png
from forehand.hrc.runtime.metrics import aggregate, format_table
from forehand.hrc.runtime.specs import load_forecaster, parse_planner
from forehand.hrc.runtime.timing import TimeLedger, format_breakdown
from forehand.hrc.scenario.episode_frames import with_image_size

TIME_PARTS = ("render", "forecast", "plan", "report")  # summary["time"], then "other"


@dataclass(frozen=True)
class DemoConfig:
    """What ``forehand demo`` runs (loadable from TOML, ``[demo]`` keys = these fields)."""

    # A held-out shift of a person with a routine, per planner (forehand.hrc.reports.demo_shifts)
    shift_units: int = 4
    shift_planners: tuple[str, ...] = ("static", "reactive", "gate-first", "proactive:track",
                                       "proactive:knowable")  # fmt: skip
    episodes: int = 6
    seconds: float = 45.0  # per episode: the person stays about as long as the robot works
    first_seed: int = 0
    planners: tuple[str, ...] = PLANNER_NAMES
    forecaster: str = "default"  # "default" (the shipped checkpoint), "perfect", or a path
    # The camera size the forecaster was trained on (scripts/train_default_forecaster.py
    # exports 160 x 120; the checkpoint records only the network's 112 px input).
    forecaster_frame: tuple[int, int] = (160, 120)
    video_size: tuple[int, int] = (320, 240)
    video_seconds: float = 20.0
    # Half the simulation's 30 fps: every other frame, half the video's rendering time.
    video_fps: int = 15
    # The key light's shadows in the video and key frames: three times the rendering time.
    video_shadows: bool = False
    keyframes: int = 4
    # The forecaster runs on this many CPU threads: the small model gains nothing from more,
    # and two threads stall each other when another job shares the cores.
    torch_threads: int = 1
    # Episodes run in this many processes (each with one torch thread): the default uses both
    # of the reference machine's cores; 1 runs everything here.
    workers: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "planners", tuple(self.planners))
        object.__setattr__(self, "shift_planners", tuple(self.shift_planners))
        for spec in self.shift_planners:
            parse_planner(spec)
        if not (isinstance(self.shift_units, int) and self.shift_units >= 1):
            raise ValueError(f"demo.shift_units must be a whole number >= 1, got {self.shift_units!r}")
        object.__setattr__(self, "forecaster_frame", tuple(int(v) for v in self.forecaster_frame))
        object.__setattr__(self, "video_size", tuple(int(v) for v in self.video_size))
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ValueError(f"demo.episodes must be a whole number >= 1, got {self.episodes!r}")
        for name in ("seconds", "video_seconds"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"demo.{name} must be positive, got {getattr(self, name)}")
        unknown = [p for p in self.planners if p not in PLANNER_NAMES]
        if unknown or not self.planners:
            raise ValueError(
                f"demo.planners: unknown {unknown or 'none given'}; known: {', '.join(PLANNER_NAMES)}"
            )
        if any(v % 2 for v in self.video_size):
            raise ValueError(f"demo.video_size must be even (H.264), got {self.video_size}")
        if not (isinstance(self.video_fps, int) and 1 <= self.video_fps <= 30):
            raise ValueError(
                f"demo.video_fps must be a whole number in 1..30 (the simulation's), got "
                f"{self.video_fps!r}"
            )
        if not isinstance(self.video_shadows, bool):
            raise ValueError(
                f"demo.video_shadows must be true or false, got {self.video_shadows!r}"
            )
        if not 1 <= self.keyframes <= 8:
            raise ValueError(f"demo.keyframes must be in 1..8, got {self.keyframes}")
        if not (isinstance(self.workers, int) and self.workers >= 1):
            raise ValueError(f"demo.workers must be a whole number >= 1, got {self.workers!r}")
        if not (isinstance(self.torch_threads, int) and self.torch_threads >= 1):
            raise ValueError(
                f"demo.torch_threads must be a whole number >= 1, got {self.torch_threads!r}"
            )


def _prepare(out: Path, overwrite: bool) -> None:
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"{out} already holds a report; pass --overwrite or pick --out")
    out.mkdir(parents=True, exist_ok=True)


def run_demo(
    out: str | Path = "forehand_demo",
    config: DemoConfig | None = None,
    workcell: Workcell | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> dict:
    """Run the suite, write the report folder ``out``; returns the summary (also summary.json)."""
    from tqdm import tqdm

    config = config or DemoConfig()
    out = Path(out)
    _prepare(out, overwrite)
    started = time.perf_counter()
    ledger = TimeLedger()
    forecaster, source = load_forecaster(config.forecaster, config.torch_threads)
    workcell = workcell or Workcell()
    planners = config.planners
    if "paper" in planners and len(workcell.workpieces) != PAPER_NUM_REGIONS:
        warnings.warn(
            f"the paper's mapping has {PAPER_NUM_REGIONS} image regions; this workcell has "
            f"{len(workcell.workpieces)} workpieces, so the paper planner is left out",
            RuntimeWarning,
            stacklevel=2,
        )
        planners = tuple(p for p in planners if p != "paper")
        config = dataclasses.replace(config, planners=planners)
    loop_cell = (
        workcell if forecaster is None else with_image_size(workcell, config.forecaster_frame)
    )
    total = config.episodes * len(config.planners)
    video_frames = int(config.video_seconds * config.video_fps)
    bar = tqdm(total=total + video_frames + 1, desc="forehand demo", unit="step",
               disable=not progress, file=sys.stderr)  # fmt: skip
    suite_args = dict(
        episodes=config.episodes, seconds=config.seconds, first_seed=config.first_seed,
        planners=config.planners, forecaster=forecaster, keep=[config.first_seed],
        progress=lambda _: bar.update(1), ledger=ledger,
    )  # fmt: skip
    # One pool for everything that runs in parallel: the shifts' jobs are queued first and
    # the paper scenario's episodes behind them, so neither waits for a second pool to start
    # (a spawned worker imports torch, MuJoCo and the kernels: seconds) and no core idles
    # while the other finishes the shifts' last planner.
    pool = spawn_pool(config.workers) if config.workers > 1 else None
    try:
        if pool is None:
            with ledger.part("plan"):
                shift_seed, shifts = run_shifts(planners=config.shift_planners,
                                                units=config.shift_units,
                                                safety_mode=workcell.safety.mode)  # fmt: skip
            bar.update(1)
            run = run_suite(loop_cell, **suite_args)
        else:
            started_parallel = time.perf_counter()
            submitted = SubmittedShifts(pool, planners=config.shift_planners,
                                        units=config.shift_units,
                                        safety_mode=workcell.safety.mode)  # fmt: skip
            run = run_suite(loop_cell, executor=pool, **suite_args)
            shift_seed, shifts, shift_seconds = submitted.result()
            bar.update(1)
            worker_seconds = dict(run.worker_seconds)
            worker_seconds["plan"] = worker_seconds.get("plan", 0.0) + shift_seconds
            _share_out(ledger, time.perf_counter() - started_parallel, worker_seconds)
        with ledger.part("report"):
            shift_summary = write_shift_report(out, shift_seed, shifts)
        summary = _summary(run, config, source)
        table = format_table(summary["aggregates"])
        with ledger.part("report"):
            _write_tables(out, run, summary, table)
            _write_pictures(out, run, workcell, config, bar, ledger, pool)
    finally:
        if pool is not None:
            pool.shutdown()
    summary["shift"] = {k: v for k, v in shift_summary.items() if k != "text"}
    bar.close()
    summary["wall_seconds"] = time.perf_counter() - started
    summary["time"] = ledger.breakdown(summary["wall_seconds"], TIME_PARTS)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    print(f"{shift_summary['text']}\n")
    print(f"The paper's scenario (a person without a routine): {config.episodes} episodes of "
          f"{config.seconds:.0f} s, {source}\n\n{table}\n")  # fmt: skip
    print(_targets_text(summary))
    print(f"\n{format_breakdown(summary['time'], summary['wall_seconds'])}")
    print(f"report: {out}/ ({summary['wall_seconds']:.0f} s)")
    return summary


def _share_out(ledger: TimeLedger, wall: float, worker_seconds: dict[str, float]) -> None:
    """Count the workers' seconds per part on ``ledger`` as a share of the ``wall`` time they
    ran in side by side (never more than they took)."""
    share = wall / max(sum(worker_seconds.values()), 1e-9)
    for part, value in worker_seconds.items():
        ledger.add(part, value * min(share, 1.0))


def _json_default(value):
    if isinstance(value, float | np.floating):
        return None if not math.isfinite(value) else float(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


def _summary(run: SuiteRun, config: DemoConfig, source: str) -> dict:
    aggregates = {name: aggregate(rows) for name, rows in run.metrics.items()}
    steps = run.loop_step_ms
    return {
        "config": dataclasses.asdict(config),
        "forecasts": source,
        "seeds": list(run.seeds),
        "aggregates": aggregates,
        "episodes": {name: [m.as_dict() for m in rows] for name, rows in run.metrics.items()},
        "loop_step_ms": {
            "median": statistics.median(steps) if steps else None,
            "p90": float(np.percentile(steps, 90)) if steps else None,
            "count": len(steps),
        },
        "targets": _targets(aggregates),
    }


def _targets(aggregates: dict) -> dict:
    """The issue's targets, as measured (None where a planner did not run)."""

    def get(planner, key):
        return aggregates.get(planner, {}).get(key)

    def change(a, b):  # relative change of a against b
        return None if a is None or b is None or not b else (a - b) / b

    pro, rea, ora, pap = "proactive", "reactive", "oracle", "paper"
    return {
        "stops_vs_reactive": change(get(pro, "safety_stops_sum"), get(rea, "safety_stops_sum")),
        "makespan_vs_reactive": change(get(pro, "makespan_mean"), get(rea, "makespan_mean")),
        "makespan_vs_oracle": change(get(pro, "makespan_mean"), get(ora, "makespan_mean")),
        "stops_vs_paper": change(get(pro, "safety_stops_sum"), get(pap, "safety_stops_sum")),
        "makespan_vs_paper": change(get(pro, "makespan_mean"), get(pap, "makespan_mean")),
    }


def _targets_text(summary: dict) -> str:
    t = summary["targets"]
    lines = ["proactive against the others (negative = better):"]
    labels = {
        "stops_vs_reactive": "safety stops vs reactive (target <= -50 %)",
        "makespan_vs_reactive": "makespan vs reactive (target <= -10 %)",
        "makespan_vs_oracle": "makespan vs oracle (a reference, not a bound)",
        "stops_vs_paper": "safety stops vs paper's mapping (target < 0)",
        "makespan_vs_paper": "makespan vs paper's mapping (target < 0)",
    }
    for key, label in labels.items():
        value = t.get(key)
        lines.append(f"  {label}: {'n/a' if value is None else f'{100 * value:+.1f} %'}")
    step = summary["loop_step_ms"]["median"]
    if step is not None:
        lines.append(f"  loop step (forecast + occupancy + replan + rollouts), median: "
                     f"{step:.1f} ms (target < 20 ms)")  # fmt: skip
    return "\n".join(lines)


def _write_tables(out: Path, run: SuiteRun, summary: dict, table: str) -> None:
    (out / "comparison.md").write_text(
        f"# forehand demo\n\n{summary['forecasts']}; seeds {list(run.seeds)}\n\n{table}\n\n"
        f"{_targets_text(summary)}\n"
    )
    fields = list(next(iter(run.metrics.values()))[0].as_dict())
    with open(out / "summary.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["planner", "seed", *fields])
        for name, rows in run.metrics.items():
            for seed, metrics in zip(run.seeds, rows):
                writer.writerow([name, seed, *metrics.as_dict().values()])


def _write_pictures(out: Path, run, workcell, config: DemoConfig, bar, ledger, pool=None) -> None:
    seed = run.seeds[0]
    episode = run.episodes[seed]
    for name in run.planners:
        gantt_png(out / f"gantt_{name}.png", run.logs[(name, seed)], episode, workcell,
                  f"{name}, episode {seed}")  # fmt: skip
    shown = "proactive" if "proactive" in run.planners else run.planners[0]
    log = run.logs[(shown, seed)]
    history = run.forecasts.get((shown, seed), [])
    video_cell = with_image_size(workcell, config.video_size)
    episode_video(out / "episode.mp4", video_cell, episode, log, history,
                  seconds=config.video_seconds, progress=lambda: bar.update(1),
                  shadows=config.video_shadows, ledger=ledger, fps=config.video_fps,
                  executor=pool)  # fmt: skip
    _keyframes(out / "keyframes.png", video_cell, episode, log, history, config, ledger)


def _keyframes(path, workcell, episode, log, history, config, ledger) -> None:
    """Key-frame panels at planning instants spread over the episode (those with a forecast)."""
    end = min(config.video_seconds, episode.num_frames / episode.fps)
    usable = [(t, f) for t, f in history if f is not None and t < end]
    if not usable:
        usable = [(t, None) for t, _ in log.decisions if t < end]
    if not usable:
        return
    picks = np.linspace(0, len(usable) - 1, min(config.keyframes, len(usable))).round().astype(int)
    chosen = [usable[i] for i in picks]
    times = [t for t, _ in chosen]
    images = frames_at(workcell, episode, log, times, config.video_shadows, ledger)
    keyframes_png(path, images, times, episode, [f for _, f in chosen], log,
                  workcell.make_camera(), workcell)  # fmt: skip
