"""The references that bound the room: forks of a shift, the clairvoyant rollout, the ghost,
the noise floor, the cell's four numbers, the CLI's --references."""

import copy
import json
import math

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.bench.clairvoyant import ClairvoyantConfig, run_clairvoyant
from forehand.hrc.bench.collab import (
    BenchSettings,
    load_document,
    run_to_file,
    section_results,
    summary,
)
from forehand.hrc.bench.references import parse_references, reseeded, run_reference
from forehand.hrc.bench.room import format_room, paired_bootstrap, room_numbers
from forehand.hrc.bench.shift_metrics import shift_metrics
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.runtime.run import drive
from forehand.hrc.scenario.shift import ShiftConfig, finish_shift, prepare_shift, run_shift

SHORT = ShiftConfig(units=1, max_seconds=60.0)
FAMILY = LayoutFamily(kinds=("row",), workpieces=(4, 4))


def _cell(seed):
    return make_layout(seed, FAMILY)


@pytest.mark.parametrize("spec", ["reactive", "proactive:perfect"])
def test_a_deep_copy_of_a_shift_mid_run_goes_on_exactly_as_the_original(spec):
    """Person, robot, tracker, supervisor, planner and random states all travel with the copy:
    both finish the shift with the same log, step for step."""
    sim = prepare_shift(_cell(3), 3, spec, SHORT)
    run = sim.run
    for _ in range(6):
        run.decide(run.loop.planner.plan(run.advance()))
    fork = copy.deepcopy(sim)
    logs = []
    for s in (sim, fork):
        drive(s.run)
        logs.append(finish_shift(s).log)
    a, b = logs
    assert len(a.visits) == len(b.visits) > 0 and a.visits == b.visits
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.hands, b.hands)  # the tracker's noise went on the same
    assert a.makespan == b.makespan


def test_a_shift_run_through_loop_run_equals_run_shift():
    cell = _cell(5)
    whole = shift_metrics(run_shift(cell, 5, "reactive", SHORT))
    sim = prepare_shift(cell, 5, "reactive", SHORT)
    drive(sim.run)
    assert shift_metrics(finish_shift(sim)).throughput == whole.throughput


@pytest.mark.parametrize("seed,bases,delays", [(0, ("reactive", "gate-first"), (0.0, 1.5)),
                                               (1, ("reactive",), (0.0,)),
                                               (2, ("reactive",), (0.0,))])
def test_clairvoyant_is_at_least_its_base_policies_on_every_shift(seed, bases, delays):
    """By construction (the incumbent never falls, the committed run replays it): exactly,
    against each base policy's own run of the same shift."""
    cell = _cell(seed)
    settings = ClairvoyantConfig(bases=bases, delays=delays, horizon=1, rollout=None)
    run, stats = run_clairvoyant(cell, seed, SHORT, settings)
    mine = shift_metrics(run)
    for base in settings.bases:
        theirs = shift_metrics(run_shift(cell, seed, base, SHORT)).throughput
        assert stats.base_throughput[base] == theirs  # the fork replays the base's own run
        assert mine.throughput >= theirs
    assert stats.choices >= 1 and stats.forks >= stats.choices * (1 + len(delays))
    assert run.planner == "clairvoyant"


def test_clairvoyant_settings_refuse_what_cannot_be_forked():
    with pytest.raises(ValueError, match="'proactive:track' cannot run on a forked shift"):
        ClairvoyantConfig(bases=("proactive:track",))
    with pytest.raises(ValueError, match="clairvoyant.horizon"):
        ClairvoyantConfig(horizon=0)
    with pytest.raises(ValueError, match="clairvoyant.delays"):
        ClairvoyantConfig(delays=(-1.0,))


def test_the_ghost_never_holds_the_arm_and_the_person_never_holds_off():
    cell = _cell(1)
    ghost = run_shift(cell, 1, "reactive", SHORT, ghost=True)
    assert not ghost.log.paused.any() and ghost.log.safety_stops == 0
    assert np.all(ghost.log.speed == 1.0)
    metrics, note = run_reference("ghost", cell, 1, SHORT)
    assert metrics.robot_paused == 0.0 and "no supervisor" in note


