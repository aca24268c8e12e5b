"""Does gazeattn run on this machine's GPU, and how fast? Three checks on the accelerator torch.cuda finds:

(a) an agent training step at paper size: the CIL net at width 1, batch 120, 88x200 frames (forward, the
    task-weighted MSE, backward, Adam), in the precision gazeattn.precision chooses on the device (the agents:
    bf16-mixed where the GPU computes bf16 natively);
(b) a gaze-branch training step at paper size: DR(eye)VE's RGB branch, COARSE + REFINE + crop stream, on
    16-frame clips at 112 / 448 / 112, width 1, batch 16 (the KL loss on the full and the crop map), in its
    chosen precision (the gaze models: 32-true everywhere);
(c) a tiny `gazeattn fit` and `test` of the raw agent on the synthetic world (a few CIL files written by
    `gazeattn synth` into a temporary folder, a few steps), on the same device, the precision left to the CLI.

Each step prints ms per step (the median of the timed steps after warm-up, the device synchronised around each),
samples per second, the FLOPs of one step (forward and backward, counted by torch.utils.flop_counter, the
optimizer's few element-wise FLOPs aside) and what fraction of the device's dense bf16 peak (PEAKS) that is.
On a machine without a CUDA GPU it says so in one line and exits 0; `--cpu` runs the same checks on the CPU (a
smoke test), `--tiny` at demo sizes.

`python benchmarks/gpu_check.py [--cpu] [--tiny] [--steps N] [--no-fit]` (what `make gpu-check` runs).
"""

from __future__ import annotations

import argparse
import logging
import re
import statistics
import sys
import tempfile
import time
from contextlib import contextmanager, nullcontext, redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]

# Dense (no sparsity) bf16 tensor-core peaks in TFLOP/s from the vendors' datasheets, by a pattern of
# torch.cuda.get_device_name(); the first match wins, so the more specific names come first.
PEAKS: list[tuple[str, str, float]] = [
    (r"H100.*PCIe", "H100 PCIe", 756.0),
    (r"H100.*NVL", "H100 NVL", 835.0),
    (r"H100|GH200", "H100 SXM", 989.0),
    (r"H200", "H200", 989.0),
    (r"A100", "A100", 312.0),
    (r"L40S", "L40S", 362.0),
    (r"L40\b", "L40", 181.0),
    (r"\bL4\b", "L4", 121.0),
    (r"\bA10\b", "A10", 125.0),
]


@dataclass(frozen=True)
class Sizes:
    """The sizes of the two steps: the agent's width and batch, the gaze branch's clip, sizes, width and batch."""

    agent_width: float
    agent_batch: int
    frames: int
    coarse: int
    full: int
    crop: int
    gaze_width: float
    gaze_batch: int


PAPER = Sizes(1.0, 120, 16, 112, 448, 112, 1.0, 16)  # configs/agents/*.yaml + configs/data/driving.yaml; gaze
TINY = Sizes(0.125, 8, 4, 32, 64, 32, 0.125, 2)  # demo widths, a few samples: a smoke test on a CPU


def peak_tflops(name: str) -> tuple[str, float] | None:
    """(the table's name, dense bf16 TFLOP/s) of a device named `name`, None where the table does not know it."""
    for pattern, label, peak in PEAKS:
        if re.search(pattern, name):
            return label, peak
    return None


def describe(device: torch.device) -> tuple[str, tuple[str, float] | None]:
    """One line about the device (name, memory, CUDA) and its peak."""
    if device.type == "cpu":
        import platform

        return f"CPU ({platform.processor() or platform.machine()}), torch {torch.__version__}", None
    p = torch.cuda.get_device_properties(device)
    line = (f"{p.name} (cuda:{device.index or 0}, compute capability {p.major}.{p.minor}, "
            f"{p.total_memory / 2**30:.1f} GiB), torch {torch.__version__}, CUDA {torch.version.cuda}")
    return line, peak_tflops(p.name)


def agent_batch(s: Sizes, device: torch.device) -> dict[str, torch.Tensor]:
    """A random agents' batch on `device`: frames (B, 3, 88, 200) in [0, 1], speed (B, 1), command (B,), (B, 4)."""
    g = torch.Generator().manual_seed(0)
    b = s.agent_batch
    batch = {"image": torch.rand(b, 3, 88, 200, generator=g), "speed": torch.rand(b, 1, generator=g),
             "command": torch.arange(b) % 5, "target": torch.rand(b, 4, generator=g)}
    return {k: v.to(device) for k, v in batch.items()}


def _maps(b: int, size: int, g: torch.Generator) -> torch.Tensor:
    m = torch.rand(b, size, size, generator=g)
    return m / m.sum(dim=(1, 2), keepdim=True)


