"""The map: the sweep's axes turn real knobs of the family, bad values are refused naming the
axis and the range, cells become sections of a file that resumes, and the local executor loses
only the shift of a worker that dies."""

import json
import os
import sys
import time

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.bench.collab import BenchSettings
from forehand.hrc.bench.executors import LocalExecutor, Task, probe_address
from forehand.hrc.bench.sweep import (
    SPACING,
    ZONE_HOLDS,
    Cell,
    check_cells,
    parse_axis,
    sweep_cells,
    sweep_sections,
)
from forehand.hrc.cell.layouts import SPACING_RANGE, LayoutFamily, make_layout
from forehand.hrc.scenario.shift import ShiftConfig
from forehand.hrc.sim.worker import PersonConfig, draw_person

HELD = tuple(range(1_000_000, 1_000_030))


def quiet_settings(seeds, **kw) -> BenchSettings:
    """Two cheap planners on one-unit shifts, no references."""
    base = dict(planners=("reactive", "proactive:knowable"), references=(),
                shift=ShiftConfig(units=1, max_seconds=40.0),
                family=LayoutFamily(kinds=("row",), workpieces=(4, 4)))  # fmt: skip
    return BenchSettings(seeds=seeds, **{**base, **kw})


def test_axes_parse_and_bad_values_name_the_axis_and_the_range():
    assert parse_axis("safety=pfl,ssm,strict") == ("safety", ("pfl", "ssm", "strict"))
    assert parse_axis("spacing=0.1, 0.14") == ("spacing", (0.1, 0.14))
    assert parse_axis("workpieces=4,6") == ("workpieces", (4, 6))
    bad = {
        "colour=red": "--sweep: unknown axis 'colour'; known: safety, spacing, speed",
        "spacing": "--sweep: 'spacing' is not AXIS=V1,V2",
        "safety=pfl,fast": "--sweep safety: unknown mode 'fast'; valid: pfl, ssm, strict",
        "order=zigzag": "--sweep order: unknown order 'zigzag'; valid: adjacent, spread, assigned",
        "spacing=0.05": "--sweep spacing: 0.05 is outside the valid range 0.1..0.5",
        "speed=3": "--sweep speed: 3 is outside the valid range 0.5..2",
        "service=0": "--sweep service: 0 is outside the valid range (> 0 .. 4)",
        "workpieces=9": "--sweep workpieces: 9 is outside the valid range 2..8",
        "workpieces=4.5": "--sweep workpieces: '4.5' is not a number",
        "deviation=1.5": "--sweep deviation: 1.5 is outside the valid range 0..1",
        "spacing=0.1,0.1": "--sweep spacing: a value is given twice",
        "speed=": "--sweep speed: no values given",
    }
    for text, message in bad.items():
        with pytest.raises(ValueError) as error:
            parse_axis(text)
        assert str(error.value).startswith(message), (text, str(error.value))
    with pytest.raises(ValueError, match="--sweep safety: the axis is given twice"):
        sweep_cells([("safety", ("pfl",)), ("safety", ("ssm",))])
    assert SPACING == SPACING_RANGE  # the sweep's range is the family's


def test_cells_are_the_grid_first_axis_slowest_with_names_as_given():
    cells = sweep_cells([("safety", ("pfl", "ssm")), ("spacing", (0.1, 0.14))])
    assert list(cells) == ["safety=pfl,spacing=0.1", "safety=pfl,spacing=0.14",
                           "safety=ssm,spacing=0.1", "safety=ssm,spacing=0.14"]  # fmt: skip
    assert cells["safety=ssm,spacing=0.14"] == {"safety": "ssm", "spacing": 0.14}


