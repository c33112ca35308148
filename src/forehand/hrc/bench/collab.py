"""The collaboration benchmark: planners on paired shifts, references, intervals, splits.

Every seed is one shift: a workcell of the family (:func:`~forehand.hrc.cell.layouts.make_layout`,
or the one given), a person (:func:`~forehand.hrc.sim.worker.draw_person`: speed, handedness,
routine variant, sequence), a fixed workload of ``units`` units, and the tracker's noise. Every
planner meets the same shift (paired), and each difference against ``reactive`` gets a bootstrap
95 % interval over the seeds.

References, each simulated against the true shift (the same person reacting to the robot):

- **clairvoyant**: a rollout of base policies on forks of the true simulation, at least each
  base policy on every shift by construction: the room any planner has
  (:mod:`forehand.hrc.bench.clairvoyant`); **ghost**: reactive with the supervisor and the
  person's hold-off off, an upper reference on throughput if safety cost nothing, not a
  policy; **noise-floor**: the best of 5 reseeded runs of one planner, what a best-of-N gains
  from noise alone (:mod:`forehand.hrc.bench.references`; results files of older runs hold a
  best-of-14 ``hindsight`` row instead, which loads under that name);
- **proactive:knowable**: the proactive planner on what could be known now (the reach in
  flight extrapolated from where the hand is to the step's nominal place, the step's median
  time; not the drawn times or aims); **proactive:perfect**: on the person's intended future
  with the robot absent and the job board frozen (not simulated with the candidate plan, so a
  reference for the planning side, not a bound).

Per section the four numbers of where anticipation pays (:mod:`forehand.hrc.bench.room`: room,
planning value, forecast value, shipped share) with paired intervals, in the summary's
``cell``.

Splits: ``dev`` seeds (0 .. 99 999) are for tuning; ``heldout`` seeds (from 1 000 000) are for
reporting. The person, routine variant, layout and units all derive from the seed, so the
held-out split's people and workcells are never the development ones
(:mod:`forehand.hrc.scenario.splits`); :func:`~forehand.hrc.scenario.splits.check_purpose`
refuses to tune on held-out seeds, and :func:`run_benchmark` asks what a run is for.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from forehand.hrc.bench.clairvoyant import ClairvoyantConfig
from forehand.hrc.bench.executors import LocalExecutor, Task
from forehand.hrc.bench.references import (
    LABELS,
    LEGACY,
    REFERENCES,
    better,
    noise_planner,
    run_reference,
)
from forehand.hrc.bench.room import beats, format_room, room_numbers
from forehand.hrc.bench.shift_metrics import ShiftMetrics, shift_metrics
from forehand.hrc.cell.layouts import LayoutFamily, describe_layout, make_layout
from forehand.hrc.cell.safety_mode import MODES, SafetyMode
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.metrics import paired_difference
from forehand.hrc.runtime.specs import parse_planner
from forehand.hrc.safety.modes import with_safety_mode
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.scenario.splits import check_purpose, split_of
from forehand.hrc.sim.routine import RoutineBook

DEFAULT_PLANNERS = (
    "static",
    "reactive",
    "gate-first",  # the fixed baseline of the cell's work: the inspection the person waits for
    "proactive:track",
    "proactive:constant-velocity",
    "proactive:routine",
    "proactive:knowable",
    "proactive:perfect",
)
BASELINE = "reactive"
HINDSIGHT = LEGACY  # older results files' best-of-14 reference (loads; never made anew)
DEFAULT_REFERENCES = REFERENCES


@dataclass(frozen=True)
class BenchSettings:
    """One benchmark configuration (what ``forehand bench collab`` takes)."""

    seeds: tuple[int, ...]
    planners: tuple[str, ...] = DEFAULT_PLANNERS
    shift: ShiftConfig = field(default_factory=ShiftConfig)
    family: LayoutFamily = field(default_factory=LayoutFamily)
    workcell: Workcell | None = None  # one workcell for every seed instead of the family
    references: tuple[str, ...] = DEFAULT_REFERENCES  # of forehand.hrc.bench.references
    clairvoyant: ClairvoyantConfig = field(default_factory=ClairvoyantConfig)
    noise_planner: str | None = None  # the noise floor's planner (None: the shipped one)
    routines: RoutineBook | None = None  # the variants people follow (default: the built-in)
    # overrides every workcell's [safety] mode (None: each workcell's own, the family's "pfl")
    safety_mode: str | None = None

    def __post_init__(self) -> None:
        if self.safety_mode is not None and self.safety_mode not in MODES:
            raise ValueError(f"safety_mode: unknown safety mode {self.safety_mode!r}; known: "
                             f"{', '.join(MODES)}")  # fmt: skip
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        object.__setattr__(self, "planners", tuple(self.planners))
        if not self.seeds:
            raise ValueError("seeds: at least one seed is needed")
        for spec in self.planners:
            parse_planner(spec)
        object.__setattr__(self, "references", tuple(self.references))
        for name in self.references:
            if name not in REFERENCES:
                raise ValueError(f"references: unknown reference {name!r}; known: "
                                 f"{', '.join(REFERENCES)}")  # fmt: skip
        if self.noise_planner is not None:
            parse_planner(self.noise_planner)
        if BASELINE not in self.planners:
            raise ValueError(
                f"planners must include {BASELINE!r}, the baseline of every difference"
            )


@dataclass
class SeedResult:
    seed: int
    layout: str
    metrics: dict[str, ShiftMetrics]
    hindsight_from: str = ""  # older files: the policy the best-of-14 hindsight row was
    seconds: float = 0.0
    notes: dict[str, str] = field(default_factory=dict)  # per reference: how it came about


_better = better  # (the name older code imports)


def run_seed(settings: BenchSettings, seed: int) -> SeedResult:
    """Every planner and every reference (:mod:`forehand.hrc.bench.references`) on shift
    ``seed``."""
    started = time.perf_counter()
    workcell = with_safety_mode(settings.workcell or make_layout(seed, settings.family),
                                settings.safety_mode)  # fmt: skip
    layout = "given workcell" if settings.workcell else describe_layout(seed, settings.family)
    result = SeedResult(seed, layout, {})
    routines = settings.routines
    for spec in settings.planners:
        began = time.perf_counter()
        run = run_shift(workcell, seed, spec, settings.shift, routines=routines)
        result.metrics[spec] = replace(shift_metrics(run), wall_seconds=time.perf_counter() - began)
    for name in settings.references:
        result.metrics[name], result.notes[name] = run_reference(
            name, workcell, seed, settings.shift, routines=routines, planners=result.metrics,
            noise=noise_planner(settings.planners, settings.noise_planner),
            clairvoyant=settings.clairvoyant,
        )  # fmt: skip
    result.seconds = time.perf_counter() - started
    return result


def _run_seed_job(job):
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return run_seed(*job)


def run_benchmark(
    settings: BenchSettings,
    purpose: str,
    *,
    workers: int = 1,
    progress: Callable[[SeedResult], None] | None = None,
    done: Sequence[SeedResult] = (),
) -> list[SeedResult]:
    """Every seed of ``settings`` (in seed order); ``purpose`` ``"report"`` or ``"tune"``
    (:func:`~forehand.hrc.scenario.splits.check_purpose`). ``done``: results already computed (a resumed run), skipped.
    ``workers`` > 1 runs seeds in spawned processes."""
    check_purpose(settings.seeds, purpose)
    have = {r.seed: r for r in done}
    todo = [s for s in settings.seeds if s not in have]
    results = dict(have)
    if workers <= 1 or len(todo) <= 1:
        for seed in todo:
            results[seed] = run_seed(settings, seed)
            if progress:
                progress(results[seed])
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(workers, len(todo)), mp_context=context) as pool:
            for result in pool.map(_run_seed_job, [(settings, s) for s in todo]):
                results[result.seed] = result
                if progress:
                    progress(result)
    return [results[s] for s in settings.seeds]


# -- summaries ---------------------------------------------------------------------------------

REPORTED = (
    ("throughput", "inspections / min", "{:.2f}"),
    ("time_to_finish", "time to finish (s)", "{:.1f}"),
    ("robot_idle", "robot idle", "{:.0%}"),
    ("robot_paused", "robot paused", "{:.0%}"),
    ("person_idle", "person idle", "{:.0%}"),
    ("person_waiting", "person waits for robot", "{:.0%}"),
    ("concurrent", "concurrent activity", "{:.0%}"),
    ("stops_per_minute", "stops / min", "{:.2f}"),
    ("min_separation", "min separation (m)", "{:.3f}"),
    ("violations", "violations", "{:.0f}"),
)


def columns(results: Sequence[SeedResult]) -> list[str]:
    return list(results[0].metrics)


def values(results: Sequence[SeedResult], planner: str, metric: str) -> np.ndarray:
    return np.array([getattr(r.metrics[planner], metric) for r in results], dtype=np.float64)


def relative_difference(a: np.ndarray, b: np.ndarray, resamples: int = 10_000, seed: int = 0):
    """100 (mean a / mean b - 1) over paired seeds with a bootstrap 95 % interval (resampling
    seeds): robust to single seeds with zero stops, unlike a mean of per-seed ratios."""
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if not len(a) or b.sum() == 0:
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    index = rng.integers(0, len(a), size=(resamples, len(a)))
    ratios = a[index].sum(axis=1) / np.maximum(b[index].sum(axis=1), 1e-12)
    low, high = np.percentile(100 * (ratios - 1), [2.5, 97.5])
    return float(100 * (a.sum() / b.sum() - 1)), float(low), float(high)


def summary(results: Sequence[SeedResult]) -> dict:
    """Per planner: the mean of every metric, and against the baseline the paired differences
    (throughput and stops per minute relative, in %, the others absolute) with intervals; the
    cell's four numbers (``cell``: room, planning value, forecast value, shipped share, those
    whose runs exist; :mod:`forehand.hrc.bench.room`); per planner the share of shifts where
    the clairvoyant reference did at least as well (``clairvoyant_at_least``)."""
    out: dict = {"episodes": len(results), "planners": {}}
    for planner in columns(results):
        row: dict = {}
        for metric, _, _ in REPORTED:
            v = values(results, planner, metric)
            row[metric] = float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
        row["finished"] = float(np.mean(values(results, planner, "finished")))
        row["violations"] = float(np.nansum(values(results, planner, "violations")))
        if planner != BASELINE:

            def base(metric: str) -> np.ndarray:
                return values(results, BASELINE, metric)

            def mine(metric: str, planner: str = planner) -> np.ndarray:
                return values(results, planner, metric)

            row["throughput_vs_reactive_pct"] = relative_difference(
                mine("throughput"), base("throughput")
            )
            row["stops_vs_reactive_pct"] = relative_difference(
                mine("stops_per_minute"), base("stops_per_minute")
            )
            for metric in ("time_to_finish", "person_waiting", "robot_paused", "concurrent"):
                d = paired_difference(mine(metric), base(metric))
                row[f"{metric}_vs_reactive"] = (d.mean, d.low, d.high)
        out["planners"][planner] = row
    throughput = {name: values(results, name, "throughput") for name in columns(results)}
    # the four numbers of the cell (forehand.hrc.bench.room): triples, the missing left out
    numbers = room_numbers(throughput)
    out["cell"] = {k: v for k, v in numbers.items() if isinstance(v, tuple)}
    out["cell_small_room"] = numbers["small_room"]
    planners = [p for p in columns(results) if p not in REFERENCES and p != LEGACY]
    out["clairvoyant_at_least"] = beats(throughput, "clairvoyant", planners)
    return out


def _interval(triple) -> str:
    mean, low, high = triple
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:+.1f} [{low:+.1f}, {high:+.1f}]"


def format_summary(results: Sequence[SeedResult]) -> str:
    """Markdown: the differences against reactive, then the means of every metric."""
    if not results:
        return "(no shifts yet)"
    s = summary(results)
    lines = [
        "| planner | throughput vs reactive (%) | stops/min vs reactive (%) | time to finish vs "
        "reactive (s) | person waits vs reactive (pp) | finished |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for planner, row in s["planners"].items():
        if planner == BASELINE:
            continue
        wait = row["person_waiting_vs_reactive"]
        lines.append(
            f"| {LABELS.get(planner, planner)} | {_interval(row['throughput_vs_reactive_pct'])} | "
            f"{_interval(row['stops_vs_reactive_pct'])} | {_interval(row['time_to_finish_vs_reactive'])}"
            f" | {_interval(tuple(100 * v for v in wait))} | {row['finished']:.0%} |"
        )
    lines += ["", "| planner | " + " | ".join(t for _, t, _ in REPORTED) + " |",
              "| --- |" + " ---: |" * len(REPORTED)]  # fmt: skip
    for planner, row in s["planners"].items():
        cells = []
        for metric, _, fmt in REPORTED:
            value = row[metric]
            cells.append(fmt.format(value) if math.isfinite(value) else "n/a")
        lines.append(f"| {LABELS.get(planner, planner)} | " + " | ".join(cells) + " |")
    if s["cell"] or "clairvoyant" in s["planners"]:
        lines += ["", "Where anticipation pays (throughput, paired bootstrap 95 % intervals):", "",
                  format_room({**s["cell"], "small_room": s["cell_small_room"]})]  # fmt: skip
    if s["clairvoyant_at_least"]:
        shares = ", ".join(f"{p} {v:.0%}" for p, v in s["clairvoyant_at_least"].items())
        lines += ["", f"clairvoyant >= planner on: {shares} of shifts"]
    return "\n".join(lines)


def rows(results: Sequence[SeedResult]) -> list[dict]:
    """One row per seed and planner (the JSON's ``episodes``)."""
    out = []
    for r in results:
        for planner, m in r.metrics.items():
            row = {"seed": r.seed, "split": split_of(r.seed), "layout": r.layout,
                   "planner": planner, **m.as_dict()}  # fmt: skip
            if planner == HINDSIGHT:
                row["hindsight_from"] = r.hindsight_from
            if planner in r.notes:
                row["note"] = r.notes[planner]
            out.append(row)
    return out


def with_deviation(settings: BenchSettings, deviation: float) -> BenchSettings:
    person = replace(settings.shift.person, deviation=float(deviation))
    return replace(settings, shift=replace(settings.shift, person=person))


# -- files ---------------------------------------------------------------------------------------

FORMAT = "forehand-collab-bench"


def settings_record(settings: BenchSettings) -> dict:
    """What identifies a run's configuration (a resumed run must match it)."""
    return {
        "planners": list(settings.planners),
        "shift": asdict(settings.shift),
        "family": asdict(settings.family),
        "workcell": None if settings.workcell is None else settings.workcell.to_toml(),
        "references": list(settings.references),
        "clairvoyant": asdict(settings.clairvoyant) if "clairvoyant" in settings.references else None,
        "noise_planner": (noise_planner(settings.planners, settings.noise_planner)
                          if "noise-floor" in settings.references else None),
        "routines": None if settings.routines is None else asdict(settings.routines),
        "safety_mode": effective_safety_mode(settings),
    }


def effective_safety_mode(settings: BenchSettings) -> str:
    """The safety mode the shifts of ``settings`` run in."""
    if settings.safety_mode is not None:
        return settings.safety_mode
    return (settings.workcell.safety if settings.workcell else SafetyMode()).mode


def result_from_rows(seed_rows: list[dict]) -> SeedResult:
    names = [f.name for f in fields(ShiftMetrics)]
    first = seed_rows[0]
    result = SeedResult(int(first["seed"]), str(first["layout"]), {})
    for row in seed_rows:
        # rows written before a metric existed take its default
        result.metrics[row["planner"]] = ShiftMetrics(**{k: row[k] for k in names if k in row})
        if row["planner"] == HINDSIGHT:
            result.hindsight_from = row.get("hindsight_from", "")
        if "note" in row:
            result.notes[row["planner"]] = row["note"]
    return result


def document(
    sections: dict[str, tuple[BenchSettings, list[SeedResult]]], with_summary: bool = True
) -> dict:
    """The JSON document: per section (a deviation rate) its settings, one row per seed and
    planner, and the summary with the interval of each difference (None while running)."""
    out = {"format": FORMAT, "version": 1, "sections": {}}
    for name, (settings, results) in sections.items():
        out["sections"][name] = {
            "settings": settings_record(settings),
            "seeds": list(settings.seeds),
            "episodes": rows(results),
            "summary": summary(results) if results and with_summary else None,
        }
    return out


def load_document(path) -> dict:
    """A results file written by :func:`document`; errors name the file and the field."""
    import json
    from pathlib import Path

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not JSON ({error})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: format: not a {FORMAT} file")
    if not isinstance(data.get("sections"), dict):
        raise ValueError(f"{path}: sections: missing")
    return data


def section_results(section: dict) -> list[SeedResult]:
    by_seed: dict[int, list[dict]] = {}
    for row in section["episodes"]:
        by_seed.setdefault(int(row["seed"]), []).append(row)
    return [result_from_rows(by_seed[s]) for s in sorted(by_seed)]


class ShiftsLost(RuntimeError):
    """Workers died during :func:`run_to_file`: their shifts are missing from the file (every
    other one is in it); ``lost`` holds (section, seed) of each."""

    def __init__(self, path, lost: list[tuple[str, int]]) -> None:
        self.lost = lost
        shown = ", ".join(f"{name} seed {seed}" for name, seed in lost[:4])
        more = f" and {len(lost) - 4} more" if len(lost) > 4 else ""
        super().__init__(f"{len(lost)} shift{'s' if len(lost) > 1 else ''} lost (a worker died):"
                         f" {shown}{more}; the others are in {path}: rerun with --resume to "
                         "complete it")  # fmt: skip


def run_to_file(
    sections: dict[str, BenchSettings],
    path,
    *,
    purpose: str = "report",
    workers: int = 1,
    resume: bool = False,
    progress: Callable[[str, SeedResult], None] | None = None,
    executor=None,
    overwrite: bool = False,
    extra: dict | None = None,
) -> dict:
    """Run every section (e.g. one per deviation rate, or per cell of a sweep) and keep
    ``path`` (JSON) up to date after every seed, atomically, so an interrupted run resumes
    (``resume``) where it stopped. An existing file is never replaced unless resuming it or
    told to (``overwrite``); a resumed file must hold the same settings and sections.

    ``executor`` (:mod:`forehand.hrc.bench.executors`; default: ``workers`` local processes)
    runs the shifts of every section as one pool of tasks, each result saved as it comes;
    shifts lost with a dead worker raise :class:`ShiftsLost` after the others are saved.
    ``extra``: more top-level fields of the document (a sweep's axes)."""
    import json
    from pathlib import Path

    from forehand.atomic import write_atomic

    path = Path(path)
    done: dict[str, list[SeedResult]] = {name: [] for name in sections}
    if path.exists() and not overwrite:
        if not resume:
            raise FileExistsError(f"{path} exists; pass --resume to continue it, --overwrite "
                                  "to replace it, or choose another file")  # fmt: skip
        old = load_document(path)
        strangers = [name for name in old["sections"] if name not in sections]
        if strangers:
            raise ValueError(f"{path}: sections.{strangers[0]}: not a section of this run "
                             f"(its sections: {', '.join(sections)}); resume with the same "
                             "options")  # fmt: skip
        for name, settings in sections.items():
            section = old["sections"].get(name)
            if section is None:
                continue
            if section["settings"] != json.loads(json.dumps(settings_record(settings))):
                raise ValueError(f"{path}: sections.{name}.settings differ from this run's; "
                                 "resume with the same options")  # fmt: skip
            done[name] = [r for r in section_results(section) if r.seed in set(settings.seeds)]
    state = {name: (settings, list(done[name])) for name, settings in sections.items()}

    def save() -> None:
        ordered = {}
        for name, (settings, results) in state.items():
            order = {s: i for i, s in enumerate(settings.seeds)}
            ordered[name] = (settings, sorted(results, key=lambda r: order[r.seed]))
        path.parent.mkdir(parents=True, exist_ok=True)
        doc = {**document(ordered, final), **(extra or {})}
        write_atomic(path, json.dumps(doc, indent=1, allow_nan=True))

    final = False
    tasks = []
    for name, settings in sections.items():
        check_purpose(settings.seeds, purpose)
        have = {r.seed for r in done[name]}
        tasks += [Task(name, settings, s) for s in settings.seeds if s not in have]

    def note(task, result: SeedResult) -> None:
        state[task.section][1].append(result)
        save()
        if progress:
            progress(task.section, result)

    lost = (executor or LocalExecutor(workers)).run(tasks, run_seed, note)
    if lost:
        save()  # what finished, no summaries: the run is not complete
        raise ShiftsLost(path, [(t.section, t.seed) for t in lost])
    final = True
    save()
    out = document({n: (s, sorted(r, key=lambda x: x.seed)) for n, (s, r) in state.items()})
    return {**out, **(extra or {})}
