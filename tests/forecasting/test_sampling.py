"""Clip samplers: the public FHP code's frame indices, exactly."""

from __future__ import annotations

import numpy as np
import pytest

from forehand.forecasting.sampling import ClipSampler, EvenViewSampler, TSNSampler


def public_view(t: int, num_views: int) -> list[int]:
    """The public code's test sampling, written out as it is there."""
    return [int(t * 7.5 / num_views + 7.5 * k) for k in range(8)]


def test_even_view_single_view_indices():
    """One view of 8 from 60 frames: int(7.5 k)."""
    assert EvenViewSampler(8, 1)(0).tolist() == [0, 7, 15, 22, 30, 37, 45, 52]


def test_even_view_two_views_indices():
    """Two views: view 1 is int(3.75 + 7.5 k)."""
    sampler = EvenViewSampler(num_frames=8, num_views=2)
    assert sampler(0).tolist() == [0, 7, 15, 22, 30, 37, 45, 52]
    assert sampler(1).tolist() == [3, 11, 18, 26, 33, 41, 48, 56]


@pytest.mark.parametrize("num_views", [1, 2, 3, 30])
def test_even_view_matches_public_formula(num_views: int):
    """Every view of 1, 2, 3 and 30 equals the public formula and stays inside the clip."""
    sampler = EvenViewSampler(8, num_views)
    for t in range(num_views):
        indices = sampler(t)
        assert indices.dtype == np.int64
        assert indices.tolist() == public_view(t, num_views)
        assert indices.max() < 60


def test_even_view_thirty_views_last():
    """View 29 of 30 is int(7.25 + 7.5 k) and ends at frame 59, the clip's last."""
    assert EvenViewSampler(8, 30)(29).tolist() == [7, 14, 22, 29, 37, 44, 52, 59]


def test_tsn_indices_inside_segments():
    """TSN draws index 7k + (0..6) for 8 of 60 frames, and covers every offset."""
    sampler = TSNSampler(8, 60)
    rng = np.random.default_rng(0)
    draws = np.stack([sampler(0, rng) for _ in range(400)])
    offsets = draws - 7 * np.arange(8)
    assert offsets.min() == 0 and offsets.max() == 6
    assert sampler.segment_length == 7 and sampler.num_views == 1


def test_tsn_seeded_reproducible():
    """The same seed gives the same draws; different seeds give different draws."""
    sampler = TSNSampler()
    first = sampler(0, np.random.default_rng(5))
    assert np.array_equal(first, sampler(0, np.random.default_rng(5)))
    draws = {tuple(sampler(0, np.random.default_rng(seed))) for seed in range(10)}
    assert len(draws) > 1


def test_tsn_needs_generator():
    """TSN without a generator is an error, not a silent global-state draw."""
    with pytest.raises(ValueError, match="rng"):
        TSNSampler()(0)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: TSNSampler(num_frames=61, clip_frames=60), "num_frames"),
        (lambda: TSNSampler(num_frames=0), "num_frames"),
        (lambda: EvenViewSampler(clip_frames=0), "clip_frames"),
        (lambda: EvenViewSampler(num_views=0), "num_views"),
        (lambda: EvenViewSampler(num_frames=2.5), "num_frames"),
    ],
)
def test_sampler_validation_names_field(make, field: str):
    """Bad settings raise ValueError naming the field."""
    with pytest.raises(ValueError, match=field):
        make()


def test_view_out_of_range():
    """A view index outside 0 .. num_views - 1 is rejected."""
    with pytest.raises(ValueError, match="view"):
        EvenViewSampler(8, 2)(2)


def test_samplers_satisfy_protocol():
    """Both samplers expose the ClipSampler attributes."""
    samplers: list[ClipSampler] = [TSNSampler(), EvenViewSampler(num_views=3)]
    assert [(s.num_frames, s.clip_frames, s.num_views) for s in samplers] == [
        (8, 60, 1),
        (8, 60, 3),
    ]
