"""Palms at their height: MediaPipe's models on renders of hands lifted 0-25 cm over the table.

    python benchmarks/hand_height.py                 # 640x480, 5 x 3 places x 6 heights
    python benchmarks/hand_height.py --size 1280x960

Renders the simulated cell's hand (``SimScene``: the person's default elbow, so a lifted hand
tilts with the forearm) at each place and height, alone in view, runs MediaPipe's two stages
on it (the tiled palm search, then the landmark model on the tracked crop) and scores the palm
centre against the render's truth:

* today's: the mean of the wrist and the four knuckles on the plane 3 cm over the table (as
  before issue 26);
* ours (``locate_hand``) with the person's knuckle span learned by ``SpanLearner`` over a
  session in which the hand rests on the table half the time (the resting views five times,
  the lifted ones once), and with the prior's 6 cm span (a single image, nothing learned);
* whether the stated bound (``uncertainty_m``, 3 sigma) covers the 3D error.

The rendered hand is a stylised one (an ellipsoid palm, capsule fingers), not a photograph.
Writes ``benchmarks/results/hand_height.md``.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
from _results import parse_args, provenance, write_report

XS = (-0.55, -0.3, 0.0, 0.3, 0.55)
YS = (-0.25, 0.0, 0.2)
LIFTS = (0.0, 0.05, 0.10, 0.15, 0.20, 0.25)
RESTING = 0.03  # the palm centre of a hand lying on the table


def render_views(width: int, height: int):
    """(truth (3,), detection or None) for every place and lift."""
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.perception.camera_hands import table_region, tiles_for
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig
    from forehand.hrc.sim.scene import HandPose, SimScene

    workcell = Workcell(camera=CameraConfig(width=width, height=height))
    region = table_region(workcell)
    hands = MediaPipeHands(
        MediaPipeHandsConfig(palm_region=region, palm_tiles=tiles_for(workcell, region))
    )
    views = []
    with SimScene(workcell) as scene:
        for x, y, lift in itertools.product(XS, YS, LIFTS):
            truth = np.array([x, y, RESTING + lift])
            pose = HandPose(tuple(truth))
            scene.set_hands(pose, None) if x < 0 else scene.set_hands(None, pose)
            frame = scene.render()
            hands.reset()
            found = hands.detect(frame)
            found = hands.detect(frame) or found  # the second frame: tracked from landmarks
            views.append((truth, max(found, key=lambda d: d.presence) if found else None))
    return workcell.make_camera(), views


def score(camera, views) -> dict:
    from forehand.hrc.perception.camera_hands import (
        KNUCKLES,
        WRIST,
        CameraHandsConfig,
        locate_hand,
        span_learner,
    )
    from forehand.hrc.perception.hand_height import resting_span, span_on_table

    config = CameraHandsConfig()
    learner = span_learner(config)
    for truth, detection in views:
        if detection is None:
            continue
        sample = resting_span(span_on_table(detection.landmarks, camera), camera, RESTING)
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
        prior = locate_hand(detection, camera, config)
        rows.append((truth[2] - RESTING, {
            "today_xy": float(np.linalg.norm(today[:2] - truth[:2])),
            "today_z": float(today[2] - truth[2]),
            "xy": float(np.linalg.norm(learned.position_m[:2] - truth[:2])),
            "z": float(learned.height_m - truth[2]),
            "covered": bool(np.linalg.norm(learned.position_m - truth) <= learned.uncertainty_m),
            "bound": learned.uncertainty_m,
            "prior_xy": float(np.linalg.norm(prior.position_m[:2] - truth[:2])),
            "prior_z": float(prior.height_m - truth[2]),
        }))  # fmt: skip
    return {"span": learner.span, "rows": rows}


def table(result: dict) -> str:
    rows = result["rows"]
    lines = [
        "| lift (cm) | found | today xy mean / max (cm) | ours xy mean / max (cm) | ours height "
        "error mean / max abs (cm) | within 2 cm xy and 3 cm height | bound covers | bound "
        "mean (cm) | prior span: xy / height mean abs (cm) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for lift in LIFTS:
        at = [r for lifted, r in rows if abs(lifted - lift) < 1e-9]
        seen = [r for r in at if r is not None]
        if not seen:
            lines.append(f"| {lift * 100:.0f} | 0/{len(at)} | | | | | | | |")
            continue

        def col(key):
            return np.array([r[key] for r in seen])

        within = np.mean((col("xy") <= 0.02) & (np.abs(col("z")) <= 0.03))
        lines.append(
            f"| {lift * 100:.0f} | {len(seen)}/{len(at)} | {100 * col('today_xy').mean():.1f} / "
            f"{100 * col('today_xy').max():.1f} | {100 * col('xy').mean():.1f} / "
            f"{100 * col('xy').max():.1f} | {100 * col('z').mean():+.1f} / "
            f"{100 * np.abs(col('z')).max():.1f} | {100 * within:.0f} % | "
            f"{100 * col('covered').mean():.0f} % | {100 * col('bound').mean():.1f} | "
            f"{100 * col('prior_xy').mean():.1f} / {100 * np.abs(col('prior_z')).mean():.1f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480", help="render WIDTHxHEIGHT")
    args = parse_args(parser)
    width, height = (int(v) for v in args.size.lower().split("x"))
    meta = provenance(args.allow_dirty)
    start = time.perf_counter()
    camera, views = render_views(width, height)
    result = score(camera, views)
    seconds = time.perf_counter() - start
    body = (
        f"{width}x{height}, default camera (1.3 m over the table), {len(views)} views: hands at "
        f"x in {XS} m, y in {YS} m, palm centre {RESTING * 100:.0f} cm + lift over the table; "
        f"learned knuckle span {result['span'] * 100:.2f} cm (the prior: 6 cm). "
        f"{seconds:.0f} s.\n\n"
        + table(result)
        + "\n\nToday's error grows with the lift (the palm is read on the 3 cm plane, so it lands "
        "where its ray meets that plane); ours does not, but one frame's landmarks give the "
        "knuckle span to about 3.5 % (1 sigma), about 4 cm of height at 1.25 m: the height "
        "target (3 cm) is met for most views, not all."
    )
    print(body)
    write_report(f"hand_height_{width}x{height}" if args.size != "640x480" else "hand_height",
                 "Palms at their height (issue 26)", body, meta=meta)  # fmt: skip


if __name__ == "__main__":
    main()
