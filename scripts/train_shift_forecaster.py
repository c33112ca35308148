"""Retrain the video forecaster (UniFormer XXS) on the shifts' own frames, in one command.

    python scripts/train_shift_forecaster.py [--dev 12] [--heldout 4] [--minutes 10]
                                             [--init scratch,shipped] [--work DIR] [--overwrite]
    python scripts/train_shift_forecaster.py --loop RUN.json [--room ROOM.json]

The shipped video forecaster (``forecaster_sim_xxs.pt``) was trained on the old episodes (one
fixed cell, with the pick-to-light cue); the benchmark's shifts run in the redrawn cells of the
layout family and have no cue. This script:

1. exports ``--dev`` development shifts (train; the last 15 % val) and ``--heldout`` held-out
   shifts (test; seeds from ``--heldout-first`` of the held-out split, apart from the loop
   benchmark's first 8) with :func:`forehand.hrc.scenario.shift_export.export_shifts`: the frames
   the loop's video planner reads (``ShiftFrames``, 160 x 120), FHP labels from the shift's own
   future; reused and resumed when the folder's settings match;
2. trains ``configs/fhp_sim.toml`` (UniFormer XXS) once per ``--init``: ``scratch``, and
   ``shipped`` (fine-tuned from the old checkpoint's weights), in parallel processes, one torch
   thread each, ``--minutes`` of wall time each; the candidate with the lower val M.Disp (dev
   shifts) is the one judged;
3. scores every candidate on the held-out shifts' samples against the mean-position and
   no-motion baselines, and the old shipped checkpoint too (what ``proactive:video`` plans on
   today);
4. ships the judged candidate's weights to ``src/forehand/data/forecaster_shift_xxs.pt``
   **only if** its held-out M.Disp, anchored as the loop uses it, is below both baselines'
   (:func:`ships`); the old checkpoint is left as it is;
5. writes ``benchmarks/results/shift_forecaster.md`` and ``.json``.

``--loop RUN.json``: fold an in-loop run (``forehand bench collab ... --planners
reactive,proactive:<checkpoint> --references none --sweep safety=pfl,ssm,strict --split heldout``)
into the report, beside the track forecaster and the references of ``--room`` (the lead's run on
the same shifts: reactive, constant-velocity, track, perfect, clairvoyant), and exit.

Refuses to run while the shipped file exists unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "scripts"))

SHIPPED = ROOT / "src" / "forehand" / "data" / "forecaster_shift_xxs.pt"
OLD = ROOT / "src" / "forehand" / "data" / "forecaster_sim_xxs.pt"
DATA_VERSION = "v1"  # bump when the export recipe changes
EXPORT_TIMING = "export_timing.json"
BASELINES = ("mean_position", "no_motion")
INITS = ("scratch", "shipped")
REPORT = "shift_forecaster"
RESULTS = ROOT / "benchmarks" / "results"


def mdisp(m) -> float:
    return 0.5 * (m.l_mdisp + m.r_mdisp)


def ships(model: float, baselines: dict[str, float]) -> bool:
    """The shipping rule: the candidate's anchored held-out M.Disp is below every baseline's
    (``BASELINES`` all present; a NaN never ships)."""
    if any(name not in baselines for name in BASELINES):
        raise ValueError(f"the rule needs the baselines {BASELINES}, got {sorted(baselines)}")
    return bool(math.isfinite(model) and all(model < baselines[n] for n in BASELINES))


def refuse_overwrite(path: Path, overwrite: bool) -> str | None:
    """The refusal message while a shipped checkpoint exists and ``overwrite`` is not given."""
    if path.exists() and not overwrite:
        return f"{path} exists; pass --overwrite to replace it"
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dev", type=int, default=12, help="development shifts (train/val)")
    parser.add_argument("--heldout", type=int, default=4, help="held-out shifts (test)")
    parser.add_argument("--heldout-first", type=int, default=100,
                        help="first held-out seed index (the loop benchmark uses 0..7)")
    parser.add_argument("--minutes", type=float, default=10.0, help="training wall-time cap")
    parser.add_argument("--epochs", type=int, default=None, help="override the config's epochs")
    parser.add_argument("--init", default=",".join(INITS),
                        help="comma list of scratch, shipped (fine-tune the old checkpoint)")
    parser.add_argument("--work", type=Path, default=Path("/tmp/forehand_shift_forecaster"))
    parser.add_argument("--workers", type=int, default=2, help="export processes")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--loop", type=Path, default=None,
                        help="a collab JSON with the new forecaster in the loop: report it, exit")
    parser.add_argument("--room", type=Path, nargs="*", default=(),
                        help="collab JSONs on the same shifts with the track forecaster and "
                             "the references (reactive, constant-velocity, perfect, "
                             "clairvoyant); rows of the same section, planner and seed in "
                             "several files must agree")  # fmt: skip
    from _results import parse_args, provenance

    args = parse_args(parser, argv)
    if args.loop is not None:
        return fold_loop(args)
    refusal = refuse_overwrite(SHIPPED, args.overwrite)
    if refusal:
        print(refusal, file=sys.stderr)
        return 2
    inits = [i for i in args.init.split(",") if i]
    if not inits or any(i not in INITS for i in inits):
        parser.error(f"--init takes a comma list of {', '.join(INITS)}")
    meta = provenance(args.allow_dirty)

    import torch

    torch.set_num_threads(args.threads)  # one: two threads on 2 shared cores wait on each other
    from forehand.hrc.scenario.splits import split_seeds
    from forehand.hrc.scenario.shift_export import ShiftExportConfig, export_shifts

    started = time.monotonic()
    dev = split_seeds("dev", args.dev)
    heldout = split_seeds("heldout", args.heldout, first=args.heldout_first)
    data = args.work / f"shifts_{DATA_VERSION}"  # shifts kept per seed: any counts reuse them
    timing_path = data / EXPORT_TIMING
    tick = time.monotonic()
    report = export_shifts(data, dev, heldout, ShiftExportConfig(), workers=args.workers)
    if report.made or not timing_path.is_file():
        old = json.loads(timing_path.read_text()) if timing_path.is_file() else {"minutes": 0.0}
        timing = {"minutes": old["minutes"] + (time.monotonic() - tick) / 60,
                  "workers": args.workers, "frames": report.frames_rendered}  # fmt: skip
        timing_path.write_text(json.dumps(timing))
    export_timing = json.loads(timing_path.read_text())
    print(f"export: {report.shifts} shifts ({report.made} made now), samples {report.samples}")

    loop = data / "loop"
    runs = {i: args.work / f"run_{i}_{time.strftime('%Y%m%d_%H%M%S')}" for i in inits}
    jobs = [(i, str(loop), str(runs[i]), args.seed, args.minutes, args.epochs, args.threads)
            for i in inits]  # fmt: skip
    if len(jobs) == 1:
        results = [_train_job(jobs[0])]
    else:
        with multiprocessing.get_context("spawn").Pool(len(jobs)) as pool:
            results = pool.map(_train_job, jobs)
    trained = dict(zip(inits, results))
    evaluation = evaluate(loop, {i: runs[i] / "best.pt" for i in inits} | {"old": OLD},
                          args.work)  # fmt: skip
    judged = min(inits, key=lambda i: trained[i]["best_val_mdisp"])
    anchored = evaluation["methods"][f"{judged}, anchored"]["mdisp"]
    baselines = {n: evaluation["methods"][n]["mdisp"] for n in BASELINES}
    ship = ships(anchored, baselines)

    from forehand.forecasting.train import load_checkpoint

    state = load_checkpoint(runs[judged] / "best.pt")
    candidate = runs[judged] / SHIPPED.name
    torch.save({k: state[k] for k in ("format", "config", "model", "epoch", "val")}, candidate)
    if ship:
        shutil.copyfile(candidate, SHIPPED)
    shutil.copyfile(runs[judged] / "metrics.jsonl", RESULTS / f"{REPORT}_metrics.jsonl")
    result = {
        "meta": meta,
        "data": {"dev_seeds": list(dev), "heldout_seeds": list(heldout),
                 "samples": report.samples, "export": export_timing,
                 "config": ShiftExportConfig().to_dict(), "minutes_cap": args.minutes,
                 "epochs": args.epochs},
        "training": trained, "judged": judged, "evaluation": evaluation,
        "shipped": ship, "size_mb": candidate.stat().st_size / 1e6,
        "candidate": str(candidate), "minutes_total": (time.monotonic() - started) / 60,
    }  # fmt: skip
    previous = _read_json()
    if previous.get("loop"):
        result["loop"] = previous["loop"]
    _write(result)
    return 0


def _train_job(job) -> dict:
    init, loop, run, seed, minutes, epochs, threads = job
    import torch

    torch.set_num_threads(threads)
    from forehand.forecasting.train import train, with_overrides
    from forehand.forecasting.train_config import TrainConfig

    model = {"pretrained": str(OLD)} if init == "shipped" else {}
    optim = {"epochs": epochs} if epochs else {}
    config = with_overrides(TrainConfig.from_toml(ROOT / "configs" / "fhp_sim.toml"),
                            data={"root": loop}, run={"seed": seed, "max_minutes": minutes},
                            model=model, optim=optim)  # fmt: skip
    tick = time.monotonic()
    result = train(config, Path(run), progress=False)
    return {"init": init, "run": run, "epochs": result.epochs_run, "best_epoch": result.best_epoch,
            "best_val_mdisp": float(result.best_mdisp),
            "minutes": (time.monotonic() - tick) / 60}  # fmt: skip


def evaluate(loop: Path, checkpoints: dict[str, Path], out_dir: Path) -> dict:
    """Held-out (test split) M.Disp / C.Disp of each checkpoint, plain and anchored, and of the
    baselines; displacement per keyframe."""
    from forehand.forecasting.baselines import NoMotionBaseline, evaluate_baselines
    from forehand.forecasting.evaluate import predict_split, split_annotations
    from forehand.forecasting.metric import evaluate_predictions
    from forehand.forecasting.predictions import read_predictions
    from train_default_forecaster import _keyframe_table, anchored_predictions

    test, train_split = split_annotations(loop, "test"), split_annotations(loop, "train")
    rows = dict(evaluate_baselines(train_split, test))
    keyed = {"no_motion": NoMotionBaseline().fit(train_split).predict(test)}
    for name, checkpoint in checkpoints.items():
        out = Path(out_dir) / f"test_predictions_{name}.json"
        predict_split(checkpoint, loop, "test", out, views=2, overwrite=True, progress=False)
        regressions = {k: r.regression for k, r in read_predictions(out).items()}
        anchored = anchored_predictions(test, regressions)
        rows[name] = evaluate_predictions(test, regressions)
        rows[f"{name}, anchored"] = evaluate_predictions(test, anchored)
        keyed[f"{name}, anchored"] = anchored
    _, per_key = _keyframe_table(test, keyed)

    def row(m) -> dict:
        return {"l_mdisp": m.l_mdisp, "l_cdisp": m.l_cdisp, "r_mdisp": m.r_mdisp,
                "r_cdisp": m.r_cdisp, "mdisp": mdisp(m),
                "cdisp": 0.5 * (m.l_cdisp + m.r_cdisp)}  # fmt: skip

    return {"test_samples": len(test.samples), "train_samples": len(train_split.samples),
            "methods": {k: row(m) for k, m in rows.items()}, "per_keyframe": per_key}  # fmt: skip


# ---------------------------------------------------------------------------------------------
# The in-loop measurement


def fold_loop(args) -> int:
    result = _read_json()
    if not result:
        print(f"{RESULTS / (REPORT + '.json')}: no training result to add the loop to",
              file=sys.stderr)  # fmt: skip
        return 2
    from _results import provenance

    rooms = [json.loads(Path(p).read_text()) for p in args.room]
    result["loop"] = loop_comparison(json.loads(args.loop.read_text()), merge_runs(rooms),
                                     str(args.loop), ", ".join(map(str, args.room)) or None)  # fmt: skip
    result["loop"]["meta"] = provenance(args.allow_dirty)
    _write(result)
    return 0


def merge_runs(docs: list[dict]) -> dict | None:
    """One collab document of the episodes of ``docs`` (ValueError where two disagree on a
    section, planner and seed's throughput)."""
    if not docs:
        return None
    seen: dict = {}
    for doc in docs:
        for section, body in doc["sections"].items():
            for e in body["episodes"]:
                key = (section, e["planner"], int(e["seed"]))
                if key in seen and abs(seen[key]["throughput"] - e["throughput"]) > 1e-9:
                    raise ValueError(f"{key}: throughput {seen[key]['throughput']} and "
                                     f"{e['throughput']} in two runs")  # fmt: skip
                seen[key] = e
    sections: dict = {}
    for (section, _, _), e in seen.items():
        sections.setdefault(section, {"episodes": []})["episodes"].append(e)
    return {"sections": sections}


def _throughput(doc: dict) -> dict[str, dict[str, dict[int, float]]]:
    """{section: {planner: {seed: throughput}}}."""
    out: dict = {}
    for section, body in doc["sections"].items():
        rows = out.setdefault(section, {})
        for e in body["episodes"]:
            rows.setdefault(e["planner"], {})[int(e["seed"])] = float(e["throughput"])
    return out


def loop_comparison(run: dict, room: dict | None, run_name: str, room_name: str | None) -> dict:
    """Per section: the video planner vs reactive, track and constant-velocity (paired
    differences with bootstrap intervals, each over the seeds both have), and its shipped share
    of the room (over the seeds with a clairvoyant run), beside the track forecaster's on the
    same seeds."""
    import numpy as np

    from forehand.hrc.runtime.metrics import paired_difference
    from forehand.hrc.bench.room import room_numbers

    mine, theirs = _throughput(run), _throughput(room) if room else {}
    out: dict = {"run": run_name, "room": room_name, "sections": {}}
    for section, planners in mine.items():
        video = [p for p in planners if p.startswith("proactive:") and p.endswith(".pt")]
        if not video:
            continue
        video_name = video[0]
        other = theirs.get(section, {})
        columns = {**other, **{p: v for p, v in planners.items() if p not in other}}
        reactive_check = None
        if "reactive" in planners and "reactive" in other:
            same = sorted(set(planners["reactive"]) & set(other["reactive"]))
            reactive_check = max((abs(planners["reactive"][s] - other["reactive"][s])
                                  for s in same), default=None)  # fmt: skip
        seeds = sorted(set(columns[video_name]) & set(columns.get("reactive", {})))

        def pair(a: str, b: str) -> dict | None:
            if a not in columns or b not in columns:
                return None
            both = [s for s in seeds if s in columns[a] and s in columns[b]]
            if not both:
                return None
            d = paired_difference([columns[a][s] for s in both], [columns[b][s] for s in both])
            return {"mean": d.mean, "low": d.low, "high": d.high, "n": d.episodes}

        diffs = {b: pair(video_name, b)
                 for b in ("reactive", "proactive:track", "proactive:constant-velocity")}  # fmt: skip
        diffs["track - reactive"] = pair("proactive:track", "reactive")
        means = {p: float(np.mean([columns[p][s] for s in seeds if s in columns[p]]))
                 for p in columns if any(s in columns[p] for s in seeds)}  # fmt: skip
        section_out: dict = {"seeds": seeds, "video": video_name, "mean": means,
                             "video_minus": diffs,
                             "reactive_max_abs_diff_vs_room": reactive_check}  # fmt: skip
        if "clairvoyant" in columns:
            shares = {}
            for label, name in (("video", video_name), ("track", "proactive:track")):
                both = [s for s in seeds if name in columns and s in columns[name]
                        and s in columns["clairvoyant"]]  # fmt: skip
                if not both:
                    continue
                numbers = room_numbers({
                    "reactive": np.array([columns["reactive"][s] for s in both]),
                    "clairvoyant": np.array([columns["clairvoyant"][s] for s in both]),
                    "proactive:track": np.array([columns[name][s] for s in both]),
                })  # fmt: skip
                shares[label] = {"room_pct": numbers["room"], "share": numbers["shipped_share"],
                                 "n": len(both)}  # fmt: skip
            section_out["share"] = shares
        out["sections"][section] = section_out
    return out


# ---------------------------------------------------------------------------------------------
# The report


def _read_json() -> dict:
    path = RESULTS / f"{REPORT}.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def _write(result: dict) -> None:
    from _results import write_report

    from forehand.atomic import write_atomic

    write_atomic(RESULTS / f"{REPORT}.json", json.dumps(result, indent=1) + "\n")
    body = render(result)
    print(body)
    write_report(REPORT, "Video forecaster retrained on the shifts' frames", body,
                 meta=result["meta"])  # fmt: skip


def _table(methods: dict, names: list[str]) -> list[str]:
    mean, still = methods["mean_position"]["mdisp"], methods["no_motion"]["mdisp"]
    lines = ["| method | L M.Disp | L C.Disp | R M.Disp | R C.Disp | M.Disp (L+R)/2 | "
             "C.Disp (L+R)/2 | vs mean | vs no-motion |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for name in names:
        m = methods[name]
        lines.append(f"| {name} | {m['l_mdisp']:.2f} | {m['l_cdisp']:.2f} | {m['r_mdisp']:.2f} "
                     f"| {m['r_cdisp']:.2f} | {m['mdisp']:.2f} | {m['cdisp']:.2f} "
                     f"| {1 - m['mdisp'] / mean:+.1%} | {1 - m['mdisp'] / still:+.1%} |")  # fmt: skip
    return lines


def _label(name: str) -> str:
    return {"scratch": "shift XXS, from scratch", "shipped": "shift XXS, fine-tuned from old",
            "old": "old checkpoint (forecaster_sim_xxs.pt)"}.get(name, name)  # fmt: skip


def render(result: dict) -> str:
    data, ev, training = result["data"], result["evaluation"], result["training"]
    export = data["export"]
    methods = ev["methods"]
    names = ["mean_position", "no_motion"]
    for c in [*training, "old"]:
        names += [c, f"{c}, anchored"]
    shown = {n: methods[n] for n in names}
    labelled = {(_label(n.split(", ")[0]) + (", anchored" if n.endswith("anchored") else "")
                 if n not in BASELINES else n): v for n, v in shown.items()}  # fmt: skip
    train_lines = [
        f"- {_label(i)}: {t['epochs']} epochs in {t['minutes']:.1f} min, best val epoch "
        f"{t['best_epoch']}, val M.Disp {t['best_val_mdisp']:.2f} px"
        for i, t in training.items()
    ]
    judged = result["judged"]
    anchored = methods[f"{judged}, anchored"]["mdisp"]
    versus = ", ".join(f"{n} {methods[n]['mdisp']:.2f}" for n in BASELINES)
    if result["shipped"]:
        decision = (f"**Shipped**: `src/forehand/data/{SHIPPED.name}` ({result['size_mb']:.1f} "
                    f"MB, weights only), the {_label(judged)} candidate: held-out M.Disp "
                    f"{anchored:.2f} px anchored beats both baselines ({versus}). The old "
                    f"`{OLD.name}` stays, reachable by path.")  # fmt: skip
    else:
        decision = (f"**NOT shipped** (candidate kept in the run folder): the {_label(judged)} "
                    f"candidate's held-out M.Disp {anchored:.2f} px anchored ({versus}) does "
                    "not beat both baselines.")  # fmt: skip
    keys = ("pre_45", "pre_30", "pre_15", "pre_frame", "contact")
    per_key = ["| method | " + " | ".join(keys) + " |", "| --- |" + " --- |" * len(keys)]
    for name, values in ev["per_keyframe"].items():
        label = _label(name.split(", ")[0]) + (", anchored" if name.endswith("anchored") else "")
        per_key.append(f"| {label} | " + " | ".join(f"{v:.2f}" for v in values) + " |")
    samples = data["samples"]
    lines = [
        "The video forecaster the loop ships (`forecaster_sim_xxs.pt`) was trained on the old "
        "episodes: one fixed cell, with the pick-to-light cue. The benchmark's shifts run in the "
        "redrawn cells of the layout family and show no cue. Here it is retrained on the "
        "shifts' own frames: `forehand.hrc.scenario.shift_export` runs each shift (8 units; the "
        "recording robot is reactive, static or proactive:knowable by seed, the safety mode "
        "pfl, ssm or strict), renders the frames the loop's video planner reads "
        "(`ShiftFrames`, 160 x 120, no cue; only the frames its two test-time views sample, a "
        "quarter, a clip's other frames repeating the nearest rendered one) at the loop's "
        "planning instants every 0.5 s, and labels each with the shift's own future at the "
        "five key times (FHP loop-sample rule: pre_45..pre_frame at +1/+16/+31/+46 frames from "
        "the window's last, contact the next arrival of either hand within 3 s).",
        "",
        f"Data: {len(data['dev_seeds'])} development shifts (seeds {data['dev_seeds'][0]}.."
        f"{data['dev_seeds'][-1]}: {samples['train']} train / {samples['val']} val samples) "
        f"and {len(data['heldout_seeds'])} held-out shifts (seeds {data['heldout_seeds'][0]}.."
        f"{data['heldout_seeds'][-1]}, apart from the loop benchmark's 1000000..1000007: "
        f"{ev['test_samples']} test samples), each shift its own cell of the family. Export "
        f"{export['minutes']:.1f} min ({export['workers']} processes, shared cores). Model: "
        "`configs/fhp_sim.toml` (UniFormer XXS, 8x112^2), one torch thread per candidate, the "
        "two trained side by side; test with 2 temporal views. Sized to the compute budget "
        "(2 CPU cores shared with a long benchmark; under an hour of CPU in all): few shifts, "
        f"a {data.get('minutes_cap', 10):g}-minute cap per candidate"
        + (f", {data['epochs']} epochs (the cosine schedule fitted to the cap)."
           if data.get("epochs") else "."),
        "",
        *train_lines,
        "",
        f"The candidate judged is the one with the lower val M.Disp (dev shifts): {_label(judged)}.",
        "",
        "Held-out shifts (test split):",
        "",
        *_table(labelled, list(labelled)),
        "",
        "M.Disp / C.Disp in pixels of the 160x120 frames; vs: how much lower (+) or higher (-) "
        "than the baseline's M.Disp. Anchored: each hand's five points shifted so that its "
        "pre_45 point lies on the hand seen there, as the loop uses a forecast "
        "(`anchor_to_observed`); no-motion reads the same pre_45 truth and keeps the hand "
        "there.",
        "",
        decision,
        "",
        "Displacement per keyframe (pixels, both hands pooled):",
        "",
        *per_key,
        "",
        "Shipping rule (`ships` in the script): the judged candidate ships only if its held-out "
        "anchored M.Disp ((L+R)/2) is below both the mean-position and the no-motion "
        "baseline's.",
        "",
        _loop_text(result.get("loop"), result["shipped"]),
        "",
        f"Training log: `{REPORT}_metrics.jsonl`. Reproduce: `python "
        "scripts/train_shift_forecaster.py --overwrite`, then the loop run and `--loop`.",
    ]
    return "\n".join(lines)


def _interval(d: dict | None) -> str:
    if not d or d.get("mean") is None or not math.isfinite(d["mean"]):
        return "n/a"
    return f"{d['mean']:+.2f} [{d['low']:+.2f}, {d['high']:+.2f}]"


def _share(s: dict | None) -> str:
    if not s or s.get("share") is None:
        return "n/a"
    v, lo, hi = s["share"]
    n = f" (n={s['n']})" if "n" in s else ""
    return "n/a (no room)" if not math.isfinite(v) else f"{v:.2f} [{lo:.2f}, {hi:.2f}]{n}"


def _room(s: dict | None) -> str:
    if not s or s.get("room_pct") is None:
        return "n/a"
    v, lo, hi = s["room_pct"]
    return f"{v:+.1f} % [{lo:+.1f}, {hi:+.1f}]"


def _loop_text(loop: dict | None, shipped: bool = False) -> str:
    if not loop:
        return "## In the loop\n\nNot measured yet (run the loop benchmark and `--loop`)."
    lines = [
        "## In the loop (held-out shifts)",
        "",
        f"`{loop['run']}` (the judged candidate, {'shipped' if shipped else 'not shipped'}, "
        "as `proactive:<file>.pt`, reactive beside it) "
        f"paired by seed with `{loop['room']}` (reactive, constant-velocity, track, perfect, "
        "clairvoyant on the same shifts and modes). Throughput in inspections per minute; "
        "differences with bootstrap 95 % intervals over the seeds; shipped share = (planner - "
        "reactive) / (clairvoyant - reactive).",
        "",
        "| cell | shifts | reactive | track | video | video - reactive | video - track | "
        "track - reactive | room | video share | track share |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    verdicts = []
    for section, s in loop["sections"].items():
        mean, d, share = s["mean"], s["video_minus"], s.get("share", {})
        video = s["video"]
        lines.append(
            f"| {section} | {len(s['seeds'])} ({s['seeds'][0]}..) | "
            f"{mean.get('reactive', math.nan):.2f} | "
            f"{mean.get('proactive:track', math.nan):.2f} | {mean[video]:.2f} | "
            f"{_interval(d.get('reactive'))} | {_interval(d.get('proactive:track'))} | "
            f"{_interval(d.get('track - reactive'))} | {_room(share.get('video'))} | "
            f"{_share(share.get('video'))} | "
            f"{_share(share.get('track'))} |"
        )
        vr, vt = d.get("reactive"), d.get("proactive:track")
        if vr and vr["high"] < 0:
            verdicts.append(f"{section}: the video planner is below reactive")
        elif vr and vr["low"] > 0:
            verdicts.append(f"{section}: the video planner beats reactive")
        else:
            verdicts.append(f"{section}: the video planner is not distinguishable from reactive")
        if vt and vt["high"] < 0:
            verdicts[-1] += " and below the track forecaster"
        elif vt and vt["low"] > 0:
            verdicts[-1] += " and above the track forecaster"
        checks = s.get("reactive_max_abs_diff_vs_room")
        if checks is not None:
            verdicts[-1] += f" (reactive rows of both runs agree to {checks:.3g})"
    lines += ["", "; ".join(verdicts) + "."]
    pays = [k for k, s in loop["sections"].items()
            if (s["video_minus"].get("reactive") or {}).get("low", -1) > 0]  # fmt: skip
    above_track = [k for k, s in loop["sections"].items()
                   if (s["video_minus"].get("proactive:track") or {}).get("low", -1) > 0]  # fmt: skip
    if not pays:
        lines += ["", "**The video forecaster does not pay in the loop here**: in no cell is the "
                  "planner on it above reactive with its interval clear of zero"
                  + ("" if above_track else ", nor above the track forecaster in any") + "."]  # fmt: skip
    lines += ["", "Shifts: the first held-out seeds of the loop benchmark (as many as the "
              "compute budget allowed: 4 per cell, where the benchmark reports 8), the same "
              "shifts as the references' run; a share's n is the number of those shifts "
              "with a clairvoyant run in the references' files."]  # fmt: skip
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
