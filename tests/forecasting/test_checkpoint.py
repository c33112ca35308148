"""Loading public-layout UniFormer checkpoints: round trip, wrappers, inflation, head, errors."""

from __future__ import annotations

import pytest
import torch

from forehand.forecasting.checkpoint import CheckpointError, load_pretrained, load_weights
from forehand.forecasting.model import make_model
from forehand.forecasting.uniformer import PRESETS, UniFormer

PUBLIC_KEYS = [
    "patch_embed1.proj.weight",
    "patch_embed1.norm.weight",
    "blocks1.0.pos_embed.weight",
    "blocks1.0.norm1.weight",
    "blocks1.0.norm1.running_mean",
    "blocks1.0.conv1.weight",
    "blocks1.0.attn.weight",
    "blocks1.0.conv2.weight",
    "blocks1.0.norm2.weight",
    "blocks1.0.mlp.fc1.weight",
    "blocks1.0.mlp.fc2.weight",
    "patch_embed4.proj.weight",
    "blocks3.0.pos_embed.weight",
    "blocks3.0.norm1.weight",
    "blocks3.0.attn.qkv.weight",
    "blocks3.0.attn.qkv.bias",
    "blocks3.0.attn.proj.weight",
    "blocks3.0.mlp.fc1.weight",
    "blocks4.0.mlp.fc2.bias",
    "norm.weight",
    "norm.running_var",
    "head.weight",
    "head.bias",
]


def _trained(preset: str = "XXS", seed: int = 0):
    """A model whose weights and BatchNorm statistics differ from a fresh one's."""
    torch.manual_seed(seed)
    model = make_model(preset)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.01 * torch.randn_like(p))
        model(torch.randn(2, 3, 4, 64, 64))  # train mode: updates the running statistics
    model.set_target_normalisation(torch.arange(21.0), 2.0)
    return model.eval()


def _outputs(model, seed: int = 1) -> dict[str, torch.Tensor]:
    x = torch.randn(2, 3, 4, 64, 64, generator=torch.Generator().manual_seed(seed))
    with torch.inference_mode():
        return model.eval()(x)


def test_state_dict_keys_are_the_public_layout():
    """Our state-dict keys are the public video UniFormer's (plus offset and scale)."""
    keys = set(make_model("XXS").state_dict())
    assert set(PUBLIC_KEYS) <= keys
    assert not any(k.startswith(("backbone.", "module.")) for k in keys)


def test_round_trip_through_a_file_gives_identical_outputs(tmp_path):
    """A saved {"model": state_dict} loads into a fresh model with identical eval outputs."""
    model = _trained()
    path = tmp_path / "ckpt.pt"
    torch.save({"model": model.state_dict(), "epoch": 3}, path)
    fresh = make_model("XXS")
    report = load_pretrained(fresh, path)
    assert report.inflated == report.dropped == report.missing == []
    for key, value in _outputs(model).items():
        torch.testing.assert_close(_outputs(fresh)[key], value, rtol=0, atol=0)


@pytest.mark.parametrize("wrapper", [None, "model", "model_state", "state_dict"])
@pytest.mark.parametrize("prefix", ["", "module.", "backbone.", "module.backbone."])
def test_wrappers_and_prefixes_are_accepted(wrapper, prefix):
    """Raw or wrapped state dicts, with module./backbone. prefixes, load the same weights."""
    model = _trained()
    state = {prefix + k: v for k, v in model.state_dict().items()}
    fresh = make_model("XXS")
    load_pretrained(fresh, state if wrapper is None else {wrapper: state, "cfg": "x"})
    torch.testing.assert_close(fresh.state_dict(), model.state_dict(), rtol=0, atol=0)


def test_two_dimensional_kernels_are_inflated():
    """Kernels of one frame, or 2D, are repeated over time and divided by the time size."""
    state = make_model("XXS").state_dict()
    patch = torch.randn(16, 3, 4, 4)  # a 2D (O, I, k, k) stem kernel, model has (16, 3, 3, 4, 4)
    pos = torch.randn(16, 1, 1, 3, 3)  # one frame deep, model has (16, 1, 3, 3, 3)
    state["patch_embed1.proj.weight"] = patch
    state["blocks1.0.pos_embed.weight"] = pos
    model = make_model("XXS")
    report = load_pretrained(model, state)
    assert sorted(report.inflated) == ["blocks1.0.pos_embed.weight", "patch_embed1.proj.weight"]
    expected = patch.unsqueeze(2).repeat(1, 1, 3, 1, 1) / 3
    torch.testing.assert_close(model.patch_embed1.proj.weight.data, expected)
    torch.testing.assert_close(
        model.blocks1[0].pos_embed.weight.data, pos.repeat(1, 1, 3, 1, 1) / 3
    )


def test_inflated_kernel_answers_a_still_clip_like_the_2d_kernel():
    """On a clip of identical frames an inflated kernel gives the 2D kernel's response."""
    model = make_model("XXS")
    state = model.state_dict()
    kernel = torch.randn(16, 1, 3, 3)
    state["blocks1.0.pos_embed.weight"] = kernel
    load_pretrained(model, state)
    image = torch.randn(1, 16, 8, 8)
    clip = image.unsqueeze(2).expand(1, 16, 5, 8, 8)  # (B, C, T, H, W), same frame 5 times
    conv = model.blocks1[0].pos_embed
    with torch.no_grad():
        out = conv(clip)[:, :, 2]  # a middle frame: the temporal padding does not reach it
        want = torch.nn.functional.conv2d(image, kernel, conv.bias, padding=1, groups=16)
    torch.testing.assert_close(out, want)


