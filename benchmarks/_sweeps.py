"""Shared by the sweep scripts (collab_sweep.py, room_modes.py): a sweep run to its results file
with a record of every invocation, kept across ``--resume``, so that the file says where the
whole sweep ran and how long it took."""

from __future__ import annotations

import json
import time
from pathlib import Path

from forehand.atomic import write_atomic
from forehand.hrc.bench.collab import load_document, run_to_file
from forehand.hrc.bench.sweep import sweep_record


def run_recorded(sections: dict, path: Path, axes: list, *, executor, resume: bool,
                 meta: dict | None, width: int = 28) -> dict:  # fmt: skip
    """``run_to_file`` of the sweep's ``sections`` to ``path`` with its ``axes``' record and the
    document's ``runs`` (one per invocation: start, commit, shifts, wall seconds, executor),
    printing a line per finished shift. ``meta`` None (a smoke run): the file is replaced and
    no run is recorded."""
    began = time.perf_counter()
    done = {"n": 0}

    def progress(section, result):
        done["n"] += 1
        print(f"{done['n']:4d}  {section:{width}s} seed {result.seed}  {result.seconds:6.1f} s",
              flush=True)  # fmt: skip

    # every invocation's wall time and shifts, kept across resumes: what the whole sweep took
    runs = load_document(path).get("runs", []) if resume and path.exists() else []
    extra = {"sweep": sweep_record(axes), "runs": runs}
    document = run_to_file(sections, path, resume=resume, overwrite=meta is None,
                           executor=executor, progress=progress, extra=extra)  # fmt: skip
    if meta is None:
        return document
    runs.append({"started": meta["date"], "commit": meta["commit"], "shifts": done["n"],
                 "wall_s": round(time.perf_counter() - began, 1),
                 "executor": executor.describe()})  # fmt: skip
    document = {**document, "runs": runs}
    write_atomic(path, json.dumps(document, indent=1, allow_nan=True))
    return document
