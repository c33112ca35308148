"""The layout family: valid workcells of every kind and size, reproducible, clear of the bins."""

import math

import numpy as np
import pytest

from forehand.hrc.cell.layouts import (
    KINDS,
    LayoutFamily,
    bin_positions,
    describe_layout,
    make_layout,
)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [4, 9, 16])
def test_every_kind_and_size_gives_a_valid_workcell_clear_of_the_bins(kind, n):
    family = LayoutFamily(kinds=(kind,), workpieces=(n, n))
    for seed in range(3):
        workcell = make_layout(seed, family)  # Workcell validates reach, overlap, the table
        assert len(workcell.workpieces) == n
        assert describe_layout(seed, family) == f"{kind} of {n}"
        services = [w.service_time for w in workcell.workpieces]
        assert all(0.5 <= s <= 5.0 for s in services)
        for centre in bin_positions(workcell).values():
            for piece in workcell.workpieces:
                assert math.dist(centre, piece.position) > 0.2


def test_layouts_are_reproducible_per_seed_and_differ_between_seeds():
    assert make_layout(7) == make_layout(7)
    drawn = {describe_layout(s) for s in range(30)}
    assert len(drawn) > 10  # kinds and sizes vary over seeds
    assert {d.split()[0] for d in drawn} == set(KINDS)


@pytest.mark.parametrize("n, spacing", [(6, 0.15), (16, 0.115)])
def test_random_placements_keep_their_spacing_or_pack_as_tight_as_footprints_allow(n, spacing):
    family = LayoutFamily(kinds=("random",), workpieces=(n, n), min_spacing=0.15)
    centres = np.array([w.position for w in make_layout(3, family).workpieces])
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1) + np.eye(n)
    assert gaps.min() >= spacing - 1e-9


def test_bad_families_are_refused():
    with pytest.raises(ValueError, match="kinds must be"):
        LayoutFamily(kinds=("ring",))
    with pytest.raises(ValueError, match="workpieces must be a range within 1..16"):
        LayoutFamily(workpieces=(4, 17))
    with pytest.raises(ValueError, match="service_seconds"):
        LayoutFamily(service_seconds=(3.0, 1.0))
