"""The time ledger: nested parts count once, the breakdown adds up to the total."""

import pytest

from forehand.hrc.runtime import timing
from forehand.hrc.runtime.timing import TimeLedger, format_breakdown


class _Clock:
    """A clock that moves only when told to."""

    def __init__(self):
        self.now = 100.0

    def perf_counter(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    fake = _Clock()
    monkeypatch.setattr(timing, "time", fake)
    return fake


def test_time_in_a_nested_part_counts_for_the_inner_part_only(clock):
    ledger = TimeLedger()
    with ledger.part("plan"):
        clock.now += 2.0
        with ledger.part("forecast"):
            clock.now += 0.5
            with ledger.part("render"):
                clock.now += 3.0
        clock.now += 1.0
        started = ledger.start("render")
        clock.now += 0.25
        ledger.stop(started)
    assert ledger.seconds("plan") == 3.0
    assert ledger.seconds("forecast") == 0.5
    assert ledger.seconds("render") == 3.25
    assert ledger.seconds("report") == 0.0


def test_the_breakdown_adds_up_to_the_total_with_the_rest_as_other(clock):
    ledger = TimeLedger()
    with ledger.part("render"):
        clock.now += 6.0
    with ledger.part("plan"):
        clock.now += 2.0
    parts = ledger.breakdown(10.0, ("render", "forecast", "plan", "report"))
    assert list(parts) == ["render", "forecast", "plan", "report", "other"]
    assert {k: v["seconds"] for k, v in parts.items()} == {
        "render": 6.0,
        "forecast": 0.0,
        "plan": 2.0,
        "report": 0.0,
        "other": 2.0,
    }
    assert parts["render"]["percent"] == 60.0 and parts["other"]["percent"] == 20.0
    line = format_breakdown(parts, 10.0)
    assert line == ("time 10.0 s: render 6.0 s (60 %), forecast 0.0 s (0 %), plan 2.0 s (20 %), "
                    "report 0.0 s (0 %), other 2.0 s (20 %)")  # fmt: skip


def test_a_part_stopped_before_the_part_opened_inside_it_is_refused(clock):
    ledger = TimeLedger()
    outer = ledger.start("plan")
    ledger.start("render")
    with pytest.raises(RuntimeError, match="part 'plan' stopped while a part opened inside"):
        ledger.stop(outer)


@pytest.mark.parametrize("name", ["", "other"])
def test_a_part_needs_a_name_of_its_own(name):
    with pytest.raises(ValueError, match="a part needs a name other than 'other'"):
        TimeLedger().start(name)


def test_a_breakdown_of_no_time_is_refused():
    with pytest.raises(ValueError, match="total must be positive seconds, got 0"):
        TimeLedger().breakdown(0.0)
