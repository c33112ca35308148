"""Make the track forecaster forehand ships, from scratch, in one command.

    python scripts/train_track_forecaster.py [--work data] [--train-shifts 340]
                                             [--test-shifts 60] [--workers 2] [--overwrite]

1. records ``--train-shifts`` development shifts (seeds 0..N-1, no rendering; the robot is
   reactive, static or proactive on knowable forecasts by turns, so the person meets every kind
   of robot) into ``WORK/tracks_dev`` and ``--test-shifts`` held-out shifts (seeds from
   1 000 000, with the routine baseline) into ``WORK/tracks_heldout``; both resume;
2. trains ``configs/tracks.toml`` into ``WORK/tracks_run`` (every tenth development shift
   validates; ``--resume`` semantics: an interrupted training continues);
3. scores the best epoch on the held-out shifts against the baselines;
4. ships the weights to ``src/forehand/data/track_forecaster.pt`` **only if** its held-out
   M.Disp is below no motion's and constant velocity's and its occupancy Brier score below the
   base rate's and no motion's (otherwise the shipped file is left as it is), and writes
   ``benchmarks/results/track_forecaster.md`` (the training log and the decision).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "src" / "forehand" / "data" / "track_forecaster.pt"
sys.path.insert(0, str(ROOT / "benchmarks"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--work", type=Path, default=ROOT / "data")
    parser.add_argument("--train-shifts", type=int, default=340)
    parser.add_argument("--test-shifts", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--overwrite", action="store_true", help="replace a shipped checkpoint")
    args = parser.parse_args()
    from _results import provenance, write_report

    from forehand.forecasting.track_train import TrackTrainConfig
    from forehand.hrc.scenario.splits import split_seeds
    from forehand.hrc.tracks.evaluate import evaluate_folder, format_evaluation
    from forehand.hrc.tracks.record import record_dataset
    from forehand.hrc.tracks.train import train_from_folder

    if SHIPPED.exists() and not args.overwrite:
        print(f"{SHIPPED} exists; --overwrite to replace it", file=sys.stderr)
        return 2
    meta = provenance()  # the code it starts from (refuses a dirty tree now, not at the end)
    started = time.perf_counter()
    dev, heldout, run = (args.work / n for n in ("tracks_dev", "tracks_heldout", "tracks_run"))
    record_dataset(dev, range(args.train_shifts), workers=args.workers)
    record_dataset(heldout, split_seeds("heldout", args.test_shifts), workers=args.workers,
                   routine=True)  # fmt: skip
    recorded = time.perf_counter() - started
    config = TrackTrainConfig.from_toml(ROOT / "configs" / "tracks.toml")
    best = train_from_folder(dev, run, config, resume=(run / "last.pt").exists())
    result = evaluate_folder(run / "best.pt", heldout)
    table, brier = result["displacement_px"], result["brier"]
    ours = table["track"]["MDisp"]
    beats = (ours < table["no-motion"]["MDisp"] and ours < table["constant-velocity"]["MDisp"]
             and brier["track"] < brier["base rate"] and brier["track"] < brier["no-motion"])  # fmt: skip
    if beats:
        shutil.copyfile(run / "best.pt", SHIPPED)
    log = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    body = [
        f"{args.train_shifts} development and {args.test_shifts} held-out shifts (recorded in "
        f"{recorded / 60:.1f} min; 0 when they were there already and reused); trained {len(log)} epochs in {log[-1]['seconds'] / 60:.1f} min "
        f"({best['parameters']} parameters, best epoch {best['epoch']}); settings "
        "`configs/tracks.toml`.",
        "",
        "| epoch | train loss | validation loss | val trajectory | val occupancy | minutes |",
        "|---|---|---|---|---|---|",
        *[
            f"| {r['epoch']} | {r['train_total']:.4f} | {r['val_total']:.4f} | "
            f"{r['val_trajectory']:.4f} | {r['val_occupancy']:.4f} | {r['seconds'] / 60:.1f} |"
            for r in log
        ],  # fmt: skip
        "",
        "## Held-out shifts",
        "",
        format_evaluation(result),
        "",
        "## Decision",
        "",
        (
            "Shipped to `src/forehand/data/track_forecaster.pt`: its held-out M.Disp is below no "
            "motion's and constant velocity's and its occupancy Brier score below the base rate's "
            "and no motion's."
            if beats
            else "**Not shipped**: it does not beat every baseline on the held-out shifts; the shipped "
            "file is left as it was."
        ),  # fmt: skip
    ]
    write_report("track_forecaster", "Track forecaster: training and the shipping decision",
                 "\n".join(body), meta=meta)  # fmt: skip
    return 0 if beats else 1


if __name__ == "__main__":
    sys.exit(main())
