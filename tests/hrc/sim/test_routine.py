"""Routines: the built-in task graphs, and routines that cannot be done refused by field."""

import pytest

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.routine import (
    DEFAULT_ROUTINES,
    PIECE,
    Routine,
    RoutineBook,
    Step,
)
from forehand.settings import SettingsError, to_toml


def test_builtin_routines_are_small_task_graphs_with_both_hands_and_a_mid_inspection():
    for routine in DEFAULT_ROUTINES.routines:
        assert 6 <= len(routine.steps) <= 12
        assert {s.hand for s in routine.steps} == {"dominant", "support"}
        gates = routine.gates()
        inspect = [i for i, s in enumerate(routine.steps) if s.inspect]
        assert len(inspect) == 1 and inspect[0] < routine.last_piece_step()
        # every piece step after the mid-unit inspection waits for it, nothing before it does
        for i, step in enumerate(routine.steps):
            expect = inspect[0] if step.place == PIECE and i > inspect[0] else None
            assert gates[i] == expect
        # the listed order is a topological order of the partial order
        for i, before in enumerate(routine.predecessors()):
            assert all(j < i for j in before)


def test_a_step_waiting_for_a_missing_step_is_refused_naming_the_field():
    with pytest.raises(ValueError, match=r"steps\[1\]\.after\[0\]: no step is named 'pick'"):
        Routine(
            "r",
            (
                Step("a", "dominant", "piece", 1.0),
                Step("b", "support", "piece", 1.0, after=("pick",)),
            ),
        )


def test_a_cycle_in_the_partial_order_is_refused_with_the_cycle():
    steps = (
        Step("a", "dominant", "piece", 1.0, after=("c",)),
        Step("b", "support", "piece", 1.0, after=("a",)),
        Step("c", "dominant", "piece", 1.0, after=("b",)),
    )
    with pytest.raises(ValueError, match=r"cycle: a -> c -> b -> a"):
        Routine("r", steps)


def test_steps_listed_against_their_order_are_refused():
    steps = (Step("a", "dominant", "piece", 1.0, after=("b",)), Step("b", "support", "piece", 1.0))
    with pytest.raises(ValueError, match=r"steps\[0\]\.after\[0\]: 'b' is listed after 'a'"):
        Routine("r", steps)


def test_bad_steps_are_refused():
    with pytest.raises(ValueError, match="hand must be one of"):
        Step("a", "left", "piece", 1.0)
    with pytest.raises(ValueError, match="seconds must be finite and positive"):
        Step("a", "dominant", "piece", 0.0)
    with pytest.raises(ValueError, match="only a step at the unit's workpiece"):
        Step("a", "dominant", "tray", 1.0, inspect=True)
    with pytest.raises(ValueError, match="no step is at the unit's workpiece"):
        Routine("r", (Step("a", "dominant", "tray", 1.0),))


def test_a_step_at_a_workpiece_the_workcell_lacks_is_refused_naming_the_field():
    book = RoutineBook((Routine("r", (Step("a", "dominant", "piece", 1.0),
                                      Step("jig", "support", "wp9", 1.0))),))  # fmt: skip
    names = tuple(w.name for w in Workcell().workpieces)
    with pytest.raises(ValueError, match=r"routines\[0\]\.steps\[1\]\.place: 'wp9' is not"):
        book.check_places(names)
    book.check_places((*names, "wp9"))  # a fixed station the workcell has is fine


def test_routines_load_from_toml_and_errors_name_the_file(tmp_path):
    path = tmp_path / "routines.toml"
    path.write_text(to_toml(DEFAULT_ROUTINES))
    assert RoutineBook.from_toml(path) == DEFAULT_ROUTINES
    text = path.read_text().replace('after = ["pick_base"]', 'after = ["pick_bse"]', 1)
    path.write_text(text)
    with pytest.raises(SettingsError, match=r"routines\.toml: .*no step is named 'pick_bse'"):
        RoutineBook.from_toml(path)
    with pytest.raises(FileNotFoundError, match="routine file not found"):
        RoutineBook.from_toml(tmp_path / "none.toml")


def test_the_shipped_routines_file_is_the_built_in_routines():
    from pathlib import Path

    path = Path(__file__).resolve().parents[3] / "configs" / "routines.toml"
    assert RoutineBook.from_toml(path) == DEFAULT_ROUTINES
