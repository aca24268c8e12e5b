"""CIL and dual-branch agents: sizes of the reference, command branching, init, dropout, dual inputs."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from gazeattn.models.cil import CIL, ConvStack, DualBranchCIL


def _batch(b: int = 6, seed: int = 0, command=None) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "image": torch.rand(b, 3, 88, 200, generator=g),
        "image_masked": torch.rand(b, 3, 88, 200, generator=g),
        "speed": torch.rand(b, 1, generator=g),
        "command": torch.arange(b) % 5 if command is None else command,
    }


def test_reference_sizes():
    convs = ConvStack(1.0)
    assert convs.out_features == 8192  # 256 channels x 2 x 16 after 8 unpadded convs on 88x200
    channels = [m.out_channels for m in convs if isinstance(m, nn.Conv2d)]
    kernels = [m.kernel_size[0] for m in convs if isinstance(m, nn.Conv2d)]
    strides = [m.stride[0] for m in convs if isinstance(m, nn.Conv2d)]
    assert channels == [32, 32, 64, 64, 128, 128, 256, 256]
    assert kernels == [5, 3, 3, 3, 3, 3, 3, 3] and strides == [2, 1, 2, 1, 2, 1, 1, 1]
    model = CIL(1.0)
    widths = [m.out_features for m in model.modules() if isinstance(m, nn.Linear)]
    # image FC 512, 512; speed 128, 128; joint 512; 5 heads of 256, 256, 4
    assert widths == [512, 512, 128, 128, 512] + [256, 256, 4] * 5
    assert [m.out_channels for m in ConvStack(0.125) if isinstance(m, nn.Conv2d)] == [4, 4, 8, 8, 16, 16, 32, 32]


@pytest.mark.parametrize("cls", [CIL, DualBranchCIL])
def test_paper_width_trains_a_step_on_one_frame(cls):
    """The paper's widths (the pipeline tests run 1/8): one frame forward and back, every weight gets gradient."""
    torch.manual_seed(0)
    model = cls(1.0)
    out = model(_batch(2))
    assert out.shape == (2, 4) and torch.isfinite(out).all()
    out.sum().backward()
    convs = [m for m in model.modules() if isinstance(m, nn.Conv2d)]
    assert len(convs) == 8 * (2 if cls is DualBranchCIL else 1)
    assert all(m.weight.grad.abs().sum() > 0 for m in convs)


def test_command_chooses_the_head():
    model = CIL(0.125).eval()
    for k, head in enumerate(model.control.heads):
        last = head[-1]
        nn.init.zeros_(last.weight)
        nn.init.constant_(last.bias, float(k))
    out = model(_batch(10))
    expected = (torch.arange(10) % 5).float()[:, None].expand(10, 4)
    torch.testing.assert_close(out, expected)


def test_only_the_commanded_head_gets_gradient():
    model = CIL(0.125)
    model(_batch(4, command=torch.full((4,), 2))).sum().backward()
    grads = [head[-1].weight.grad.abs().sum().item() for head in model.control.heads]
    assert grads[2] > 0 and grads[0] == grads[1] == grads[3] == grads[4] == 0


def test_xavier_init_and_bias():
    model = CIL(0.25)
    for m in model.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            fan_in = m.weight[0].numel()
            fan_out = m.weight.shape[0] * m.weight[0, 0].numel()
            bound = math.sqrt(6.0 / (fan_in + fan_out))
            assert m.weight.abs().max() <= bound + 1e-6
            assert torch.all(m.bias == 0.1)


def test_dropout_rates_of_the_reference():
    model = CIL(0.125)
    rates = [m.p for m in model.modules() if isinstance(m, nn.Dropout) and m.p > 0]
    assert rates == [0.3, 0.3, 0.5, 0.5, 0.5] + [0.5] * 5  # image FCs, speed FCs, joint, each head's first FC
    model.eval()
    b = _batch(3)
    torch.testing.assert_close(model(b), model(b))
    model.train()
    assert not torch.equal(model(b), model(b))


@pytest.mark.parametrize("cls", [CIL, DualBranchCIL])
def test_dropout_multiplier_scales_every_rate(cls):
    rates = [m.p for m in cls(0.125, dropout=0.5).modules() if isinstance(m, nn.Dropout) and m.p > 0]
    assert rates == [0.15, 0.15, 0.25, 0.25, 0.25] + [0.25] * 5
    model = cls(0.125, dropout=0.0).train()  # no dropout: training-mode passes repeat (batch norm uses the batch)
    assert not any(m.p > 0 for m in model.modules() if isinstance(m, nn.Dropout))
    b = _batch(3)
    torch.testing.assert_close(model(b), model(b))
    with pytest.raises(ValueError, match="dropout"):
        cls(0.125, dropout=1.5)


def test_dual_branch_uses_both_images_with_separate_weights():
    model = DualBranchCIL(0.125).eval()
    assert model.image_fc[0][0].in_features == 2 * 1024
    b = _batch(4)
    out = model(b)
    assert out.shape == (4, 4) and torch.isfinite(out).all()
    assert not torch.allclose(model({**b, "image_masked": torch.zeros_like(b["image_masked"])}), out)
    assert model.convs_raw[0].weight.data_ptr() != model.convs_masked[0].weight.data_ptr()
    assert not torch.equal(model.convs_raw[0].weight, model.convs_masked[0].weight)


@pytest.mark.parametrize("cls", [CIL, DualBranchCIL])
def test_overfits_a_batch(cls):
    torch.manual_seed(0)
    model = cls(0.125)
    b = _batch(8)
    target = torch.rand(8, 4)
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    losses = []
    for _ in range(30):
        loss = (model(b) - target).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]


def test_bad_width():
    with pytest.raises(ValueError, match="width"):
        CIL(0)
