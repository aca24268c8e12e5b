"""gazeattn.precision: bf16 only where the device computes it natively, channels-last where measured to help."""

from __future__ import annotations

import pytest
import torch
from lightning.pytorch import Trainer

from gazeattn import precision
from gazeattn.models.cil import CIL
from gazeattn.precision import Choice, choose, precision_for, to_channels_last


@pytest.fixture
def cpu(monkeypatch):
    """Set the CPU's capabilities: cpu(amx=..., avx512_bf16=...)."""

    def set_cpu(amx: bool = False, avx512_bf16: bool = False, mkldnn: bool = True) -> None:
        monkeypatch.setattr(precision, "cpu_has_amx_bf16", lambda: amx)
        monkeypatch.setattr(precision, "cpu_has_avx512_bf16", lambda: avx512_bf16)
        monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: mkldnn)
        monkeypatch.setattr(torch.cuda, "is_available", lambda: False)

    return set_cpu


@pytest.fixture
def gpu(monkeypatch):
    """Set a CUDA device that computes bf16 natively or not (emulated bf16 only where `emulated`)."""

    def set_gpu(native: bool, emulated: bool = True) -> None:
        monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
        monkeypatch.setattr(torch.cuda, "is_bf16_supported",
                            lambda including_emulation=True: native or (emulated and including_emulation))

    return set_gpu


def test_a_cpu_without_native_bf16_keeps_fp32(cpu):
    cpu(amx=False, avx512_bf16=False)
    assert precision_for("cpu") == "32-true" and precision_for("auto") == "32-true"
    assert choose("cpu", "agent") == Choice("32-true", False) and choose("cpu", "gaze") == Choice("32-true", False)


@pytest.mark.parametrize(("amx", "avx512_bf16"), [(True, False), (False, True), (True, True)])
def test_amx_or_avx512_bf16_gives_the_agents_bf16_mixed_and_the_gaze_models_channels_last(cpu, amx, avx512_bf16):
    cpu(amx=amx, avx512_bf16=avx512_bf16)
    assert precision_for("cpu") == "bf16-mixed" and precision_for("cpu", "gaze") == "32-true"
    assert choose("cpu", "agent") == Choice("bf16-mixed", False) and choose("auto", "gaze") == Choice("32-true", True)
    assert str(choose("cpu", "gaze")) == "32-true + channels-last" and str(choose("cpu")) == "bf16-mixed"


def test_no_bf16_without_onednn(cpu):
    cpu(amx=True, avx512_bf16=True, mkldnn=False)
    assert precision_for("cpu") == "32-true"


def test_the_detectors_read_cpuinfo_flags_then_the_torch_helpers_then_say_no(monkeypatch):
    flags = {"amx_bf16": False, "avx512_bf16": True}
    monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: flags, raising=False)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: True, raising=False)
    assert not precision.cpu_has_amx_bf16() and precision.cpu_has_avx512_bf16()  # the flags decide
    monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: {})
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False, raising=False)
    assert precision.cpu_has_amx_bf16() and not precision.cpu_has_avx512_bf16()  # the helpers decide
    for name in ("get_capabilities", "_is_amx_tile_supported", "_is_avx512_bf16_supported"):
        monkeypatch.delattr(torch.cpu, name)  # an older torch
    assert not precision.cpu_has_amx_bf16() and not precision.cpu_has_avx512_bf16()


def test_cuda_bf16_only_when_native_never_emulated(gpu):
    gpu(native=True)
    assert precision_for("gpu") == "bf16-mixed" and precision_for("cuda") == "bf16-mixed"
    assert precision_for("auto") == "bf16-mixed" and choose("auto", "gaze") == Choice("32-true", False)
    gpu(native=False, emulated=True)  # e.g. a V100: torch reports emulated bf16, which runs slower
    assert precision_for("cuda") == "32-true"


