"""The multi-task loss against hand-computed values (the paper's Eq. 3-6, public-code form)."""

import math

import pytest
import torch

from forehand.forecasting.loss import LossConfig, multitask_loss


def _batch():
    regression = torch.zeros(1, 21)
    target = torch.zeros(1, 21)
    mask = torch.zeros(1, 21)
    mask[0, :2] = 1.0
    target[0, 0], regression[0, 0] = 10.0, 0.0  # |d| = 10 >= beta 5: 10 - 5 / 2 = 7.5
    target[0, 1], regression[0, 1] = 2.0, 3.0  # |d| = 1 < 5: 0.5 * 1 / 5 = 0.1
    regression[0, 5] = 100.0  # masked out: costs nothing
    return regression, torch.zeros(1, 21), target, mask


def test_regression_term_is_masked_smooth_l1_over_mask_sum():
    """RLoss = (7.5 + 0.1) / 2 valid entries with beta 5; masked predictions are free."""
    terms = multitask_loss(*_batch())
    assert terms.regression.item() == pytest.approx(3.8, abs=1e-6)


def test_existence_term_is_bce_over_all_entries_divided_by_mask_sum():
    """CLoss with zero logits = 21 * log 2 / 2 valid entries."""
    terms = multitask_loss(*_batch())
    assert terms.existence.item() == pytest.approx(21 * math.log(2) / 2, abs=1e-6)


def test_alpha_and_beta_weight_the_two_terms():
    """Total = alpha * RLoss + beta * CLoss."""
    terms = multitask_loss(*_batch(), config=LossConfig(alpha=2.0, beta=0.5))
    assert terms.total.item() == pytest.approx(2 * 3.8 + 0.5 * 21 * math.log(2) / 2, abs=1e-5)


def test_smooth_l1_beta_one_is_the_papers_equation_3():
    """With beta 1: 10 - 0.5 and 0.5 * 1^2 -> (9.5 + 0.5) / 2."""
    terms = multitask_loss(*_batch(), config=LossConfig(smooth_l1_beta=1.0))
    assert terms.regression.item() == pytest.approx(5.0, abs=1e-6)


def test_all_missing_batch_gives_finite_loss():
    """A batch without any valid target does not divide by zero."""
    terms = multitask_loss(
        torch.ones(2, 21), torch.zeros(2, 21), torch.zeros(2, 21), torch.zeros(2, 21)
    )
    assert math.isfinite(terms.total.item())


def test_shape_mismatch_is_an_error():
    """Inputs of different shapes are rejected with the shapes in the message."""
    with pytest.raises(ValueError, match="regression"):
        multitask_loss(
            torch.zeros(2, 21), torch.zeros(2, 20), torch.zeros(2, 21), torch.zeros(2, 21)
        )


@pytest.mark.parametrize("field,value", [("alpha", -1.0), ("smooth_l1_beta", 0.0)])
def test_bad_loss_settings_name_the_field(field, value):
    """Negative weights and a non-positive beta are refused by name."""
    with pytest.raises(ValueError, match=f"loss.{field}"):
        LossConfig(**{field: value})
