"""The shift forecaster script: its shipping rule, its refusal to overwrite, its loop report."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location(
        "train_shift_forecaster", ROOT / "scripts" / "train_shift_forecaster.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ships_only_below_both_baselines(script):
    assert script.ships(10.0, {"mean_position": 12.0, "no_motion": 11.0})
    assert not script.ships(11.5, {"mean_position": 12.0, "no_motion": 11.0})  # no-motion wins
    assert not script.ships(12.5, {"mean_position": 12.0, "no_motion": 13.0})  # mean wins
    assert not script.ships(11.0, {"mean_position": 12.0, "no_motion": 11.0})  # a tie: no
    assert not script.ships(math.nan, {"mean_position": 12.0, "no_motion": 11.0})
    with pytest.raises(ValueError, match="baselines"):
        script.ships(1.0, {"mean_position": 12.0})


def test_refuses_to_overwrite_a_shipped_checkpoint(script, tmp_path, monkeypatch, capsys):
    shipped = tmp_path / "forecaster_shift_xxs.pt"
    shipped.write_bytes(b"weights")
    monkeypatch.setattr(script, "SHIPPED", shipped)
    work = tmp_path / "work"
    code = script.main(["--work", str(work), "--allow-dirty"])
    assert code == 2
    assert "--overwrite" in capsys.readouterr().err
    assert shipped.read_bytes() == b"weights" and not work.exists()  # nothing was made
    assert script.refuse_overwrite(shipped, overwrite=True) is None
    assert script.refuse_overwrite(tmp_path / "absent.pt", overwrite=False) is None


def _collab(section_rows: dict) -> dict:
    return {"sections": {name: {"episodes": [
        {"seed": seed, "planner": planner, "throughput": value}
        for planner, values in rows.items() for seed, value in values.items()
    ]} for name, rows in section_rows.items()}}  # fmt: skip


def test_loop_comparison_pairs_by_seed_and_shares_the_room(script):
    video = "proactive:/x/forecaster_shift_xxs.pt"
    run = _collab({"safety=pfl": {"reactive": {1: 10.0, 2: 12.0, 3: 11.0},
                                  video: {1: 11.0, 2: 13.0, 3: 12.0}}})  # fmt: skip
    room = _collab({"safety=pfl": {"reactive": {1: 10.0, 2: 12.0, 3: 11.0, 4: 9.0},
                                   "proactive:track": {1: 10.5, 2: 12.5, 3: 11.5, 4: 9.0},
                                   "clairvoyant": {1: 12.0, 2: 14.0, 3: 13.0, 4: 9.0}}})  # fmt: skip
    out = script.loop_comparison(run, room, "run.json", "room.json")["sections"]["safety=pfl"]
    assert out["seeds"] == [1, 2, 3]  # seed 4 has no video run
    assert out["reactive_max_abs_diff_vs_room"] == 0.0
    assert out["video_minus"]["reactive"]["mean"] == pytest.approx(1.0)
    assert out["video_minus"]["proactive:track"]["mean"] == pytest.approx(0.5)
    assert out["share"]["video"]["share"][0] == pytest.approx(0.5)  # 1 of a room of 2
    assert out["share"]["track"]["share"][0] == pytest.approx(0.25)
    text = script._loop_text({"run": "run.json", "room": "room.json",
                              "sections": {"safety=pfl": out}})  # fmt: skip
    assert "beats reactive" in text and "above the track forecaster" in text


sys.modules.pop("train_shift_forecaster", None)
