"""gazeattn.precision: bf16 only where the device computes it natively, channels-last where measured to help."""

from __future__ import annotations

import copy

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


def test_a_cpu_without_native_bf16_keeps_fp32_with_fused_adam_and_nchw_narrow_batch_norm_for_the_agents(cpu):
    cpu(amx=False, avx512_bf16=False)
    assert precision_for("cpu") == "32-true" and precision_for("auto") == "32-true"
    fused = precision.cpu_fused_adam_available()
    assert choose("cpu", "agent") == Choice("32-true", False, fused, precision.NARROW_CHANNELS)
    assert choose("cpu", "gaze") == Choice("32-true", True)  # the gaze models channels-last on every CPU
    assert str(choose("cpu", "gaze")) == "32-true + channels-last"


@pytest.mark.parametrize(("amx", "avx512_bf16"), [(True, False), (False, True), (True, True)])
def test_amx_or_avx512_bf16_gives_the_agents_bf16_mixed_and_the_gaze_models_channels_last(cpu, amx, avx512_bf16):
    cpu(amx=amx, avx512_bf16=avx512_bf16)
    assert precision_for("cpu") == "bf16-mixed" and precision_for("cpu", "gaze") == "32-true"
    assert choose("cpu", "agent") == Choice("bf16-mixed", False) and choose("auto", "gaze") == Choice("32-true", True)
    assert str(choose("cpu", "gaze")) == "32-true + channels-last" and str(choose("cpu")) == "bf16-mixed"
    # the bf16 path is as it was; an fp32 fit asked for on such a CPU gets the fp32 kernels
    assert choose("cpu", "agent", "32-true").contiguous_batch_norm_below == precision.NARROW_CHANNELS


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


def _loader_batch(b: int = 8, seed: int = 0) -> dict[str, torch.Tensor]:
    """An agents' batch whose frames are channels-last, as the driving loaders deliver them."""
    g = torch.Generator().manual_seed(seed)
    frames = torch.rand(b, 88, 200, 3, generator=g).permute(0, 3, 1, 2)
    return {"image": frames, "speed": torch.rand(b, 1, generator=g), "command": torch.arange(b) % 5,
            "target": torch.rand(b, 4, generator=g)}


def _train(model: torch.nn.Module, optimizer: torch.optim.Optimizer, steps: int) -> list[float]:
    """`steps` Adam steps of the agents' loss on seeded loader batches (in the model's dtype): the losses."""
    from gazeattn.metrics.control import task_weighted_mse

    dtype, losses = next(model.parameters()).dtype, []
    for i in range(steps):
        torch.manual_seed(i)  # the same dropout masks in every run
        batch = {k: v.to(dtype) if v.is_floating_point() else v for k, v in _loader_batch(seed=i).items()}
        loss = task_weighted_mse(model(batch), batch["target"])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    return losses


def test_nchw_narrow_batch_norm_gives_the_same_loss_and_gradients():
    """The same loss, gradients and running statistics as the plain (channels-last) stack, up to float rounding:
    each fp32 path against the float64 one, the NCHW path at least as close as the plain one (with one thread
    the channels-last batch norm's sums are the less exact: 2e-3 off on the first conv's weight gradient)."""
    torch.manual_seed(0)
    plain = CIL(width=0.125)  # batch norm over 4, 4, 8, 8, 16, 16, 32, 32 channels
    exact = copy.deepcopy(plain).double()
    tuned = precision.contiguous_batch_norm(copy.deepcopy(plain), precision.NARROW_CHANNELS)
    precision.contiguous_batch_norm(tuned, precision.NARROW_CHANNELS)  # a second call adds nothing
    assert [len(m._forward_pre_hooks) for m in tuned.modules() if isinstance(m, torch.nn.BatchNorm2d)] == \
        [1, 1, 1, 1, 0, 0, 0, 0]
    batch = _loader_batch()
    with torch.no_grad():
        x = tuned.convs[0](batch["image"])
        assert x.is_contiguous(memory_format=torch.channels_last)  # the stack would run channels-last
        assert tuned.convs[1].eval()(x).is_contiguous()  # its batch norm runs NCHW
        tuned.convs[1].train()
    losses = []
    for model in (exact, plain, tuned):
        torch.manual_seed(1)  # the same dropout masks
        b = {k: v.to(next(model.parameters()).dtype) if v.is_floating_point() else v for k, v in batch.items()}
        loss = ((model(b) - b["target"]) ** 2).mean()
        loss.backward()
        losses.append(float(loss.detach()))
    assert losses[1] == pytest.approx(losses[0], rel=1e-5) and losses[2] == pytest.approx(losses[0], rel=1e-5)
    for name, e, p, q in zip(dict(exact.named_parameters()), exact.parameters(), plain.parameters(),
                             tuned.parameters(), strict=True):
        scale = max(float(e.grad.abs().max()), 1.0)  # conv biases before batch norm: true gradient 0, noise in fp32
        err_plain, err_tuned = (float((g.grad.double() - e.grad).abs().max()) for g in (p, q))
        assert err_tuned <= max(2 * err_plain, 1e-4 * scale), (name, err_plain, err_tuned)
    for e, p, q in zip(exact.buffers(), plain.buffers(), tuned.buffers(), strict=True):  # the running statistics
        torch.testing.assert_close(q.to(e.dtype), e, rtol=1e-4, atol=1e-5)
        torch.testing.assert_close(p.to(e.dtype), e, rtol=1e-4, atol=1e-5)