def gaze_batch(s: Sizes, device: torch.device) -> dict[str, torch.Tensor]:
    """A random RGB gaze batch on `device`: rgb_coarse and rgb_crop (B, 3, T, h, w), rgb_last (B, 3, Hf, Wf),
    targets summing to 1 (B, Hf, Wf) and (B, h, w)."""
    g = torch.Generator().manual_seed(0)
    b, t = s.gaze_batch, s.frames
    batch = {"rgb_coarse": torch.rand(b, 3, t, s.coarse, s.coarse, generator=g),
             "rgb_crop": torch.rand(b, 3, t, s.crop, s.crop, generator=g),
             "rgb_last": torch.rand(b, 3, s.full, s.full, generator=g),
             "target": _maps(b, s.full, g), "target_crop": _maps(b, s.crop, g)}
    return {k: v.to(device) for k, v in batch.items()}


def make_step(model: torch.nn.Module, loss_fn, batch: dict[str, torch.Tensor], kind: str, device: torch.device):
    """A training step closure (forward, loss, backward, Adam) of `model` ("agent" or "gaze") on `batch`, in the
    precision, memory format and kernels gazeattn.precision chooses for the device; the choice too."""
    from gazeattn.precision import choose, contiguous_batch_norm, to_channels_last

    choice = choose(device.type, kind)
    model.to(device)
    if choice.channels_last:
        to_channels_last(model)
    if choice.contiguous_batch_norm_below:
        contiguous_batch_norm(model, choice.contiguous_batch_norm_below)
    opt = torch.optim.Adam(model.parameters(), lr=2e-4, **({"fused": True} if choice.fused_adam else {}))
    bf16 = choice.precision == "bf16-mixed"

    def step() -> torch.Tensor:
        with torch.autocast(device.type, dtype=torch.bfloat16) if bf16 else nullcontext():
            loss = loss_fn(model, batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return loss.detach()

    return step, choice


def count_flops(model: torch.nn.Module, loss_fn, batch: dict[str, torch.Tensor], bf16: bool,
                device: torch.device) -> int:
    """FLOPs of one forward and backward of `model` on `batch` (torch.utils.flop_counter: matmuls and convs)."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter, torch.autocast(device.type, dtype=torch.bfloat16) if bf16 else nullcontext():
        loss_fn(model, batch).backward()
    model.zero_grad(set_to_none=True)
    return counter.get_total_flops()


def time_step(step, device: torch.device, steps: int, warm_up: int) -> float:
    """Median wall ms of `steps` steps after `warm_up` untimed ones (the device synchronised around each)."""
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    for _ in range(warm_up):
        step()
    sync()
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        loss = step()
        sync()
        times.append(1e3 * (time.perf_counter() - t))
    if not torch.isfinite(loss):
        raise RuntimeError(f"the step's loss is {float(loss)}")
    return statistics.median(times)


def agent_loss(model, batch):
    """The AgentTask loss: task-weighted MSE of the (B, 4) controls."""
    from gazeattn.metrics.control import task_weighted_mse

    return task_weighted_mse(model(batch), batch["target"])


def gaze_loss(model, batch):
    """The DR(eye)VE loss: KL divergence of the full and of the crop map, on the dtype the model outputs."""
    from gazeattn.metrics.functional import kld

    out = model(batch)
    return kld(out["full"], batch["target"]).mean() + kld(out["crop"], batch["target_crop"]).mean()


def report_step(label: str, samples: int, ms: float, flops: int, peak: tuple[str, float] | None) -> str:
    """One line: ms per step, samples/s, GFLOP per step and the fraction of the dense bf16 peak."""
    achieved = flops / (ms / 1e3) / 1e12
    roof = f"{100 * achieved / peak[1]:.1f}% of the {peak[0]}'s {peak[1]:g} TFLOP/s dense bf16 peak" if peak \
        else "unknown peak"
    return (f"{label}: {ms:.1f} ms/step, {samples / (ms / 1e3):.0f} samples/s, {flops / 1e9:.1f} GFLOP/step, "
            f"{achieved:.3g} TFLOP/s = {roof}")


def check_agent(s: Sizes, device: torch.device, steps: int, warm_up: int, peak) -> str:
    """(a): the CIL agent's step."""
    from gazeattn.models.cil import CIL

    torch.manual_seed(0)
    model, batch = CIL(s.agent_width), agent_batch(s, device)
    step, choice = make_step(model, agent_loss, batch, "agent", device)
    flops = count_flops(model, agent_loss, batch, choice.precision == "bf16-mixed", device)
    ms = time_step(step, device, steps, warm_up)
    return report_step(f"(a) agent step, CIL width {s.agent_width:g}, batch {s.agent_batch}, 88x200, {choice}",
                       s.agent_batch, ms, flops, peak)


def check_gaze(s: Sizes, device: torch.device, steps: int, warm_up: int, peak) -> str:
    """(b): the DR(eye)VE RGB branch's step."""
    from gazeattn.models.dreyeve import SaliencyBranch

    torch.manual_seed(0)
    model = SaliencyBranch("rgb", s.frames, s.coarse, s.full, s.crop, s.gaze_width)
    batch = gaze_batch(s, device)
    step, choice = make_step(model, gaze_loss, batch, "gaze", device)
    flops = count_flops(model, gaze_loss, batch, choice.precision == "bf16-mixed", device)
    ms = time_step(step, device, steps, warm_up)
    return report_step(f"(b) gaze step, DR(eye)VE RGB branch (COARSE + REFINE + crop), {s.frames} frames "
                       f"{s.coarse}/{s.full}/{s.crop}, width {s.gaze_width:g}, batch {s.gaze_batch}, {choice}",
                       s.gaze_batch, ms, flops, peak)


@contextmanager
def _quiet_lightning():
    """Lightning's info lines (seed, devices, tips) off while the block runs: the checks' lines stand alone."""
    loggers = [logging.getLogger(name) for name in ("lightning.pytorch", "lightning.fabric")]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


def check_fit(device: torch.device, steps: int = 3) -> str:
    """(c): `gazeattn synth` (2 CIL files of 16 frames), then `gazeattn fit` of the raw agent for a few steps and
    `gazeattn test` of its checkpoint, on `device`, in a temporary folder."""
    from gazeattn.cli import main
    from gazeattn.runs import checkpoint_of

    accelerator = "cpu" if device.type == "cpu" else "gpu"
    with tempfile.TemporaryDirectory(prefix="gpu_check_") as tmp:
        data, runs = Path(tmp, "data"), Path(tmp, "runs")
        synth = ["synth", "--config", str(ROOT / "configs/demo/synth.yaml"), "--out", str(data), "--workers", "1",
                 "--recordings", "null", "--cil.frames_per_file", "16", "--cil.chunk_files", "1",
                 "--cil.train", "[{town: Town01, files: 1}, {town: Town01, files: 1}]",  # the second: validation
                 "--cil.val", "[{town: Town01, files: 1}]"]
        configs = [arg for c in ("trainer/agent", "data/driving", "agents/raw", "demo/agents")
                   for arg in ("--config", str(ROOT / "configs" / f"{c}.yaml"))]
        common = [*configs, "--data.init_args.root", str(data / "corl2017"), "--data.init_args.batch_size", "8",
                  "--data.init_args.num_workers", "0", "--data.init_args.val_files", "1",
                  "--trainer.enable_progress_bar", "false",
                  "--trainer.enable_model_summary", "false", "--trainer.accelerator", accelerator,
                  "--trainer.devices", "1", "--trainer.logger.init_args.save_dir", str(runs),
                  "--trainer.logger.init_args.name", "gpu_check", "--trainer.logger.init_args.version", "raw"]
        run, log = runs / "gpu_check" / "raw", Path(tmp, "output.log")
        times = {}
        for name, argv in (("synth", synth),
                           ("fit", ["fit", *common, "--trainer.max_steps", str(steps),
                                    "--trainer.val_check_interval", str(steps)]),
                           ("test", None)):
            argv = argv or ["test", *common, "--ckpt_path", str(checkpoint_of(run))]
            start = time.perf_counter()
            with open(log, "a") as out, redirect_stdout(out), redirect_stderr(out), _quiet_lightning():
                code = main(argv)
            times[name] = time.perf_counter() - start
            if code:
                raise RuntimeError(f"gazeattn {name} exited with {code}; its output:\n{log.read_text()[-4000:]}")
        precision = re.search(r"^\s*precision:\s*(\S+)", (run / "config.yaml").read_text(), re.M)
    return (f"(c) gazeattn synth + fit ({steps} steps, raw agent, demo width) + test on {accelerator}, precision "
            f"{precision.group(1) if precision else 'unknown'}: synth {times['synth']:.1f} s, fit {times['fit']:.1f} s, "
            f"test {times['test']:.1f} s, all ended well")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cpu", action="store_true", help="run the checks on the CPU (a smoke test)")
    parser.add_argument("--tiny", action="store_true", help="demo sizes instead of the paper's")
    parser.add_argument("--steps", type=int, default=10, help="timed steps per check")
    parser.add_argument("--warm-up", type=int, default=3, help="untimed steps first (cuDNN picks its kernels)")
    parser.add_argument("--no-fit", action="store_true", help="skip (c), the tiny fit and test")
    args = parser.parse_args(argv)
    if not args.cpu and not torch.cuda.is_available():
        print(f"gpu-check: no CUDA GPU here (torch {torch.__version__}, CUDA build "
              f"{torch.version.cuda or 'none'}): nothing checked; --cpu runs the same checks on the CPU")
        return 0
    device = torch.device("cpu") if args.cpu else torch.device("cuda", torch.cuda.current_device())
    sizes = TINY if args.tiny else PAPER
    line, peak = describe(device)
    print(f"device: {line}; dense bf16 peak: {f'{peak[1]:g} TFLOP/s ({peak[0]})' if peak else 'unknown peak'}",
          flush=True)
    from gazeattn.precision import precision_for

    print(f"gazeattn.precision chooses here: agents {precision_for(device.type, 'agent')}, gaze models "
          f"{precision_for(device.type, 'gaze')}", flush=True)
    for check in (check_agent, check_gaze):
        try:
            print(check(sizes, device, args.steps, args.warm_up, peak), flush=True)
        except torch.cuda.OutOfMemoryError as err:
            print(f"{check.__doc__.split(':')[0]} {check.__name__}: out of GPU memory at these sizes ({str(err).splitlines()[0]})",
                  flush=True)
            torch.cuda.empty_cache()
    if not args.no_fit:
        print(check_fit(device), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
