"""Planners on a seeded scenario suite: makespan, safety stops, interferences (simulation time).

    python benchmarks/collaboration_suite.py [--episodes 20] [--seconds 40]
    python benchmarks/collaboration_suite.py --forecaster src/forehand/data/forecaster_sim_xxs.pt

Every planner meets the same seeded hand episodes (``people.generate_episode``) on the default
workcell, under the same safety supervisor. The forecast-driven planners (proactive, paper) get
a *perfect* forecast here: the true hands at the FHP key times, in the HandForecast format. This
measures the planning side alone. With ``--forecaster`` they get the learned forecaster instead:
every episode is rendered (160 x 120, the default forecaster's camera) and forecast from the
last 2 s of frames at each planning instant.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _results import write_report

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.executor import run_episode, true_future
from forehand.hrc.metrics import (
    EpisodeMetrics,
    aggregate,
    format_table,
    interferences,
    person_wait_seconds,
)
from forehand.hrc.people import generate_episode
from forehand.hrc.planners import make_planner
from forehand.hrc.workcell import Workcell

PLANNERS = ("static", "reactive", "paper", "proactive", "oracle")


def perfect_forecast(episode, camera):
    """forecast_fn giving the true future at the key times (existence = hand present)."""

    def forecast(now: float) -> HandForecast:
        frame = min(int(round(now * episode.fps)), episode.num_frames - 1)
        points, times = true_future(episode, frame)  # (5, 2, 3), (5,)
        present = np.isfinite(points[..., 0])  # (5, 2)
        times = np.where(np.isfinite(times), times, times[3] + 1.0)
        if times[4] < times[3]:  # a contact before p: the FHP layout has c last, keep p there
            times[4], points[4] = times[3], points[3]
        pixels = camera.project(np.nan_to_num(points))  # (5, 2, 2)
        return HandForecast(
            t0=now,
            key_offsets=times - now,
            positions_px=np.where(present[..., None], pixels, 0.0).transpose(1, 0, 2),
            existence=present.T.astype(float),
            contact_probability=float(present[4].any()),
            frame_size=camera.size,
            positions_m=np.nan_to_num(points[..., :2]).transpose(1, 0, 2),
        )

    return forecast


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--forecaster", help="checkpoint: learned forecasts instead of perfect")
    args = parser.parse_args()
    workcell = Workcell()
    forecaster = None
    if args.forecaster:
        import dataclasses

        from forehand.forecasting.predictor import Forecaster

        forecaster = Forecaster.from_checkpoint(args.forecaster, device="cpu")
        camera = dataclasses.replace(workcell.camera, width=160, height=120)
        workcell = dataclasses.replace(workcell, camera=camera)
    camera = workcell.make_camera()
    results: dict[str, list[EpisodeMetrics]] = {name: [] for name in PLANNERS}
    started = time.monotonic()
    for seed in range(args.episodes):
        episode = generate_episode(workcell, duration_s=args.seconds, rng=seed)
        if forecaster is not None:
            from forehand.hrc.forecast_feed import learned_forecast_fn, render_episode

            learned = learned_forecast_fn(workcell, render_episode(workcell, episode), forecaster)
        for name in PLANNERS:
            planner = make_planner(name, workcell)
            forecast_fn = None
            if name in ("proactive", "paper"):
                forecast_fn = learned if forecaster else perfect_forecast(episode, camera)
            log = run_episode(workcell, episode, planner, forecast_fn=forecast_fn)
            solve = [1e3 * s for s in log.solve_seconds] or [0.0]
            results[name].append(
                EpisodeMetrics(
                    makespan=log.makespan,
                    paused_seconds=log.paused_seconds,
                    safety_stops=log.safety_stops,
                    min_hand_robot_distance=log.min_distance,
                    interferences=interferences(log.visits, episode),
                    person_wait_seconds=person_wait_seconds(log.visits, episode, workcell),
                    replans=len(log.solve_seconds),
                    median_replan_ms=statistics.median(solve),
                )
            )
    table = format_table({name: aggregate(rows) for name, rows in results.items()})
    body = (
        f"{args.episodes} seeded episodes of {args.seconds:.0f} s, default workcell (4 workpieces), "
        f"planning every 1 s, {'learned' if forecaster else 'perfect'} forecasts for proactive "
        f"and paper; "
        f"{time.monotonic() - started:.0f} s wall.\n\n{table}"
    )
    print(body)
    name = "collaboration_suite_learned" if forecaster else "collaboration_suite"
    write_report(name, "Planners on a seeded scenario suite", body)


if __name__ == "__main__":
    main()