def test_the_fp32_cpu_choice_trains_like_the_plain_step():
    """Fused Adam and NCHW narrow batch norm (what a CPU without native bf16 gets) give the plain step's losses,
    weights and trained controls, up to float rounding: no further from the plain run than the plain run on two
    threads is from itself on one, and no further from a float64 run than the plain one."""
    if not precision.cpu_fused_adam_available():
        pytest.skip("this torch has no fused Adam on the CPU")
    torch.manual_seed(0)
    plain = CIL(width=0.125)
    exact, other_threads = copy.deepcopy(plain).double(), copy.deepcopy(plain)
    tuned = precision.contiguous_batch_norm(copy.deepcopy(plain), precision.NARROW_CHANNELS)
    steps, lr, threads = 4, 2e-4, torch.get_num_threads()
    expected = _train(plain, torch.optim.Adam(plain.parameters(), lr=lr), steps)
    got = _train(tuned, torch.optim.Adam(tuned.parameters(), lr=lr, fused=True), steps)
    _train(exact, torch.optim.Adam(exact.parameters(), lr=lr), steps)
    torch.set_num_threads(1 if threads > 1 else 2)
    try:
        _train(other_threads, torch.optim.Adam(other_threads.parameters(), lr=lr), steps)
    finally:
        torch.set_num_threads(threads)
    assert got == pytest.approx(expected, rel=1e-4)
    for (name, p), q in zip(plain.named_parameters(), tuned.parameters(), strict=True):
        # Adam scales a gradient's rounding noise to steps of up to lr where the gradient is ~0 (the conv biases
        # before batch norm, whose true gradient is 0; dead channels): no weight moves further apart than that
        torch.testing.assert_close(q, p, rtol=1e-4, atol=2 * steps * lr, msg=lambda m, name=name: f"{name}: {m}")
    held_out = _loader_batch(seed=99)
    with torch.no_grad():  # the trained agents' controls (eval: running statistics, no dropout)
        out = {name: model.eval()(held_out).double() for name, model in
               (("plain", plain), ("tuned", tuned), ("threads", other_threads))}
        out["exact"] = exact.eval()({k: v.double() if v.is_floating_point() else v for k, v in held_out.items()})
    apart = {f"{a} - {b}": float((out[a] - out[b]).abs().max())
             for a, b in (("tuned", "plain"), ("threads", "plain"), ("tuned", "exact"), ("plain", "exact"))}
    assert apart["tuned - plain"] <= max(2 * apart["threads - plain"], 1e-5), apart
    assert apart["tuned - exact"] <= max(2 * apart["plain - exact"], 1e-5), apart


@pytest.mark.parametrize("fit_precision", ["32-true", "bf16-mixed"])
def test_the_task_applies_the_choice_of_its_device_and_precision(fit_precision):
    from gazeattn.tasks.agent import AgentTask

    task = AgentTask(CIL(width=0.125))
    task.trainer = Trainer(accelerator="cpu", precision=fit_precision, logger=False, enable_progress_bar=False,
                           enable_model_summary=False, enable_checkpointing=False)
    task.setup("fit")
    optimizer = task.configure_optimizers()
    hooked = [bool(m._forward_pre_hooks) for m in task.model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    if fit_precision == "32-true":
        assert hooked == [True] * 4 + [False] * 4
        assert bool(optimizer.defaults.get("fused")) == precision.cpu_fused_adam_available()
    else:  # the bf16 path as it was
        assert not any(hooked) and not optimizer.defaults.get("fused")
