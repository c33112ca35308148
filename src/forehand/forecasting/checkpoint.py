"""Load UniFormer checkpoints in the public layout into our models.

A checkpoint file holds a state dict, or a dict with the state dict under "model",
"model_state" or "state_dict". Keys are the public video UniFormer's (``patch_embed1.proj.weight``,
``blocks1.0.pos_embed.weight``, ``blocks3.0.attn.qkv.weight``, ``norm.weight``,
``head.weight``, ...), optionally behind a "module." or "backbone." prefix. The rules of the
public code: a kernel that differs only in its temporal size (a 2D kernel, or one frame deep) is
inflated, repeated over time and divided by the time size, so it answers a still clip as the 2D
kernel answered the image; a head with another number of outputs is dropped.

Files load with ``torch.load(..., weights_only=True)`` (:func:`load_weights`): no code runs from
a checkpoint. A file that cannot be loaded so is an error naming the file and torch's reason,
without torch's advice to retry with the unsafe loader.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.nn as nn

from .uniformer import PRESETS

WRAPPERS = ("model", "model_state", "state_dict")
PREFIXES = ("module.", "backbone.")
NOT_BACKBONE = ("head.weight", "head.bias", "offset", "scale")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
# torch's advice on how to load the file anyway: retry unsafely, allowlist globals, read the docs.
_ADVICE = re.compile(r"weights_only|trust(ed)? (the )?source|safe_globals|documentation of torch")


class CheckpointError(ValueError):
    """A checkpoint file that cannot be loaded; the message names the file and the reason."""


def load_weights(path: str | Path) -> Any:
    """``torch.load`` of a checkpoint on the CPU, weights only (no code runs from the file).

    Raises FileNotFoundError or :class:`CheckpointError` naming the file and the reason.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # truncated, not a torch file, or holding non-tensor objects
        raise CheckpointError(
            f"{path}: cannot load the checkpoint: {load_error_reason(error)}"
        ) from None


def load_error_reason(error: BaseException) -> str:
    """What went wrong in ``torch.load``, without its advice to load with weights_only=False.

    A weights-only refusal is summarised and the unpickler's own line kept (``Unsupported
    global: GLOBAL mymodule.MyClass ...``: the file holds Python objects; ``Unsupported operand
    110``: it is no torch file); any other error is torch's message less the sentences that
    advise loading the file anyway.
    """
    text = _ANSI.sub("", str(error))
    marker = "WeightsUnpickler error:"
    refused = marker in text
    if refused:
        text = text.split(marker, 1)[1]
    # torch's lines and sentences; a line break ends a sentence too ("Unsupported operand 110")
    sentences = [s for line in text.splitlines() for s in re.split(r"(?<=[.!?])\s+", line.strip())]
    reason = " ".join(s for s in sentences if s and not _ADVICE.search(s)).rstrip(".")
    if not refused:
        return reason or type(error).__name__
    if reason.startswith("Unsupported global"):
        return f"it holds Python objects, not only tensors and plain containers ({reason})"
    return f"not a torch checkpoint ({reason or type(error).__name__})"


@dataclass
class LoadReport:
    """What a load did: keys inflated, checkpoint keys not loaded, model keys left as they were."""

    inflated: list[str] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        parts = [f"{len(v)} {k}: {', '.join(v)}" for k, v in vars(self).items() if v]
        return "; ".join(parts) or "all keys loaded as they are"


def _state_dict(source: str | Path | Mapping[str, object]) -> tuple[dict, str]:
    """The checkpoint's state dict, prefixes stripped, and a name for error messages."""
    name = "state dict"
    if isinstance(source, str | Path):
        name = str(source)
        source = load_weights(source)
    if not isinstance(source, Mapping):
        raise ValueError(f"{name}: expected a dict, got {type(source).__name__}")
    for key in WRAPPERS:
        if isinstance(source.get(key), Mapping):
            source = source[key]
            break
    if not all(isinstance(v, torch.Tensor) for v in source.values()):
        raise ValueError(
            f"{name}: no state dict found; expected tensors, or one under a key of {WRAPPERS}; "
            f"top-level keys: {sorted(source)[:10]}"
        )
    state = {}
    for key, value in source.items():
        while key.startswith(PREFIXES):
            key = key.split(".", 1)[1]
        state[key] = value
    return state, name


