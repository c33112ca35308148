"""The seeded suite: paired episodes, and the same results in worker processes."""

import dataclasses

import pytest

from forehand.hrc.bench.suite import run_suite
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.timing import TimeLedger


def _without_wall_time(metrics):
    return {k: v for k, v in dataclasses.asdict(metrics).items() if k != "median_replan_ms"}


def test_workers_give_the_same_results_in_seed_order():
    workcell = Workcell()
    kwargs = dict(episodes=2, seconds=8.0, first_seed=3, planners=("reactive", "oracle"),
                  keep=[4])  # fmt: skip
    here = run_suite(workcell, **kwargs)
    ledger = TimeLedger()
    there = run_suite(workcell, workers=2, ledger=ledger, **kwargs)
    assert there.seeds == (3, 4) and sorted(there.episodes) == [4]
    assert sorted(there.logs) == [("oracle", 4), ("reactive", 4)]
    for name in ("reactive", "oracle"):
        assert [_without_wall_time(m) for m in here.metrics[name]] == [
            _without_wall_time(m) for m in there.metrics[name]
        ]
    assert ledger.seconds("plan") > 0  # the workers' time, shared out


def test_bad_workers_are_refused():
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        run_suite(Workcell(), episodes=1, seconds=1.0, workers=0)