def test_each_axis_turns_its_knob_in_the_family_and_the_person():
    base = quiet_settings(HELD[:3])
    cell = Cell(safety="ssm", spacing=0.12, speed=1.25, service=2.0, order="spread",
                workpieces=5, deviation=0.3).apply(base)  # fmt: skip
    assert cell.safety_mode == "ssm"
    assert cell.family.spacing == 0.12 and cell.family.workpieces == (5, 5)
    assert cell.family.service_seconds == (1.0, 10.0)
    person, default = cell.shift.person, PersonConfig()
    assert person.speed == pytest.approx(tuple(v / 1.25 for v in default.speed))
    assert person.fitts_a == pytest.approx(tuple(v / 1.25 for v in default.fitts_a))
    assert person.orders == ("spread",) and person.deviation == 0.3
    assert base.family.spacing is None and base.shift.person.orders == default.orders  # untouched
    for seed in base.seeds:
        workcell = make_layout(seed, cell.family)
        plain = make_layout(seed, base.family)
        assert len(workcell.workpieces) == 5
        points = np.array([w.position[:2] for w in workcell.workpieces])
        gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + 9 * np.eye(5)
        assert gaps.min(axis=1) == pytest.approx(np.full(5, 0.12), abs=0.005)  # row at its pitch
        services = [w.service_time for w in workcell.workpieces]
        assert min(services) >= 1.0 and max(services) <= 10.0
        drawn, faster = draw_person(seed, plain), draw_person(seed, plain, person)
        assert faster.speed == pytest.approx(drawn.speed / 1.25)
        assert faster.fitts_b == pytest.approx(drawn.fitts_b / 1.25)
        assert faster.order == "spread"


def test_the_service_axis_scales_each_drawn_service_time():
    family = LayoutFamily(kinds=("grid",))
    scaled = Cell(service=0.5).apply(quiet_settings((1,), family=family)).family
    for seed in HELD[:5]:
        a = [w.service_time for w in make_layout(seed, family).workpieces]
        b = [w.service_time for w in make_layout(seed, scaled).workpieces]
        assert b == pytest.approx([v / 2 for v in a], abs=0.006)  # both rounded to 0.01 s


def test_family_axes_refuse_a_given_workcell_and_cells_the_zone_cannot_hold():
    from forehand.hrc.cell.workcell import Workcell

    fixed = quiet_settings((1,), family=LayoutFamily(), workcell=Workcell())
    with pytest.raises(ValueError, match="--sweep spacing: an axis of the layout family"):
        Cell(spacing=0.12).apply(fixed)
    Cell(safety="ssm", order="assigned").apply(fixed)  # not family axes: fine
    sections = sweep_sections(quiet_settings(HELD[:3]),
                              [("workpieces", (4, 6)), ("spacing", (0.25,))])  # fmt: skip
    with pytest.raises(ValueError) as error:
        check_cells(sections)
    message = str(error.value)
    assert message.startswith("--sweep cell workpieces=6,spacing=0.25: seed 1000000: cannot "
                              "place 6 workpieces 0.25 m apart")  # fmt: skip
    assert message.endswith("at 0.25 m the person's zone holds about 4 workpieces")


@pytest.mark.parametrize("spacing,count", ZONE_HOLDS)
def test_the_zone_holds_what_the_hint_says(spacing, count):
    family = LayoutFamily(spacing=spacing, workpieces=(count, count))
    for seed in HELD:
        assert len(make_layout(seed, family).workpieces) == count