def describe(state: Mapping[str, torch.Tensor]) -> str:
    """Dims and depths read from UniFormer keys, and the preset they match."""
    dims = tuple(
        int(state[f"patch_embed{s}.proj.weight"].shape[0])
        if f"patch_embed{s}.proj.weight" in state
        else None
        for s in range(1, 5)
    )
    depths = []
    for s in range(1, 5):
        found = {int(m.group(1)) for k in state if (m := re.match(rf"blocks{s}\.(\d+)\.", k))}
        depths.append(max(found) + 1 if found else 0)
    depths = tuple(depths)
    names = [n for n, c in PRESETS.items() if c.dims == dims and c.depths == depths]
    return f"dims {dims}, depths {depths} = {'preset ' + names[0] if names else 'no preset'}"


def _inflate(value: torch.Tensor, shape: torch.Size) -> torch.Tensor | None:
    """A (O, I, k, k) or (O, I, 1, k, k) kernel repeated to (O, I, t, k, k) / t, else None."""
    if value.dim() == 4 and len(shape) == 5:
        value = value.unsqueeze(2)  # (O, I, 1, k, k)
    if value.dim() != 5 or len(shape) != 5 or value.shape[2] != 1:
        return None
    if value.shape[:2] != shape[:2] or value.shape[3:] != shape[3:]:
        return None
    t = shape[2]
    return value.repeat(1, 1, t, 1, 1) / t


def load_pretrained(
    model: nn.Module,
    path_or_state_dict: str | Path | Mapping[str, object],
    strict_backbone: bool = True,
) -> LoadReport:
    """Load a public-layout UniFormer checkpoint into ``model``; returns what was done.

    With ``strict_backbone`` a backbone key the checkpoint lacks, or a shape that cannot be
    inflated, raises ValueError naming the key, both shapes and the presets of checkpoint and
    model; without it such keys are left as they are and reported. Missing head, ``offset``,
    ``scale`` and BatchNorm ``num_batches_tracked`` keys are reported, never fatal.
    """
    state, name = _state_dict(path_or_state_dict)
    own = model.state_dict()
    report = LoadReport()
    head = state.get("head.weight")
    if head is not None and "head.weight" in own and head.shape[0] != own["head.weight"].shape[0]:
        for key in ("head.weight", "head.bias"):
            if key in state:
                report.dropped.append(key)
                del state[key]

    def mismatch(key: str, message: str) -> None:
        if strict_backbone:
            raise ValueError(
                f"{name}: {key} {message}; checkpoint has {describe(state)}, "
                f"model has {describe(own)}"
            )

    loaded = dict(own)
    for key, value in state.items():
        if key not in own:
            if not key.startswith("head"):  # another head layout is dropped like a head
                mismatch(key, f"{tuple(value.shape)} is not in the model")
            report.dropped.append(key)
        elif value.shape == own[key].shape:
            loaded[key] = value
        elif (inflated := _inflate(value, own[key].shape)) is not None:
            loaded[key] = inflated
            report.inflated.append(key)
        else:
            shapes = f"{tuple(value.shape)} in the checkpoint, {tuple(own[key].shape)} in the model"
            mismatch(key, f"has shape {shapes}")
            report.dropped.append(key)
    for key in own:
        if key not in state:
            if not (key in NOT_BACKBONE or key.endswith("num_batches_tracked")):
                mismatch(key, f"(shape {tuple(own[key].shape)} in the model) is missing")
            report.missing.append(key)
    model.load_state_dict(loaded)
    return report
