"""The collaboration benchmark: splits, the held-out guard, intervals, files that resume, the CLI."""

import json
import math

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.bench.collab import (
    BenchSettings,
    _better,
    load_document,
    relative_difference,
    run_to_file,
    section_results,
    summary,
)
from forehand.hrc.cell.layouts import LayoutFamily
from forehand.hrc.scenario.shift import ShiftConfig
from forehand.hrc.scenario.splits import SPLITS, check_purpose, split_of, split_seeds

TINY = dict(
    planners=("reactive", "proactive:knowable"),
    shift=ShiftConfig(units=1, max_seconds=40.0),
    family=LayoutFamily(kinds=("row",), workpieces=(4, 4)),
    references=("noise-floor",),
    noise_planner="proactive:knowable",
)
NOISE = "noise-floor"


def test_splits_are_disjoint_and_tuning_on_held_out_seeds_is_refused():
    dev, held = split_seeds("dev", 50), split_seeds("heldout", 50)
    assert not set(dev) & set(held)
    assert {split_of(s) for s in dev} == {"dev"} and {split_of(s) for s in held} == {"heldout"}
    check_purpose(dev, "tune")
    check_purpose(held, "report")
    with pytest.raises(ValueError, match="held out: they are for reporting only"):
        check_purpose([3, SPLITS["heldout"][0]], "tune")
    with pytest.raises(ValueError, match="unknown split"):
        split_seeds("test", 3)


def test_relative_difference_is_the_ratio_of_means_with_an_interval_around_it():
    a, b = np.array([11.0, 22.0, 33.0]), np.array([10.0, 20.0, 30.0])
    mean, low, high = relative_difference(a, b)
    assert mean == pytest.approx(10.0)
    assert low == pytest.approx(10.0) and high == pytest.approx(10.0)  # every resample is +10 %
    mean, low, high = relative_difference(np.array([1.0, 3.0]), np.array([2.0, 2.0]))
    assert mean == pytest.approx(0.0) and low < 0 < high
    assert math.isnan(relative_difference(np.zeros(2), np.zeros(2))[0])


def test_a_run_writes_rows_per_shift_and_planner_and_resumes_without_redoing(tmp_path):
    path = tmp_path / "bench.json"
    seeds = split_seeds("dev", 2)
    settings = BenchSettings(seeds=seeds[:1], **TINY)
    run_to_file({"deviation=0.1": settings}, path)
    first = load_document(path)
    rows = first["sections"]["deviation=0.1"]["episodes"]
    assert {(r["seed"], r["planner"]) for r in rows} == {
        (seeds[0], p) for p in ("reactive", "proactive:knowable", NOISE)
    }
    with pytest.raises(FileExistsError, match="--resume"):
        run_to_file({"deviation=0.1": settings}, path)
    more = BenchSettings(seeds=seeds, **TINY)
    calls = []
    document = run_to_file({"deviation=0.1": more}, path, resume=True,
                           progress=lambda section, result: calls.append(result.seed))  # fmt: skip
    assert calls == [seeds[1]]  # the finished shift is not run again
    results = section_results(document["sections"]["deviation=0.1"])
    assert [r.seed for r in results] == list(seeds)
    assert (
        results[0].metrics["reactive"]
        == section_results(first["sections"]["deviation=0.1"])[0].metrics["reactive"]
    )
    s = summary(results)["planners"]
    for planner in ("proactive:knowable", NOISE):
        assert len(s[planner]["throughput_vs_reactive_pct"]) == 3
    for r in results:  # the noise floor is the best of its runs, the planner's own included
        assert not _better(r.metrics["proactive:knowable"], r.metrics[NOISE])
        assert r.notes[NOISE].startswith("proactive:knowable run ")
    changed = BenchSettings(seeds=seeds, **{**TINY, "references": ("ghost",)})
    with pytest.raises(ValueError, match="settings differ"):
        run_to_file({"deviation=0.1": changed}, path, resume=True)


def test_settings_must_include_the_baseline():
    with pytest.raises(ValueError, match="must include 'reactive'"):
        BenchSettings(seeds=(1,), planners=("static",))
    with pytest.raises(ValueError, match="proactive needs a forecast"):
        BenchSettings(seeds=(1,), planners=("reactive", "proactive"))


def test_cli_collab_errors_name_the_option(capsys, tmp_path):
    assert main(["bench", "collab", "--seeds", "5-2", "--json", str(tmp_path / "a.json")]) == 2
    assert "--seeds: '5-2' is not a seed or a range" in capsys.readouterr().err
    assert main(["bench", "collab", "--forecaster", "oracle"]) == 2
    assert "--forecaster: unknown 'oracle'" in capsys.readouterr().err
    assert main(["bench", "collab", "--forecaster", str(tmp_path / "none.pt")]) == 2
    assert "none.pt: checkpoint not found" in capsys.readouterr().err
    assert main(["bench", "collab", "--planners", "reactive,oracle"]) == 2
    assert "unknown planner 'oracle'" in capsys.readouterr().err


def test_cli_collab_runs_explicit_seeds_and_writes_json(capsys, tmp_path):
    out = tmp_path / "b.json"
    code = main(["bench", "collab", "--seeds", "4", "--units", "1", "--seconds", "40",
                 "--planners", "reactive,proactive", "--forecaster", "knowable",
                 "--references", "none", "--workers", "1", "--json", str(out)])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "proactive:knowable" in text and "throughput vs reactive" in text
    data = json.loads(out.read_text())
    assert data["sections"]["deviation=0.1"]["seeds"] == [4]


def test_cli_refuses_a_routine_file_that_cannot_be_done(capsys, tmp_path):
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.sim.routine import Routine, RoutineBook, Step
    from forehand.settings import to_toml

    workcell = tmp_path / "cell.toml"
    workcell.write_text(Workcell().to_toml())  # workpieces wp0..wp3
    book = RoutineBook((Routine("jig", (Step("a", "dominant", "piece", 1.0),
                                        Step("b", "support", "wp9", 1.0))),))  # fmt: skip
    routines = tmp_path / "routines.toml"
    routines.write_text(to_toml(book))
    args = ["bench", "collab", "--workcell", str(workcell), "--routines", str(routines),
            "--json", str(tmp_path / "x.json")]  # fmt: skip
    assert main(args) == 2
    assert "routines.toml: routines[0].steps[1].place: 'wp9' is not" in capsys.readouterr().err
    routines.write_text(
        '[[routines]]\nname = "loop"\n'
        '[[routines.steps]]\nname = "a"\nhand = "dominant"\nplace = "piece"\nseconds = 1.0\n'
        'after = ["b"]\n'
        '[[routines.steps]]\nname = "b"\nhand = "support"\nplace = "piece"\nseconds = 1.0\n'
        'after = ["a"]\n'
    )
    assert main(args) == 2
    assert (
        "routines[0]: steps: the partial order has a cycle: a -> b -> a" in capsys.readouterr().err
    )


def test_a_section_without_shifts_formats_as_such():
    from forehand.hrc.bench.collab import format_summary

    assert format_summary([]) == "(no shifts yet)"