def test_cli_sweep_writes_cells_a_map_and_a_plot_and_guards_its_files(capsys, tmp_path):
    out, png = tmp_path / "map.json", tmp_path / "map.png"
    args = ["bench", "collab", "--seeds", "1000000", "--units", "1", "--seconds", "40",
            "--planners", "reactive,proactive:knowable", "--references", "none", "--workers", "1",
            "--sweep", "safety=pfl,ssm", "--sweep", "order=spread", "--json", str(out)]  # fmt: skip
    assert main([*args, "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "| safety | order | proactive:knowable vs reactive, throughput (%) | shifts |" in text
    data = json.loads(out.read_text())
    assert list(data["sections"]) == ["safety=pfl,order=spread", "safety=ssm,order=spread"]
    assert data["sweep"]["axes"] == {"safety": ["pfl", "ssm"], "order": ["spread"]}
    for name, section in data["sections"].items():
        assert section["settings"]["safety_mode"] == name.split(",")[0].split("=")[1]
        assert section["settings"]["shift"]["person"]["orders"] == ["spread"]
        assert {r["planner"] for r in section["episodes"]} == {"reactive", "proactive:knowable"}
        assert section["summary"] is not None
    assert png.stat().st_size > 10_000
    before = out.read_bytes()
    assert main(args) == 2  # the file exists
    assert "map.json exists; pass --resume to continue it, --overwrite" in capsys.readouterr().err
    assert main([*args, "--resume", "--plot", str(png)]) == 2
    assert "--plot " in capsys.readouterr().err
    changed = [a if a != "safety=pfl,ssm" else "safety=pfl" for a in args]
    assert main([*changed, "--resume"]) == 2
    assert "sections.safety=ssm,order=spread: not a section of this run" in capsys.readouterr().err
    assert out.read_bytes() == before  # nothing was overwritten
    assert main([*args, "--resume"]) == 0  # every shift is there: nothing runs again
    assert [r for s in json.loads(out.read_text())["sections"].values() for r in s["episodes"]] \
        == [r for s in data["sections"].values() for r in s["episodes"]]  # fmt: skip


def test_cli_bad_sweeps_and_ray_addresses_are_one_line_errors(capsys, tmp_path, monkeypatch):
    base = ["bench", "collab", "--seeds", "1000000", "--json", str(tmp_path / "x.json")]
    assert main([*base, "--sweep", "colour=red"]) == 2
    assert capsys.readouterr().err.strip().endswith("unknown axis 'colour'; known: safety, "
                                                    "spacing, speed, service, order, workpieces,"
                                                    " deviation")  # fmt: skip
    assert main([*base, "--sweep", "workpieces=6", "--sweep", "spacing=0.3"]) == 2
    assert "cannot place 6 workpieces 0.3 m apart" in capsys.readouterr().err
    # a map is a report: without --split or --seeds its shifts are the held-out ones
    unseeded = ["bench", "collab", "--episodes", "1", "--json", str(tmp_path / "x.json")]
    assert main([*unseeded, "--sweep", "workpieces=6", "--sweep", "spacing=0.3"]) == 2
    assert "spacing=0.3: seed 1000000: cannot place" in capsys.readouterr().err
    assert main([*base, "--ray-address", "127.0.0.1:1"]) == 2
    assert "--ray-address: only with --executor ray" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    assert main([*base, "--executor", "ray"]) == 2
    err = capsys.readouterr().err
    assert err == "forehand bench: error: --executor ray needs Ray: pip install 'forehand[ray]' " \
        "(ray==2.60.0)\n"  # fmt: skip
    assert not (tmp_path / "x.json").exists()


def test_an_address_where_nothing_answers_fails_quickly():
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ConnectionError, match=rf"--ray-address 127.0.0.1:{port}: no Ray cluster "
                       "answers there"):  # fmt: skip
        probe_address(f"127.0.0.1:{port}")
    with socket.socket() as silent:  # accepts connections (the kernel does) and never replies
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        address = "ray://127.0.0.1:%d" % silent.getsockname()[1]
        began = time.monotonic()
        with pytest.raises(ConnectionError, match="answers there \\(no reply within 0.3 s\\)"):
            probe_address(address, timeout=0.3)
        assert time.monotonic() - began < 2
    with pytest.raises(ValueError, match="is not HOST:PORT"):
        probe_address("somewhere")


def _double_or_die(settings, seed: int):
    """Work for the executor's test: the worker of seed 3 dies (after a moment, so that the
    other worker is busy too)."""
    if seed == 3:
        time.sleep(0.5)
        os._exit(1)
    time.sleep(0.2)
    return 2 * seed


def test_the_local_executor_loses_only_the_shifts_of_a_dead_worker():
    tasks = [Task("a", None, s) for s in range(8)]
    got: dict[int, int] = {}
    lost = LocalExecutor(2).run(tasks, _double_or_die, lambda t, r: got.__setitem__(t.seed, r))
    lost_seeds = {t.seed for t in lost}
    assert 3 in lost_seeds and len(lost_seeds) <= 2  # its shift and at most the one beside it
    assert got == {s: 2 * s for s in range(8) if s not in lost_seeds}  # the rest went on
    one: dict[int, int] = {}
    keep = lambda t, r: one.__setitem__(t.seed, r)  # noqa: E731
    assert LocalExecutor(1).run(tasks[:3], _double_or_die, keep) == []
    assert one == {0: 0, 1: 2, 2: 4}
