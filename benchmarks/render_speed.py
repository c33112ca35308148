"""Offscreen rendering speed of the MuJoCo workcell (EGL; on the CPU through Mesa llvmpipe).

    python benchmarks/render_speed.py

Per image size: the median of 20 frames of the overhead camera, each after moving the arm and
the hands (``set_robot`` + ``set_hands`` + ``render``), after two warm-up frames.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

SIZES = ((160, 120), (320, 240), (640, 480))
FRAMES = 20


def measure(
    sizes=SIZES, frames: int = FRAMES, shadows: bool = True
) -> list[tuple[int, int, float, float]]:
    """(width, height, median ms per frame, median ms of render() alone) per size."""
    from forehand.hrc.sim.scene import Appearance, HandPose, SimScene
    from forehand.hrc.cell.workcell import Workcell

    cell = Workcell()
    home = np.asarray(cell.robot.home_joints)
    rows = []
    with SimScene(cell, Appearance(shadows=shadows)) as scene:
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
    from _results import write_report

    body = (
        "shadows on\n\n" + table(measure()) + "\n\nshadows off\n\n" + table(measure(shadows=False))
    )
    print(body)
    write_report("render_speed", "MuJoCo workcell rendering speed (overhead camera, EGL)", body)


if __name__ == "__main__":
    main()