def test_head_with_other_outputs_is_dropped():
    """A 400-way head is dropped and reported; the backbone still loads."""
    source = _trained()
    state = source.state_dict()
    state["head.weight"] = torch.randn(400, 128)
    state["head.bias"] = torch.randn(400)
    model = make_model("XXS")
    head = model.head.weight.detach().clone()
    report = load_pretrained(model, {"model_state": state})
    assert report.dropped == ["head.weight", "head.bias"]
    assert set(report.missing) == {"head.weight", "head.bias"}
    assert torch.equal(model.head.weight, head)
    assert torch.equal(model.blocks3[0].attn.qkv.weight, source.blocks3[0].attn.qkv.weight)


def test_public_checkpoint_without_buffers_keeps_the_model_normalisation():
    """A public checkpoint (no offset/scale) leaves the model's normalisation as it is."""
    source = _trained()
    state = {k: v for k, v in source.state_dict().items() if k not in ("offset", "scale")}
    model = make_model("XXS")
    model.set_target_normalisation(5.0, 3.0)
    report = load_pretrained(model, state)
    assert sorted(report.missing) == ["offset", "scale"]
    assert torch.equal(model.offset, torch.full((21,), 5.0))


def test_checkpoint_of_another_preset_is_rejected():
    """An XS checkpoint into an XXS model raises ValueError naming the key and both presets."""
    state = make_model("XS").state_dict()
    with pytest.raises(ValueError) as error:
        load_pretrained(make_model("XXS"), state)
    message = str(error.value)
    assert "patch_embed1.proj.weight" in message
    assert "(32, 3, 3, 4, 4)" in message and "(16, 3, 3, 4, 4)" in message
    assert "preset XS" in message and "preset XXS" in message


def test_deeper_checkpoint_names_its_depths():
    """A B checkpoint into an S model says: depths (5, 8, 20, 7) = preset B, model is S."""
    with torch.device("meta"):
        state = UniFormer(PRESETS["B"]).state_dict()
        model = make_model("S")
    with pytest.raises(ValueError, match=r"depths \(5, 8, 20, 7\) = preset B.*= preset S"):
        load_pretrained(model, state)


def test_missing_backbone_key_is_an_error_unless_not_strict():
    """A missing backbone key raises ValueError naming it; not strict, it is reported."""
    state = make_model("XXS").state_dict()
    del state["blocks2.0.attn.weight"]
    with pytest.raises(
        ValueError,
        match=r"blocks2\.0\.attn\.weight \(shape \(32, 1, 5, 5, 5\) in the model\) is missing",
    ):
        load_pretrained(make_model("XXS"), state)
    report = load_pretrained(make_model("XXS"), state, strict_backbone=False)
    assert report.missing == ["blocks2.0.attn.weight"]


def test_unknown_backbone_key_is_an_error_unless_not_strict():
    """A key the model does not have raises ValueError; not strict, it is dropped."""
    state = make_model("XXS").state_dict()
    state["cls_token"] = torch.zeros(1, 1, 64)
    with pytest.raises(ValueError, match="cls_token"):
        load_pretrained(make_model("XXS"), state)
    assert load_pretrained(make_model("XXS"), state, strict_backbone=False).dropped == ["cls_token"]


def test_file_without_a_state_dict_is_rejected(tmp_path):
    """A file that holds no state dict raises ValueError naming the file."""
    path = tmp_path / "notes.pt"
    torch.save({"epoch": 3, "lr": 0.1}, path)
    with pytest.raises(ValueError, match="notes.pt: no state dict found"):
        load_pretrained(make_model("XXS"), path)


class _NotAWeight:
    """A class the weights-only unpickler refuses (any Python object but tensors and plain data)."""


def _torch_advice_is_left_out(message: str) -> None:
    assert "weights_only" not in message and "trusted source" not in message
    assert "safe_globals" not in message and "\x1b[" not in message


@pytest.mark.parametrize(
    "content, reason",
    [
        ({"model": {"w": _NotAWeight()}}, "it holds Python objects, not only tensors"),
        (b"not a checkpoint at all", "not a torch checkpoint (Unsupported operand"),
    ],
)
def test_a_file_torch_refuses_names_the_file_and_the_reason(tmp_path, content, reason):
    """A file weights-only loading refuses: the file and why, not torch's unsafe-load advice."""
    path = tmp_path / "suspect.pt"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        torch.save(content, path)
    with pytest.raises(CheckpointError) as error:
        load_pretrained(make_model("XXS"), path)
    message = str(error.value)
    assert message.startswith(f"{path}: cannot load the checkpoint: {reason}")
    _torch_advice_is_left_out(message)
    if "Python objects" in reason:
        assert "_NotAWeight" in message  # the offending class is named


def test_a_truncated_file_keeps_torchs_reason(tmp_path):
    path = tmp_path / "cut.pt"
    torch.save({"w": torch.zeros(64)}, path)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(
        CheckpointError, match=r"cut\.pt: cannot load the checkpoint: .*zip archive"
    ):
        load_weights(path)
    with pytest.raises(FileNotFoundError, match=r"gone\.pt: checkpoint not found"):
        load_weights(tmp_path / "gone.pt")


def test_forecaster_checkpoint_errors_leave_torchs_advice_out(tmp_path):
    """train.load_checkpoint (the Forecaster's and resume's loader) words it the same way."""
    from forehand.forecasting.train import load_checkpoint

    path = tmp_path / "run.pt"
    torch.save({"format": "x", "model": _NotAWeight()}, path)
    with pytest.raises(ValueError) as error:
        load_checkpoint(path)
    assert str(error.value).startswith(f"{path}: not a forehand forecaster checkpoint (it holds")
    _torch_advice_is_left_out(str(error.value))
