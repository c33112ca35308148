"""The track forecaster on held-out shifts and on LASA handwriting, and its speed.

    python benchmarks/tracks.py                 # the shipped checkpoint, 60 held-out shifts
    python benchmarks/tracks.py --checkpoint runs/tracks/best.pt

Records the held-out shifts first when ``--data`` has none (``forehand tracks record --split
heldout --routine``: seeds from 1 000 000, people, routines and layouts never trained on), then
scores the forecaster and its baselines (``forehand.hrc.tracks.evaluate``), runs the LASA
benchmark (``forehand.forecasting.lasa``) and times one forecast (median of 200, one thread).
Writes ``benchmarks/results/tracks.md``, ``tracks.json`` and ``tracks_reliability.png``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from _results import RESULTS, parse_args, provenance, write_report


def forecast_seconds(checkpoint: str, data: Path, repeats: int = 200) -> float:
    """Median wall time (s) of one forecast (observation -> prediction), one thread."""
    from forehand.forecasting.track_data import load_records
    from forehand.hrc.cell.layouts import make_layout
    from forehand.hrc.tracks.evaluate import observations_of
    from forehand.hrc.tracks.forecaster import TrackForecaster
    from forehand.hrc.tracks.labels import shift_files

    seed, path = next(iter(sorted(shift_files(data).items())))
    cell = make_layout(seed)
    forecaster = TrackForecaster(checkpoint, cell, threads=1)
    r = load_records([path], forecaster.config)
    times = []
    for obs in observations_of(r, len(cell.workpieces))[:repeats]:
        tic = time.perf_counter()
        forecaster.predict(obs)
        times.append(time.perf_counter() - tic)
    return statistics.median(times)


def replan_seconds(checkpoint: str, seeds) -> dict[str, float]:
    """Wall time of the probabilistic planner's replans on the track forecaster (the forecast
    included: it is made inside the plan call) over whole held-out shifts, one process."""
    import numpy as np

    from forehand.hrc.cell.layouts import make_layout
    from forehand.hrc.scenario.shift import ShiftConfig, run_shift

    seconds = []
    for seed in seeds:
        run = run_shift(make_layout(seed), seed, f"proactive:{checkpoint}", ShiftConfig(units=8))
        seconds += [d.solve_seconds for t, d in run.log.decisions]
    s = np.array(seconds)
    return {"replans": int(len(s)), "median": float(np.median(s)),
            "p90": float(np.percentile(s, 90)), "max": float(s.max())}  # fmt: skip


def speed_only(args) -> None:
    """The forecast and replan times alone, on an otherwise idle machine."""
    from forehand.hrc.runtime.specs import track_checkpoint
    from forehand.hrc.scenario.splits import split_seeds
    from forehand.hrc.tracks.record import record_dataset

    meta = provenance()
    checkpoint = track_checkpoint(args.checkpoint)
    if not list(Path(args.data).glob("shift_*.npz")):  # the forecast is timed on one shift
        print(f"{args.data}: no recorded shifts; recording the first held-out shift there")
        record_dataset(args.data, split_seeds("heldout", 1), routine=True)
    seconds = forecast_seconds(checkpoint, args.data)
    replans = replan_seconds(checkpoint, split_seeds("heldout", 3))
    body = (f"Checkpoint `{Path(checkpoint).name}`, nothing else running. One forecast: median "
            f"{1000 * seconds:.2f} ms on one thread. A replan of the probabilistic planner on it, "
            f"{replans['replans']} replans of 3 held-out shifts: median "
            f"{1000 * replans['median']:.1f} ms, p90 {1000 * replans['p90']:.1f} ms, max "
            f"{1000 * replans['max']:.1f} ms.")  # fmt: skip
    print(body)
    write_report("tracks_speed", "Track forecaster: forecast and replan time", body, meta=meta)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", default="track")
    parser.add_argument("--data", type=Path, default=Path("data/tracks_heldout"))
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--video-data", type=Path, default=Path("data/tracks_heldout_video"))
    parser.add_argument(
        "--video-episodes",
        type=int,
        default=10,
        help="held-out shifts on which the video forecaster is scored too",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--lasa-epochs", type=int, default=20)
    parser.add_argument(
        "--speed-only",
        action="store_true",
        help="only the forecast and replan times (results/tracks_speed.md)",
    )
    args = parse_args(parser)
    if args.speed_only:
        return speed_only(args)
    from forehand.forecasting.lasa import format_lasa, run_lasa
    from forehand.hrc.runtime.specs import track_checkpoint
    from forehand.hrc.scenario.splits import split_seeds
    from forehand.hrc.tracks.evaluate import evaluate_folder, format_evaluation, reliability_plot
    from forehand.hrc.tracks.record import record_dataset

    meta = provenance()
    checkpoint = track_checkpoint(args.checkpoint)
    started = time.perf_counter()
    record_dataset(args.data, split_seeds("heldout", args.episodes), workers=args.workers,
                   routine=True)  # fmt: skip
    result = evaluate_folder(checkpoint, args.data)
    # the same first shifts again, with the video forecaster on their rendered frames
    record_dataset(args.video_data, split_seeds("heldout", args.video_episodes),
                   workers=args.workers, routine=True, video=True)  # fmt: skip
    video = evaluate_folder(checkpoint, args.video_data)
    lasa = run_lasa(epochs=args.lasa_epochs, threads=args.workers, progress=False)
    seconds = forecast_seconds(checkpoint, args.data)
    replans = replan_seconds(checkpoint, split_seeds("heldout", 3))
    wall = time.perf_counter() - started
    reliability_plot(result, RESULTS / "tracks_reliability.png")
    document = {"provenance": meta, "checkpoint": str(checkpoint), "heldout": result,
                "video_heldout": video, "lasa": lasa, "forecast_seconds_median": seconds, "replan_seconds": replans}  # fmt: skip
    (RESULTS / "tracks.json").write_text(json.dumps(document, indent=1))
    body = [
        f"Checkpoint `{Path(checkpoint).name}`; held-out shifts (seeds from 1 000 000: people, "
        "routines and layouts never trained on), a snapshot every 0.5 s; the simulated tracker "
        "(50 ms latency, 1 cm noise, dropouts, occlusion by the arm) as in the loop; pixels of "
        f"the cell's 320 x 240 camera. Wall {wall / 60:.1f} min.",
        "",
        "## Held-out shifts",
        "",
        format_evaluation(result),
        "",
        "![reliability](tracks_reliability.png)",
        "",
        f"## With the video forecaster, the first {args.video_episodes} held-out shifts",
        "",
        "The same samples scored for every forecast, the video forecaster (the shipped UniFormer "
        "XXS on the shift's 160 x 120 frames rendered from what happened, each hand's forecast "
        "moved onto the hand seen now, as the loop uses it) included:",
        "",
        format_evaluation(video),
        "",
        "## LASA handwriting (real pen motion)",
        "",
        format_lasa(lasa),
        "",
        "## Speed",
        "",
        f"One forecast (features already built, network and post-processing): median "
        f"{1000 * seconds:.2f} ms on one thread. A replan of the probabilistic planner on it "
        f"(the forecast, occupancy windows, DynamicVNS, expected-cost rollouts over the likely "
        f"futures), {replans['replans']} replans of 3 held-out shifts: median "
        f"{1000 * replans['median']:.1f} ms, p90 {1000 * replans['p90']:.1f} ms, max "
        f"{1000 * replans['max']:.1f} ms.",
    ]
    write_report("tracks", "Track forecaster: held-out shifts and LASA", "\n".join(body), meta=meta)


if __name__ == "__main__":
    main()