def test_the_noise_floor_reseeds_the_tracker_not_the_person(monkeypatch):
    from forehand.hrc.bench import references

    monkeypatch.setattr(references, "NOISE_RUNS", 3)
    assert reseeded(SHORT, 7, 0) is SHORT
    one, two = reseeded(SHORT, 7, 1), reseeded(SHORT, 7, 2)
    assert len({SHORT.hand_source.seed, one.hand_source.seed, two.hand_source.seed}) == 3
    assert one.person == SHORT.person and one.units == SHORT.units
    cell = _cell(2)
    own = shift_metrics(run_shift(cell, 2, "reactive", SHORT))
    floor, note = run_reference("noise-floor", cell, 2, SHORT, planners={"reactive": own},
                                noise="reactive")  # fmt: skip
    assert floor.throughput >= own.throughput and note.startswith("reactive run ")


def test_room_numbers_are_the_differences_of_means_with_paired_intervals():
    ones = np.ones(4)
    runs = {"reactive": 10 * ones, "clairvoyant": 12 * ones, "proactive:perfect": 11 * ones,
            "proactive:constant-velocity": 10.5 * ones, "proactive:track": 11 * ones}  # fmt: skip
    numbers = room_numbers(runs, resamples=200)
    assert numbers["room"] == pytest.approx((20.0, 20.0, 20.0))
    assert numbers["planning_value"] == pytest.approx((10.0, 10.0, 10.0))
    assert numbers["forecast_value"] == pytest.approx((5.0, 5.0, 5.0))
    assert numbers["shipped_share"] == pytest.approx((0.5, 0.5, 0.5))
    assert numbers["small_room"] is False
    # paired: a constant shift between the runs has no width, whatever the seeds' spread
    spread = {"reactive": np.array([5.0, 10, 15, 20]), "clairvoyant": np.array([6.0, 11, 16, 21]),
              "proactive:track": np.array([5.5, 10.5, 15.5, 20.5])}  # fmt: skip
    share = room_numbers(spread, resamples=500)["shipped_share"]
    assert share == pytest.approx((0.5, 0.5, 0.5))
    missing = room_numbers({"reactive": ones, "clairvoyant": ones}, resamples=50)
    assert missing["planning_value"] is None and math.isnan(missing["shipped_share"] or math.nan)
    assert missing["small_room"] is True
    assert "needs proactive:perfect, reactive" in format_room(missing)
    assert "The room is small here" in format_room(missing)
    stats = paired_bootstrap({"a": np.array([1.0, np.nan, 3.0])},
                             lambda m: {"mean": m["a"]}, resamples=100)  # fmt: skip
    assert stats["mean"][0] == pytest.approx(2.0)  # the NaN shift left out


def test_unknown_references_are_named_with_the_known_ones(capsys, tmp_path):
    with pytest.raises(ValueError, match="unknown reference 'oracle'; known: clairvoyant, ghost, "
                                         "noise-floor"):
        parse_references("ghost,oracle")
    assert parse_references("none") == () and parse_references("ghost,ghost") == ("ghost",)
    out = tmp_path / "x.json"
    assert main(["bench", "collab", "--references", "hindsight", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--references: unknown reference 'hindsight'" in err[0]
    assert not out.exists()
    with pytest.raises(ValueError, match="references: unknown reference 'x'"):
        BenchSettings(seeds=(1,), planners=("reactive",), references=("x",))


def test_a_benchmark_with_references_writes_the_cell_s_numbers(tmp_path, capsys):
    path = tmp_path / "b.json"
    settings = BenchSettings(
        seeds=(1,), planners=("reactive", "proactive:perfect"), shift=SHORT, family=FAMILY,
        references=("clairvoyant",),
        clairvoyant=ClairvoyantConfig(bases=("reactive",), delays=(0.0,), horizon=1, rollout=None),
    )  # fmt: skip
    document = run_to_file({"deviation=0.1": settings}, path)
    section = load_document(path)["sections"]["deviation=0.1"]
    assert section["settings"]["references"] == ["clairvoyant"]
    results = section_results(section)
    for r in results:
        assert r.metrics["clairvoyant"].throughput >= r.metrics["reactive"].throughput
        assert "choices" in r.notes["clairvoyant"]
    s = summary(results)
    assert set(s["cell"]) == {"room", "planning_value"}  # no constant-velocity or track run
    assert s["cell"]["room"][0] >= 0
    assert json.loads(json.dumps(document["sections"]["deviation=0.1"]["summary"]["cell"]))
