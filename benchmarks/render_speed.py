"""Offscreen rendering speed of the MuJoCo workcell (EGL; on the CPU through Mesa llvmpipe).

    python benchmarks/render_speed.py [--frames 20] [--allow-dirty]

Per image size and shadow setting: the median of ``--frames`` frames of the overhead camera,
each after moving the arm and the hands (``set_robot`` + ``set_hands`` + ``render``), after
two warm-up frames. Shadow settings: off (the forecaster's frames and the demo's report), the
key light's shadows with the scene's shadow map (``SHADOW_MAP_SIZE``), and with a map twice
as fine, the size used before, to show what the choice saves.
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import contextmanager

import numpy as np

SIZES = ((160, 120), (320, 240), (640, 480))
FRAMES = 20


@contextmanager
def _shadow_map(size: int | None):
    """The scene's shadow map side set to ``size`` while scenes are built (None: as it is)."""
    from forehand.hrc.sim import scene

    before = scene.SHADOW_MAP_SIZE
    scene.SHADOW_MAP_SIZE = before if size is None else int(size)
    try:
        yield scene.SHADOW_MAP_SIZE
    finally:
        scene.SHADOW_MAP_SIZE = before


def measure(
    sizes=SIZES, frames: int = FRAMES, shadows: bool = True, shadow_map: int | None = None
) -> list[tuple[int, int, float, float]]:
    """(width, height, median ms per frame, median ms of render() alone) per size."""
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.sim.scene import Appearance, HandPose, SimScene

    cell = Workcell()
    home = np.asarray(cell.robot.home_joints)
    rows = []
    with _shadow_map(shadow_map):
        scene = SimScene(cell, Appearance(shadows=shadows))
    with scene:
        for width, height in sizes:
            total, render_only = [], []
            for k in range(frames + 2):
                t0 = time.perf_counter()
                scene.set_robot(home + 0.01 * k)
                scene.set_hands(
                    HandPose((-0.3, -0.1 + 0.005 * k, 0.05)), HandPose((0.3, -0.1, 0.05))
                )
                t1 = time.perf_counter()
                scene.render(width=width, height=height)
                t2 = time.perf_counter()
                if k >= 2:
                    total.append(t2 - t0)
                    render_only.append(t2 - t1)
            rows.append(
                (
                    width,
                    height,
                    1e3 * statistics.median(total),
                    1e3 * statistics.median(render_only),
                )
            )
    return rows


def table(rows) -> str:
    lines = ["| size | ms per frame (pose + render) | ms render only |", "| --- | ---: | ---: |"]
    lines += [f"| {w}x{h} | {t:.1f} | {r:.1f} |" for w, h, t, r in rows]
    return "\n".join(lines)


def main() -> None:
    from _results import parse_args, write_report

    from forehand.hrc.sim.scene import SHADOW_MAP_SIZE

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=FRAMES, help="frames measured per row")
    args = parse_args(parser)
    settings = [
        ("shadows off", False, None),
        (f"shadows on, {SHADOW_MAP_SIZE} shadow map (the scene's)", True, None),
        (f"shadows on, {2 * SHADOW_MAP_SIZE} shadow map", True, 2 * SHADOW_MAP_SIZE),
    ]
    body = "\n\n".join(
        f"{label}\n\n" + table(measure(frames=args.frames, shadows=on, shadow_map=size))
        for label, on, size in settings
    )
    print(body)
    write_report("render_speed", "MuJoCo workcell rendering speed (overhead camera, EGL)", body)


if __name__ == "__main__":
    main()
