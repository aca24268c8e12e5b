"""Batch-invariant inference: each sample's output bit for bit the same, whatever batch it is computed in.

Batched driving runs the agents and the gaze model once per step on the frames of N episodes, and each episode
must drive as it drives alone, so a row of a batch must be what a batch of one gives. With torch's default CPU
kernels it is not (fp32, measured on a 2-core AMD EPYC, torch 2.13, MKL 2024.2, oneDNN 3.12; every row of CIL
and IntentionBranched batches of 2-8 differed from batch 1, by up to 2e-7 for CIL):

- convolutions: torch picks the kernel by batch size. A batch of one with a kernel of at most 3x3 and fewer
  than 20,480 input values runs torch's own im2col + MKL GEMM ("slow_conv"), any larger batch oneDNN. The two
  round differently, and slow_conv on a batch differs from slow_conv alone too: it runs one GEMM per image at
  that image's offset in the batch, and MKL's result depends on the alignment of its buffers (rows at odd
  offsets differed; with MKL's reproducibility mode, MKL_CBWR=AVX2, they did not).
- linear layers: MKL's GEMM of M rows rounds each row differently from its GEMM of one row (224 of 252
  shapes tried differed).

`batch_invariant(model)` gives every convolution of `model` one kernel at every batch size, oneDNN's
(`aten.mkldnn_convolution`, the kernel torch itself runs on any batch larger than one, in the memory format it
would pick), and computes every linear layer row by row, each row a fresh (1, K) input as a batch of one has.
oneDNN chooses its implementation by the layer's shape and format, not the batch (ONEDNN_VERBOSE showed the same
jit:avx2 / brg_conv_fwd:avx2 kernel for batch 1 and 8 on every layer of both nets), and computes each image on
its own. Checked bit for bit: CIL and DualBranchCIL (width 1/16, 1/8, 1/2) and IntentionBranched (demo, test
and 1/4 sizes) with batches of 2-13 against batch 1, 1 and 2 threads; and the same outputs as torch's default
kernels for a gaze batch of 16 (so `gazeattn predict` changes only where a command's frames form a batch of
one). tests/test_drive_batch.py repeats the check on the drive's nets. Under bf16 autocast (agents on CPUs with
native bf16) torch already runs every convolution in oneDNN, so they keep torch's path and autocast; that path
is not measured here (no such CPU).

Every other layer these nets use (batch norm in eval, ReLU, softplus, pooling, interpolation, concatenation,
command branching) computes each sample on its own; the tests above cover them. The cost: a batch of one runs
oneDNN, whose weight reorder per call makes the demo CIL 1.2-1.4x slower alone (measured
here); the demo gaze model alone costs about what it did (within 10%).
"""

from __future__ import annotations

import types

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["batch_invariant"]

_MARK = "_batch_invariant"


def _memory_format(x: Tensor, weight: Tensor) -> torch.memory_format:
    """Channels-last where the input or the weight is (torch's rule for oneDNN convolutions), else contiguous."""
    cl = torch.channels_last if x.ndim == 4 else torch.channels_last_3d

    def like(t: Tensor) -> bool:
        return t.is_contiguous(memory_format=cl) and not t.is_contiguous()

    return cl if like(x) or like(weight) else torch.contiguous_format


def _conv_forward(self: nn.Conv2d | nn.Conv3d, input: Tensor, weight: Tensor, bias: Tensor | None) -> Tensor:
    """The layer's convolution in oneDNN at every batch size (bf16 autocast: torch's own path, oneDNN already)."""
    if torch.is_autocast_enabled("cpu") or input.dtype != torch.float32 or input.device.type != "cpu":
        return type(self)._conv_forward(self, input, weight, bias)
    padding = list(self.padding)
    if self.padding_mode != "zeros":
        input = F.pad(input, self._reversed_padding_repeated_twice, mode=self.padding_mode)
        padding = [0] * len(padding)
    fmt = _memory_format(input, weight)
    return torch.ops.aten.mkldnn_convolution(input.contiguous(memory_format=fmt), weight.contiguous(memory_format=fmt),
                                             bias, padding, list(self.stride), list(self.dilation), self.groups)


def _linear_forward(self: nn.Linear, input: Tensor) -> Tensor:
    """(B, ..., K) -> (B, ..., N), each row of the batch computed as a batch of one."""
    if input.ndim < 2 or input.shape[0] == 1:
        return F.linear(input, self.weight, self.bias)
    return torch.cat([F.linear(row.clone(), self.weight, self.bias) for row in input.split(1)])


def batch_invariant(model: nn.Module) -> nn.Module:
    """Have every Conv2d / Conv3d and Linear of `model` compute each sample as a batch of one would (in place,
    once per layer, copies included; see the module docstring). ValueError for a layer it cannot do so
    (string padding, transposed convolutions)."""
    for m in model.modules():
        if getattr(m, _MARK, False):
            continue
        if isinstance(m, (nn.Conv2d, nn.Conv3d)):
            if isinstance(m.padding, str):
                raise ValueError(f"batch_invariant: {m} has padding={m.padding!r}; give the padding as numbers")
            m._conv_forward = types.MethodType(_conv_forward, m)
        elif isinstance(m, nn.Linear):
            m.forward = types.MethodType(_linear_forward, m)
        elif isinstance(m, nn.modules.conv._ConvNd):
            raise ValueError(f"batch_invariant: {type(m).__name__} is not supported")
        else:
            continue
        setattr(m, _MARK, True)
    return model
