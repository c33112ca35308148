"""UniFormer backbone and HandForecaster: published sizes, shapes, MACs, normalisation."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from forehand.forecasting.flops import count_macs
from forehand.forecasting.model import HandForecaster, count_parameters, make_model
from forehand.forecasting.uniformer import PRESETS, Attention, UniFormer, UniFormerConfig


def _meta(preset: str, num_outputs: int = 42) -> UniFormer:
    with torch.device("meta"):
        return UniFormer(replace(PRESETS[preset], num_outputs=num_outputs))


@pytest.mark.parametrize(
    "preset, num_outputs, millions",
    [("S", 400, 21.40), ("B", 400, 49.81), ("S", 42, 21.22), ("B", 42, 49.63)],
)
def test_parameter_counts_match_published(preset, num_outputs, millions):
    """Parameter counts equal the published UniFormer-S/B figures to 2 decimals (millions)."""
    assert round(count_parameters(_meta(preset, num_outputs)) / 1e6, 2) == millions


def test_hand_forecaster_has_the_backbone_and_a_42_way_head():
    """make_model("S") has as many parameters as the 42-output UniFormer-S, buffers excluded."""
    with torch.device("meta"):
        model = make_model("S")
    assert count_parameters(model) == count_parameters(_meta("S"))
    assert model.head.out_features == 42


@pytest.mark.parametrize(
    "preset, shape, giga",
    [
        ("S", (1, 3, 8, 320, 320), 42.8),
        ("S", (1, 3, 8, 224, 224), 17.6),
        ("B", (1, 3, 8, 224, 224), 40.1),
        ("B", (1, 3, 8, 320, 320), 99.2),
    ],
)
def test_macs_match_published(preset, shape, giga):
    """Counted MACs are within 2 % of the published GMACs (counted on the meta device)."""
    assert count_macs(_meta(preset, 400), shape) == pytest.approx(giga * 1e9, rel=0.02)


def test_macs_are_linear_in_the_batch():
    """Twice the batch, twice the MACs."""
    model = _meta("XXS")
    assert count_macs(model, (2, 3, 8, 64, 64)) == 2 * count_macs(model, (1, 3, 8, 64, 64))


def test_attention_macs_include_both_matmuls():
    """An attention layer costs qkv + proj (4 N C^2) plus Q K^T and A V (2 N^2 C) per clip."""
    B, N, C = 2, 10, 64  # batch, tokens, channels
    assert count_macs(Attention(C, num_heads=2), (B, N, C)) == B * (4 * N * C * C + 2 * N * N * C)


@pytest.mark.parametrize(
    "shape", [(1, 3, 8, 64, 64), (2, 3, 4, 96, 128), (1, 3, 1, 32, 32), (1, 3, 5, 70, 90)]
)
def test_output_shapes_for_any_clip_size(shape):
    """Any clip of at least 32x32 pixels gives (B, 21) regressions and (B, 21) logits."""
    torch.manual_seed(0)
    model = make_model("XXS").eval()
    with torch.inference_mode():
        out = model(torch.randn(shape))
    assert set(out) == {"regression", "existence_logits"}
    assert out["regression"].shape == (shape[0], 21)
    assert out["existence_logits"].shape == (shape[0], 21)
    assert torch.isfinite(out["regression"]).all()


def test_feature_map_sizes_at_8x320():
    """Stage outputs at 8x320^2 are 4x80x80, 4x40x40, 4x20x20 and 4x10x10 (UniFormer-S)."""
    with torch.device("meta"):
        model = UniFormer(PRESETS["S"])
    seen = []
    for s in range(1, 5):
        embed = getattr(model, f"patch_embed{s}")
        embed.register_forward_hook(lambda m, i, o: seen.append(tuple(o.shape[1:])))
    with torch.inference_mode():
        features = model.eval().forward_features(torch.zeros(1, 3, 8, 320, 320, device="meta"))
    assert seen == [(64, 4, 80, 80), (128, 4, 40, 40), (320, 4, 20, 20), (512, 4, 10, 10)]
    assert features.shape == (1, 512)


def test_bad_video_shape_is_rejected():
    """A clip that is not (B, 3, T, H, W) with H, W >= 32 raises ValueError."""
    model = make_model("XXS")
    with pytest.raises(ValueError, match="must be >= 32"):
        model(torch.zeros(1, 3, 8, 16, 64))
    with pytest.raises(ValueError, match=r"\(B, 3, T, H, W\)"):
        model(torch.zeros(1, 8, 64, 64))


def test_normalisation_buffers_shift_and_scale_the_regression():
    """set_target_normalisation makes regression = mean + std * raw; logits are unchanged."""
    torch.manual_seed(0)
    model = make_model("XXS").eval()
    x = torch.randn(2, 3, 4, 64, 64)
    with torch.inference_mode():
        raw = model(x)
    mean, std = torch.linspace(100, 300, 21), torch.linspace(1, 50, 21)
    model.set_target_normalisation(mean, std)
    with torch.inference_mode():
        out = model(x)
    torch.testing.assert_close(out["regression"], mean + std * raw["regression"])
    torch.testing.assert_close(out["existence_logits"], raw["existence_logits"])
    assert {"offset", "scale"} <= set(model.state_dict())
    assert count_parameters(model) == count_parameters(make_model("XXS"))


def test_default_normalisation_is_raw_regression():
    """By default offset is 0 and scale is 1, the public code's raw pixel regression."""
    model = make_model("XXS")
    assert torch.equal(model.offset, torch.zeros(21))
    assert torch.equal(model.scale, torch.ones(21))


