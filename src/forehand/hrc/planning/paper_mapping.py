"""The paper's mapping from a hand forecast to its D-TSPTW (for comparison with ours).

4 fixed image regions, a 40 x 40 px square per hand point, window [5000, 20000] for an occupied
region and [0, 5000] for a free one, pixel distances as travel costs
(shared/reference/paper_system.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.planning.tracks import NUM_KEYS
from forehand.sequencing.dynamic import Cycle, DynamicInstance

PAPER_FRAME_WIDTH = 320
PAPER_NUM_REGIONS = 4
PAPER_REGION_Y = (100.0, 200.0)
PAPER_HAND_SQUARE = 40.0
PAPER_DEPOT = (160.0, 80.0)
PAPER_SPLIT = 5000.0  # 0.5 scaled by 10000: free regions [0, 5000], occupied [5000, 20000]
PAPER_END = 20000.0  # 2.0 scaled by 10000


def paper_regions(frame_width: int = PAPER_FRAME_WIDTH) -> np.ndarray:
    """(4, 4) inspection regions (x0, y0, x1, y1) in pixels: 4 side by side, y 100..200."""
    width = frame_width / PAPER_NUM_REGIONS
    y0, y1 = PAPER_REGION_Y
    return np.array([[i * width, y0, (i + 1) * width, y1] for i in range(PAPER_NUM_REGIONS)])


def paper_occupied(
    forecast: HandForecast,
    frame_width: int = PAPER_FRAME_WIDTH,
    probability_threshold: float | None = None,
) -> np.ndarray:
    """(5, 4) bool: region r is occupied at keyframe k (a hand square overlaps it).

    A hand point (x, y) other than (0, 0) (the paper's "no hand") and not NaN becomes the square
    [x - 20, x + 20] x [y - 20, y + 20] (centred on the point: our reading); it occupies a
    region when the two overlap with positive area (touching edges do not count). The paper
    ignores existence probabilities; ``probability_threshold`` optionally also skips points
    below it.
    """
    forecast_width = int(forecast.frame_size[1])
    if forecast_width != int(frame_width):
        raise ValueError(
            f"forecast frame width {forecast_width} px does not match the paper mapping's "
            f"frame width {frame_width} px"
        )
    regions = paper_regions(frame_width)
    pixels = np.asarray(forecast.positions_px, dtype=np.float64)
    if pixels.shape != (2, NUM_KEYS, 2):
        raise ValueError(f"forecast positions_px must have shape (2, 5, 2), got {pixels.shape}")
    half = PAPER_HAND_SQUARE / 2
    occupied = np.zeros((NUM_KEYS, PAPER_NUM_REGIONS), dtype=bool)
    existence = np.asarray(forecast.existence, dtype=np.float64)
    for h in range(2):
        for k in range(NUM_KEYS):
            x, y = pixels[h, k]
            if not (math.isfinite(x) and math.isfinite(y)) or (x == 0 and y == 0):
                continue
            if probability_threshold is not None and not existence[h, k] >= probability_threshold:
                continue
            occupied[k] |= (
                (x - half < regions[:, 2])
                & (x + half > regions[:, 0])
                & (y - half < regions[:, 3])
                & (y + half > regions[:, 1])
            )
    return occupied


def paper_durations(frame_width: int = PAPER_FRAME_WIDTH) -> np.ndarray:
    """(5, 5) travel costs: floored Euclidean pixel distances between depot and region centres.

    Floored as the paper's optimiser scores routes (sum of floored Euclidean distances); distances
    are not scaled (only the windows are: 0.5 and 2.0 times 10000), service time 0.
    """
    regions = paper_regions(frame_width)
    centres = np.column_stack(
        [(regions[:, 0] + regions[:, 2]) / 2, (regions[:, 1] + regions[:, 3]) / 2]
    )
    depot = np.array([frame_width / 2, PAPER_DEPOT[1]])  # (160, 80) in a 320 px frame
    nodes = np.vstack([depot, centres])
    return np.floor(np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=-1))


def paper_instance(
    forecast: HandForecast,
    frame_width: int = PAPER_FRAME_WIDTH,
    visited: Sequence[int] = (),
    probability_threshold: float | None = None,
) -> DynamicInstance:
    """The paper's mapping: one 4-region TSPTW per keyframe, as a 5-cycle D-TSPTW.

    Node 0 the depot at (160, 80) with window [0, 20000]; node r + 1 region r (centre
    (80 r + 40, 150)), window [5000, 20000] if occupied at that keyframe, else [0, 5000];
    durations from :func:`paper_durations`. ``visited`` (region node ids 1..4) are removed from
    every cycle (the paper's variant); the forecast's contact delay is not used, as in the paper.
    """
    bad = sorted(int(v) for v in visited if not 1 <= int(v) <= PAPER_NUM_REGIONS)
    if bad:
        raise ValueError(f"visited region ids {bad} outside 1..{PAPER_NUM_REGIONS}")
    occupied = paper_occupied(forecast, frame_width, probability_threshold)
    present = [r + 1 for r in range(PAPER_NUM_REGIONS) if r + 1 not in set(visited)]
    cycles = []
    for k in range(NUM_KEYS):
        windows = [((0.0, PAPER_END),)]
        for node in present:
            busy = occupied[k, node - 1]
            windows.append(((PAPER_SPLIT, PAPER_END),) if busy else ((0.0, PAPER_SPLIT),))
        cycles.append(Cycle((0, *present), tuple(windows)))
    return DynamicInstance(paper_durations(frame_width), tuple(cycles), name="paper-occupancy")