def test_a_torch_without_the_emulation_flag_is_asked_plainly(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "is_bf16_supported", lambda: True)
    assert precision_for("cuda") == "bf16-mixed"


def test_other_accelerators_keep_fp32_and_unknown_models_are_refused(cpu):
    cpu(amx=True)
    assert precision_for("mps") == "32-true" and precision_for("tpu") == "32-true"
    assert precision.device_type("gpu") == "gpu"  # asked for a GPU, none here: Lightning will say so
    with pytest.raises(ValueError, match="'agent' or 'gaze'"):
        choose("cpu", "policy")


@pytest.mark.parametrize("amx", [False, True])
def test_lightning_takes_the_choice(cpu, amx):
    cpu(amx=amx)
    trainer = Trainer(accelerator="cpu", precision=precision_for("cpu"), logger=False,
                      enable_progress_bar=False, enable_model_summary=False, enable_checkpointing=False)
    assert trainer.precision == ("bf16-mixed" if amx else "32-true")


def test_channels_last_agent_gives_the_same_controls_with_channels_last_activations():
    torch.manual_seed(0)
    model = CIL(width=0.125).eval()
    batch = {"image": torch.rand(3, 3, 88, 200), "speed": torch.tensor([[0.1], [0.2], [0.3]]),
             "command": torch.tensor([0, 1, 4])}
    with torch.no_grad():
        expected = model(batch)
        to_channels_last(model)
        conv = model.convs[0]
        assert conv.weight.is_contiguous(memory_format=torch.channels_last)
        x = batch["image"]  # NCHW, as the loaders give it
        for layer in list(model.convs)[:3]:  # conv, batch norm, ReLU
            x = layer(x)
        assert x.is_contiguous(memory_format=torch.channels_last)
        torch.testing.assert_close(model(batch), expected, atol=1e-5, rtol=1e-4)


def test_channels_last_3d_for_the_gaze_convs():
    net = torch.nn.Sequential(torch.nn.Conv3d(3, 4, 3), torch.nn.Conv2d(4, 4, 3))
    to_channels_last(net)
    assert net[0].weight.is_contiguous(memory_format=torch.channels_last_3d)
    assert net[1].weight.is_contiguous(memory_format=torch.channels_last)


@pytest.mark.parametrize(("native", "flag", "expected"), [(True, [], "bf16-mixed"), (False, [], "32-true"),
                                                          (True, ["--trainer.precision", "32-true"], "32-true")])
def test_the_cli_gives_an_unset_precision_the_machines_choice(tmp_path, monkeypatch, native, flag, expected):
    """`gazeattn fit` of an agent without --trainer.precision trains in bf16 where the CPU computes it natively,
    in fp32 elsewhere; an explicit precision is kept."""
    from config_helpers import fit_configs
    from driving_helpers import write_cil_root

    from gazeattn.cli import lightning_main

    monkeypatch.setattr(precision, "cpu_bf16_native", lambda: native)
    root = write_cil_root(tmp_path / "cil", train_files=1, val_files=1, rows=8)
    args = [*fit_configs("agents/raw/seed1"), "--data.init_args.root", str(root), "--trainer.logger", "false", *flag]
    cli = lightning_main(args, run=False)
    assert cli.trainer.precision == expected


def test_the_cli_keeps_the_gaze_models_in_fp32(tmp_path, monkeypatch):
    """A gaze fit gets 32-true on a CPU with native bf16 too (see gazeattn.precision.precision_for)."""
    from config_helpers import fit_configs
    from reliability_helpers import gaze_cache

    from gazeattn.cli import lightning_main

    monkeypatch.setattr(precision, "cpu_bf16_native", lambda: True)
    cache = gaze_cache(tmp_path)
    cli = lightning_main([*fit_configs("gaze/rgb_branch"), "--data.init_args.cache", str(cache),
                          "--trainer.logger", "false"], run=False)
    assert cli.trainer.precision == "32-true"
