"""Palms at their height: MediaPipe's models on renders of hands lifted 0-25 cm over the table.

    python benchmarks/hand_height.py                 # the reported (held-out) views, 640x480
    python benchmarks/hand_height.py --grid dev      # the views the settings were chosen on
    python benchmarks/hand_height.py --size 1280x960

Renders the simulated cell's hand (``SimScene``: the person's default elbow, so a lifted hand
tilts with the forearm) at each place and height, alone in view, and runs MediaPipe's two
stages on it (the tiled palm search, then the landmark model on the tracked crop) three ways:

* *before*: as before the second look at failed palm crops (``retry_palm_crop`` false), one
  crop per hand, one crop's span noise 3.5 % (the first version of palms at their height);
* *ours*: the defaults (the second look, one crop);
* *ours, 5 crops*: ``landmark_crops = 5`` (each landmark the median over five crops, the
  height from the median span, the crops' spread in the bound).

It scores the palm centre against the render's truth for each, with the person's knuckle span
learned by ``SpanLearner`` over a session in which the hand rests on the table half the time
(the resting views five times, the lifted ones once), and whether the stated bound
(``uncertainty_m``, 3 sigma) covers the 3D error; also today's (the palm on the plane 3 cm over
the table, as before issue 26).

The settings (``span_noise``, ``crops_span_noise``, the crop offsets, the retry's shift) were
chosen on the ``dev`` grid: other places (x in -0.5, -0.2, 0.1, 0.4; y in -0.2, -0.08, 0.1),
other lifts (2.5-22.5 cm between) and the hand turned by +-0.35 rad. The reported grid shares
none of its views. The rendered hand is a stylised one (an ellipsoid palm, capsule fingers),
not a photograph. Writes ``benchmarks/results/hand_height.md`` (the dev grid only prints).
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
from _results import parse_args, provenance, write_report

GRIDS = {  # x (m), y (m), lift over the resting palm (m), yaw (rad)
    "held": ((-0.55, -0.3, 0.0, 0.3, 0.55), (-0.25, 0.0, 0.2),
             (0.0, 0.05, 0.10, 0.15, 0.20, 0.25), (0.0,)),
    "dev": ((-0.5, -0.2, 0.1, 0.4), (-0.2, -0.08, 0.1),
            (0.0, 0.025, 0.075, 0.125, 0.175, 0.225, 0.25), (0.0, 0.35, -0.35)),
}  # fmt: skip
RESTING = 0.03  # the palm centre of a hand lying on the table
WAYS = {  # name: MediaPipeHandsConfig settings
    "before": {"retry_palm_crop": False, "landmark_crops": 1},
    "ours": {},
    "ours, 5 crops": {"landmark_crops": 5},
}
SCORING = {"before": {"span_noise": 0.035}}  # name: CameraHandsConfig settings (else defaults)


def render_views(width: int, height: int, grid: str):
    """(camera, {way: [(truth (3,), detection or None)]}) for every place, lift and yaw."""
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.perception.camera_hands import table_region, tiles_for
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig
    from forehand.hrc.sim.scene import HandPose, SimScene

    workcell = Workcell(camera=CameraConfig(width=width, height=height))
    region = table_region(workcell)
    first = None
    detectors = {}
    for way, settings in WAYS.items():
        config = MediaPipeHandsConfig(palm_region=region, palm_tiles=tiles_for(workcell, region),
                                      **settings)  # fmt: skip
        if first is None:
            first = detectors[way] = MediaPipeHands(config)
        else:  # the same loaded models
            detectors[way] = MediaPipeHands(config, palms=first.palms, landmarker=first.landmarker)
    views: dict[str, list] = {way: [] for way in WAYS}
    with SimScene(workcell) as scene:
        for x, y, lift, yaw in itertools.product(*GRIDS[grid]):
            truth = np.array([x, y, RESTING + lift])
            pose = HandPose(tuple(truth), yaw=yaw)
            scene.set_hands(pose, None) if x < 0 else scene.set_hands(None, pose)
            frame = scene.render()
            for way, hands in detectors.items():
                hands.reset()
                found = hands.detect(frame)
                found = hands.detect(frame) or found  # the second frame: tracked from landmarks
                best = max(found, key=lambda d: d.presence) if found else None
                views[way].append((truth, best))
    return workcell.make_camera(), views


def score(camera, views, settings: dict | None = None) -> dict:
    from forehand.hrc.perception.camera_hands import (
        KNUCKLES,
        WRIST,
        CameraHandsConfig,
        locate_hand,
        span_learner,
    )
    from forehand.hrc.perception.hand_height import measured_span, resting_span

    config = CameraHandsConfig(**(settings or {}))
    learner = span_learner(config)
    for truth, detection in views:
        if detection is None:
            continue
        table_span, _ = measured_span(detection.landmarks, camera, detection.crop_landmarks)
        sample = resting_span(table_span, camera, RESTING)
        for _ in range(5 if truth[2] == RESTING else 1):
            learner.add(sample)
    rows = []
    for truth, detection in views:
        if detection is None:
            rows.append((truth[2] - RESTING, None))
            continue
        five = detection.landmarks[[WRIST, *KNUCKLES]].mean(axis=0)
        today = camera.pixel_to_plane(five, RESTING)
        learned = locate_hand(detection, camera, config, learner.span)
        rows.append((truth[2] - RESTING, {
            "today_xy": float(np.linalg.norm(today[:2] - truth[:2])),
            "xy": float(np.linalg.norm(learned.position_m[:2] - truth[:2])),
            "z": float(learned.height_m - truth[2]),
            "covered": bool(np.linalg.norm(learned.position_m - truth) <= learned.uncertainty_m),
            "bound": learned.uncertainty_m,
            "height_bound": learned.height_uncertainty_m,
        }))  # fmt: skip
    return {"span": learner.span, "rows": rows}


def lifts_of(rows) -> list[float]:
    return sorted({round(lifted, 6) for lifted, _ in rows})


def table(results: dict[str, dict]) -> str:
    """One row per lift: views found, xy and height errors, the share within the target and the
    bound's coverage, for each way (before | ours | ours, 5 crops)."""
    names = list(results)
    lines = [
        "| lift (cm) | found | today xy mean (cm) | xy mean / max (cm) | height error mean / "
        "max abs (cm) | within 2 cm xy and 3 cm height | bound covers | bound mean (cm) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for lift in lifts_of(results[names[0]]["rows"]):
        cells: dict[str, list[str]] = {k: [] for k in ("found", "today", "xy", "z", "in", "cov",
                                                       "bound")}  # fmt: skip
        for name in names:
            at = [r for lifted, r in results[name]["rows"] if abs(lifted - lift) < 1e-9]
            seen = [r for r in at if r is not None]
            cells["found"].append(f"{len(seen)}/{len(at)}")
            if not seen:
                for key in ("today", "xy", "z", "in", "cov", "bound"):
                    cells[key].append("-")
                continue

            def col(key, seen=seen):
                return np.array([r[key] for r in seen])

            within = np.mean((col("xy") <= 0.02) & (np.abs(col("z")) <= 0.03))
            cells["today"].append(f"{100 * col('today_xy').mean():.1f}")
            cells["xy"].append(f"{100 * col('xy').mean():.1f} / {100 * col('xy').max():.1f}")
            cells["z"].append(f"{100 * col('z').mean():+.1f} / {100 * np.abs(col('z')).max():.1f}")
            cells["in"].append(f"{100 * within:.0f} %")
            cells["cov"].append(f"{100 * col('covered').mean():.0f} %")
            cells["bound"].append(f"{100 * col('bound').mean():.1f}")
        lines.append(f"| {lift * 100:.1f} | " + " | ".join(
            " \\| ".join(cells[key]) for key in ("found", "today", "xy", "z", "in", "cov", "bound")
        ) + " |")  # fmt: skip
    return "\n".join(lines)


def summary(results: dict[str, dict]) -> str:
    """The lifted views (lift > 0) of each way, all together."""
    out = []
    for name, result in results.items():
        rows = [r for lifted, r in result["rows"] if lifted > 1e-9]
        seen = [r for r in rows if r is not None]
        z = np.abs([r["z"] for r in seen])
        xy = np.array([r["xy"] for r in seen])
        within = np.mean((xy <= 0.02) & (z <= 0.03))
        covered = np.mean([r["covered"] for r in seen])
        out.append(
            f"- {name}: lifted views found {len(seen)}/{len(rows)}; height |error| mean "
            f"{100 * z.mean():.1f} cm, 90th percentile {100 * np.quantile(z, 0.9):.1f} cm, max "
            f"{100 * z.max():.1f} cm; within 3 cm {100 * np.mean(z <= 0.03):.0f} %, within 2 cm "
            f"xy and 3 cm height {100 * within:.0f} %; bound covers {100 * covered:.0f} %, its "
            f"mean {100 * np.mean([r['bound'] for r in seen]):.1f} cm (height bound "
            f"{100 * np.mean([r['height_bound'] for r in seen]):.1f} cm); learned knuckle span "
            f"{100 * result['span']:.2f} cm"
        )
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480", help="render WIDTHxHEIGHT")
    parser.add_argument("--grid", choices=sorted(GRIDS), default="held",
                        help="held: the reported views; dev: the views the settings were "
                        "chosen on (printed, not written)")  # fmt: skip
    args = parse_args(parser)
    width, height = (int(v) for v in args.size.lower().split("x"))
    meta = provenance(args.allow_dirty)
    start = time.perf_counter()
    camera, views = render_views(width, height, args.grid)
    results = {way: score(camera, found, SCORING.get(way)) for way, found in views.items()}
    seconds = time.perf_counter() - start
    xs, ys, lifts, yaws = GRIDS[args.grid]
    body = (
        f"{width}x{height}, default camera (1.3 m over the table), grid `{args.grid}`, "
        f"{len(views['ours'])} views: hands at x in {xs} m, y in {ys} m, yaw {yaws} rad, palm "
        f"centre {RESTING * 100:.0f} cm + lift over the table. Each cell: "
        + " \\| ".join(WAYS) + f". {seconds:.0f} s.\n\n"
        + table(results) + "\n\nLifted views, all lifts together:\n\n" + summary(results)
    )
    print(body)
    if args.grid == "held":
        name = f"hand_height_{width}x{height}" if args.size != "640x480" else "hand_height"
        write_report(name, "Palms at their height (issue 26)", body, meta=meta)


if __name__ == "__main__":
    main()
