"""Multiply-accumulates of one forward pass, counted layer by layer with forward hooks.

Counted: convolutions (output elements x input channels per group x kernel volume), linear
layers (output elements x input features) and, per attention layer, the two matmuls
Q K^T and A V (2 x B x N^2 x C for N tokens of C channels). Not counted: biases, norms,
activations, softmax, residual additions and pooling. This is the convention of the published
UniFormer figures (S: 42.8 G at 8x320^2).
"""

from __future__ import annotations

import torch
import torch.nn as nn

from .uniformer import Attention


def _conv_macs(m: nn.modules.conv._ConvNd, out: torch.Tensor) -> int:
    kernel = 1
    for k in m.kernel_size:
        kernel *= k
    return out.numel() * (m.in_channels // m.groups) * kernel


def _attention_macs(x: torch.Tensor) -> int:
    B, N, C = x.shape  # batch, tokens, channels (all heads)
    return 2 * B * N * N * C  # Q K^T and A V


def count_macs(model: nn.Module, input_shape: tuple[int, ...]) -> int:
    """MACs of ``model`` on one input of ``input_shape``, e.g. (1, 3, 8, 320, 320).

    The input is made on the device of the model's parameters; a model built on the meta
    device is counted without computing anything. The model is run in eval mode, without
    gradients, and its training flag is restored afterwards.
    """
    total = 0

    def hook(m: nn.Module, inputs: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        nonlocal total
        if isinstance(m, nn.modules.conv._ConvNd):
            total += _conv_macs(m, out)
        elif isinstance(m, nn.Linear):
            total += out.numel() * m.in_features
        elif isinstance(m, Attention):
            total += _attention_macs(inputs[0])

    kinds = (nn.modules.conv._ConvNd, nn.Linear, Attention)
    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, kinds)]
    param = next(model.parameters(), None)
    device = param.device if param is not None else torch.device("cpu")
    was_training = model.training
    try:
        model.eval()
        with torch.inference_mode():
            model(torch.zeros(input_shape, device=device))
    finally:
        for h in handles:
            h.remove()
        model.train(was_training)
    return total
