"""Does the clairvoyant reference give exactly the same shifts in two checkouts of forehand?

    python benchmarks/clairvoyant_equality.py --against /tmp/wt_clair_base   # this tree vs that
    python benchmarks/clairvoyant_equality.py --against /tmp/old --seeds 0,1,2 --units 2,3

Runs :func:`~forehand.hrc.bench.clairvoyant.run_clairvoyant` on each (seed, safety mode, units)
in a fresh process per tree (``PYTHONPATH=<tree>/src``) and compares, for exact equality: every
field of the shift's :func:`~forehand.hrc.bench.shift_metrics.shift_metrics` (but the wall
clock), the :class:`~forehand.hrc.bench.clairvoyant.ClairvoyantStats` (choices, forks,
completions, switches, the base policies' throughputs, the committed switches; not its
seconds) and the committed run's log (every per-step array, bit for bit, the visits and the
decisions). Exits 1 on any difference. A check, not a result: it writes no report.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import hashlib, json, math, sys, time
from dataclasses import asdict
import numpy as np
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
try:  # the packages since the layout; a checkout before it: hrc.loop
    from forehand.hrc.bench.clairvoyant import run_clairvoyant
    from forehand.hrc.bench.shift_metrics import shift_metrics
    from forehand.hrc.scenario.shift import ShiftConfig
except ImportError:
    from forehand.hrc.loop.clairvoyant import run_clairvoyant
    from forehand.hrc.loop.shift import ShiftConfig
    from forehand.hrc.loop.shift_metrics import shift_metrics

def digest(array):
    a = np.ascontiguousarray(array)
    return f"{a.dtype}{a.shape}:" + hashlib.sha256(a.tobytes()).hexdigest()

def plain(value):
    if isinstance(value, float):
        return repr(value)  # exact, NaN and inf included
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return plain(value.item())
    return value

out = []
for case in json.loads(sys.argv[1]):
    seed, mode, units = case
    started = time.perf_counter()
    run, stats = run_clairvoyant(make_layout(seed, LayoutFamily()), seed, ShiftConfig(units=units),
                                 safety_mode=mode)
    wall = time.perf_counter() - started
    metrics = asdict(shift_metrics(run))
    metrics.pop("wall_seconds", None)
    log = run.log
    arrays = {k: digest(getattr(log, k)) for k in ("times", "q", "qd", "paused", "stopping",
              "target", "hands", "distance", "target_distance", "required", "cause", "phase",
              "speed")}
    decisions = [(t, d.order, d.planned_starts, d.infeasible, d.depart_at, d.retarget, d.note)
                 for t, d in log.decisions]
    row = {
        "case": case,
        "metrics": plain(metrics),
        "stats": plain({"choices": stats.choices, "forks": stats.forks,
                        "completions": stats.completions, "switches": stats.switches,
                        "base_throughput": stats.base_throughput, "committed": stats.committed}),
        "log": plain({"arrays": arrays, "visits": [tuple(v.__dict__.values()) for v in log.visits],
                      "decisions": decisions, "makespan": log.makespan,
                      "safety_stops": log.safety_stops, "contacts": log.contacts,
                      "true_min_distance": log.true_min_distance,
                      "separation_violations": log.separation_violations}),
        "person": digest(np.array(run.worker.history)),
        "wall": wall,
    }
    out.append(row)
    print(json.dumps(row), flush=True)
"""


def run_tree(tree: Path, cases: list) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", WORKER, json.dumps(cases)], env=env,
                          capture_output=True, text=True, cwd=tree, check=False)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: failed\n{done.stderr[-3000:]}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", type=Path, required=True, help="the other checkout")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--modes", default="pfl,ssm")
    parser.add_argument("--units", default="2")
    args = parser.parse_args()
    cases = [(int(s), m, int(u)) for s in args.seeds.split(",") for m in args.modes.split(",")
             for u in args.units.split(",")]  # fmt: skip
    rows = {}
    for tree in (args.against.resolve(), ROOT):
        began = time.perf_counter()
        rows[tree] = run_tree(tree, cases)
        print(f"{tree}: {len(rows[tree])} shifts in {time.perf_counter() - began:.0f} s")
    old, new = rows[args.against.resolve()], rows[ROOT]
    differ = 0
    for a, b in zip(old, new, strict=True):
        same = all(a[k] == b[k] for k in ("case", "metrics", "stats", "log", "person"))
        differ += not same
        ratio = a["wall"] / b["wall"] if b["wall"] > 0 else math.nan
        print(f"seed {a['case'][0]} {a['case'][1]} units {a['case'][2]}: "
              f"{'identical' if same else 'DIFFERENT'}  throughput {a['metrics']['throughput']}"
              f"  choices {a['stats']['choices']} forks {a['stats']['forks']} completions "
              f"{a['stats']['completions']} switches {a['stats']['switches']}  "
              f"{a['wall']:.1f} s -> {b['wall']:.1f} s ({ratio:.2f}x)")
        if not same:
            for k in ("metrics", "stats", "log", "person"):
                if a[k] != b[k]:
                    print(f"  {k} differs:\n    old {json.dumps(a[k])[:600]}\n    new {json.dumps(b[k])[:600]}")
    print(f"{len(old) - differ} of {len(old)} shifts identical")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