@pytest.mark.parametrize("std", [0.0, -1.0, float("nan")])
def test_non_positive_std_is_rejected(std):
    """A std that is not positive and finite raises ValueError."""
    with pytest.raises(ValueError, match="std must be positive"):
        make_model("XXS").set_target_normalisation(0.0, std)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"dims": (16, 32, 64)}, "dims"),
        ({"depths": (1, 0, 1, 1)}, "depths"),
        ({"head_dim": 0}, "head_dim"),
        ({"dims": (16, 32, 200, 128), "head_dim": 64}, r"dims\[2\]"),
        ({"mlp_ratio": 0.0}, "mlp_ratio"),
        ({"drop_path_rate": 1.0}, "drop_path_rate"),
        ({"dropout": -0.1}, "dropout"),
        ({"num_outputs": 0}, "num_outputs"),
    ],
)
def test_bad_config_is_rejected(changes, field):
    """An invalid UniFormerConfig field raises ValueError naming the field."""
    with pytest.raises(ValueError, match=field):
        replace(PRESETS["XXS"], **changes)


def test_config_accepts_lists():
    """Lists (as read from TOML) become tuples."""
    config = UniFormerConfig(dims=[16, 32, 64, 128], depths=[1, 1, 1, 1])
    assert config.dims == (16, 32, 64, 128) and config.depths == (1, 1, 1, 1)


def test_heads_per_stage():
    """Heads are dim // head_dim: UniFormer-S has 5 and 8, XXS (head_dim 32) 2 and 4."""
    assert (PRESETS["S"].num_heads(2), PRESETS["S"].num_heads(3)) == (5, 8)
    assert (PRESETS["XXS"].num_heads(2), PRESETS["XXS"].num_heads(3)) == (2, 4)
    assert replace(PRESETS["XXS"], head_dim=256).num_heads(2) == 1


def test_unknown_preset_lists_the_known_ones():
    """make_model with an unknown name raises ValueError listing the presets."""
    with pytest.raises(ValueError, match="known presets: XXS, XS, S, B"):
        make_model("M")


def test_unknown_override_is_rejected():
    """make_model with an override that is no config field raises ValueError naming it."""
    with pytest.raises(ValueError, match="depth"):
        make_model("XXS", depth=3)


def test_hand_forecaster_needs_42_outputs():
    """A HandForecaster with another number of outputs raises ValueError."""
    with pytest.raises(ValueError, match="num_outputs must be 42"):
        HandForecaster(replace(PRESETS["XXS"], num_outputs=400))


def test_stochastic_depth_rises_linearly():
    """Drop-path rates go from 0 in the first block to drop_path_rate in the last."""
    model = _meta("S")
    blocks = [b for s in range(1, 5) for b in getattr(model, f"blocks{s}")]
    rates = [b.drop_path.p for b in blocks]
    assert rates[0] == 0.0 and rates[-1] == pytest.approx(0.1)
    steps = [b - a for a, b in zip(rates, rates[1:])]
    assert steps == pytest.approx([0.1 / (len(rates) - 1)] * len(steps))


def test_eval_is_deterministic_and_train_drops_paths():
    """Eval mode repeats its output; in train mode drop path makes two calls differ."""
    torch.manual_seed(0)
    model = make_model("XXS", drop_path_rate=0.5)
    x = torch.randn(4, 3, 4, 64, 64)
    with torch.no_grad():
        train = [model(x)["regression"] for _ in range(2)]
        model.eval()
        test = [model(x)["regression"] for _ in range(2)]
    assert not torch.equal(*train)
    torch.testing.assert_close(*test)


def test_gradient_checkpointing_gives_the_same_gradients():
    """Recomputing the global blocks in backward changes no gradient."""
    torch.manual_seed(0)
    plain = make_model("XXS", drop_path_rate=0.0)
    ckpt = make_model("XXS", drop_path_rate=0.0, grad_checkpointing=True)
    ckpt.load_state_dict(plain.state_dict())
    x = torch.randn(2, 3, 4, 64, 64)
    for model in (plain, ckpt):
        out = model(x)
        (out["regression"].sum() + out["existence_logits"].sum()).backward()
    for (name, a), b in zip(plain.named_parameters(), ckpt.parameters()):
        torch.testing.assert_close(a.grad, b.grad, msg=name)


def test_moments_pool_locates_a_single_active_token():
    """The moments pool of one active token at the right, bottom, last time gives +x, +y, +t."""
    from forehand.forecasting.uniformer import _moments

    x = torch.zeros(1, 2, 3, 3, 3)
    x[0, 1, 2, 2, 2] = 27.0  # channel 1 at t, y, x = last; mean over 27 tokens is 1
    features = _moments(x)
    assert features.shape == (1, 8)
    # [mean c0, mean c1, x c0, x c1, y c0, y c1, t c0, t c1]
    torch.testing.assert_close(features[0], torch.tensor([0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]))


def test_small_presets_pool_moments_published_presets_pool_means():
    """S and B keep the published mean pool (and parameter counts); XXS and XS use moments."""
    from forehand.forecasting.uniformer import PRESETS

    assert [PRESETS[p].pool for p in ("XXS", "XS", "S", "B")] == [
        "moments",
        "moments",
        "mean",
        "mean",
    ]
