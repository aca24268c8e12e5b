"""Training steps of the agents (CIL, dual-branch) and of a DR(eye)VE gaze branch: fp32 against channels-last,
bf16 autocast and both, and against the setting `gazeattn.precision` chooses for this CPU, in one run.

A step is forward, loss, backward and Adam on one fixed batch (no loader). Cases: agents at demo width 0.125,
batch 64, one thread, and at paper width 1.0, batch 120, two threads; the RGB saliency branch at demo size
(4 frames, 32 / 64 / 32 px, width 0.125), batch 8, one thread. Times are wall-clock ms per step, the least
and the median of a few steps after warm-up (other processes share this machine's cores: the least is
the fairest figure, the spread says how noisy the run was), and the least CPU time of the process summed
over its threads (less sensitive to other processes; OpenMP threads spinning at a barrier count in it).
Also: batch norm alone at demo-width channel counts in both memory formats, and the loss after some steps
of fp32 and of bf16 from the same weights on the same learnable batches, beside fp32 from another seed
(does bf16 change the result more than a seed does?).

`python benchmarks/bench_agent_step.py [--steps N] [--quick]` (--quick: demo sizes only).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from driving_helpers import image_for  # noqa: E402
from saliency_helpers import DEMO, make_batch  # noqa: E402

from gazeattn.metrics.control import task_weighted_mse  # noqa: E402
from gazeattn.metrics.functional import kld  # noqa: E402
from gazeattn.models.cil import CIL, DualBranchCIL  # noqa: E402
from gazeattn.models.dreyeve import SaliencyBranch  # noqa: E402
from gazeattn.precision import choose, to_channels_last  # noqa: E402

MODES = {  # name: (bf16 autocast, channels-last)
    "fp32": (False, False),
    "channels-last": (False, True),
    "bf16": (True, False),
    "bf16+channels-last": (True, True),
}
IMAGE_KEYS = ("image", "image_masked", "rgb_coarse", "rgb_crop", "rgb_last")


def driving_batch(b: int, dual: bool, seed: int = 0) -> dict[str, Tensor]:
    """A learnable agents' batch: frames (B, 3, 88, 200) whose bright bar sits where the steer says, (B, 4) targets."""
    rng = np.random.default_rng(seed)
    steer = rng.uniform(-1, 1, b).astype(np.float32)
    image = torch.from_numpy(image_for(steer, rng)).permute(0, 3, 1, 2).float().div(255)
    speed = torch.from_numpy(rng.uniform(0, 0.5, (b, 1)).astype(np.float32))
    target = torch.stack([torch.from_numpy(steer), speed[:, 0] * 1.5, torch.zeros(b), speed[:, 0]], dim=1)
    batch = {"image": image, "speed": speed, "command": torch.arange(b) % 5, "target": target}
    if dual:
        batch["image_masked"] = image * 0.5
    return batch


def _memory_format(x: Tensor) -> torch.memory_format:
    return torch.channels_last if x.ndim == 4 else torch.channels_last_3d


def to_format(batch: dict[str, Tensor], channels_last: bool) -> dict[str, Tensor]:
    """The batch with its image tensors (4-D or 5-D) in channels-last order when asked (part of the timed step)."""
    if not channels_last:
        return batch
    return {k: v.contiguous(memory_format=_memory_format(v)) if k in IMAGE_KEYS else v for k, v in batch.items()}


def agent_loss(model: nn.Module, batch: dict[str, Tensor]) -> Tensor:
    """Task-weighted MSE of the agent's (B, 4) controls, the AgentTask loss."""
    return task_weighted_mse(model(batch), batch["target"])


def gaze_loss(model: nn.Module, batch: dict[str, Tensor]) -> Tensor:
    """DR(eye)VE KL loss on the full and the crop map, computed on the dtype the model outputs (as under Lightning)."""
    out = model(batch)
    return kld(out["full"], batch["target"]).mean() + kld(out["crop"], batch["target_crop"]).mean()


def make_step(model: nn.Module, loss_fn, batches: list[dict[str, Tensor]], mode: str,
              seed: int = 0) -> Callable[[int], float]:
    """A training step closure (step i -> loss) of `model` in `mode` on batches[i % len]; dropout seeded by (seed, i)."""
    bf16, channels_last = MODES[mode]
    if channels_last:
        to_channels_last(model)
    opt = torch.optim.Adam(model.parameters(), lr=2e-4)

    def step(i: int) -> float:
        torch.manual_seed(1000 * seed + i)
        with torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else nullcontext():
            loss = loss_fn(model, to_format(batches[i % len(batches)], channels_last))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return float(loss.detach())

    return step


def time_steps(step: Callable[[int], float], steps: int, warm_up: int = 2) -> tuple[float, float, float]:
    """(least wall, median wall, least CPU) ms per step over `steps` steps after `warm_up` untimed ones."""
    for i in range(warm_up):
        step(i)
    wall, cpu = [], []
    for i in range(steps):
        t, c = time.perf_counter(), time.process_time()
        step(warm_up + i)
        wall.append(1e3 * (time.perf_counter() - t))
        cpu.append(1e3 * (time.process_time() - c))
    return min(wall), statistics.median(wall), min(cpu)


def build(name: str, width: float, seed: int = 0) -> nn.Module:
    """A freshly initialised model, the same weights for every mode (seeded)."""
    torch.manual_seed(seed)
    if name == "SaliencyBranch":
        return SaliencyBranch("rgb", **{**DEMO, "width": width}, prior=True)
    return {"CIL": CIL, "DualBranchCIL": DualBranchCIL}[name](width)


def bench_case(name: str, width: float, batch_size: int, threads: int, steps: int, chosen: str) -> None:
    """Print the step times of every mode of one case and each one's ratio to fp32, the chosen one marked."""
    torch.set_num_threads(threads)
    gaze = name == "SaliencyBranch"
    batch = make_batch(batch_size, **{k: v for k, v in DEMO.items() if k != "width"}) if gaze else \
        driving_batch(batch_size, name == "DualBranchCIL")
    loss_fn = gaze_loss if gaze else agent_loss
    results = {mode: time_steps(make_step(build(name, width), loss_fn, [batch], mode), steps) for mode in MODES}
    base, base_cpu = results["fp32"][0], results["fp32"][2]
    print(f"{name} width {width:g}, batch {batch_size}, {threads} thread(s): wall ms per step (least, median), "
          "least CPU ms of all threads; fp32 / this in wall and CPU time")
    for mode, (least, median, cpu) in results.items():
        mark = "  <- chosen" if mode == chosen else ""
        print(f"  {mode:19s} {least:8.1f} ({median:8.1f})  cpu {cpu:8.1f}   {base / least:5.2f}x  cpu "
              f"{base_cpu / cpu:5.2f}x{mark}")


def bench_batch_norm(steps: int) -> None:
    """Batch norm alone (forward + backward) on demo-width conv outputs (64, C, 42, 98), both memory formats."""
    torch.set_num_threads(1)
    for channels, shape in ((4, (64, 4, 42, 98)), (32, (64, 32, 42, 98))):
        x, grad = torch.randn(*shape), torch.randn(*shape)
        out = {}
        for fmt in (torch.contiguous_format, torch.channels_last):
            bn = nn.BatchNorm2d(channels)
            xf, gf = x.contiguous(memory_format=fmt).requires_grad_(), grad.contiguous(memory_format=fmt)

            def step(i: int, bn=bn, xf=xf, gf=gf) -> float:
                bn(xf).backward(gf)
                return 0.0

            out[fmt] = time_steps(step, steps)[0]
        print(f"batch norm alone {shape}: NCHW {out[torch.contiguous_format]:6.2f} ms, channels-last "
              f"{out[torch.channels_last]:6.2f} ms -> channels-last / NCHW {out[torch.channels_last] / out[torch.contiguous_format]:4.2f}x")


def compare_losses(name: str, steps: int) -> None:
    """Loss of fp32 and of bf16 training from the same weights on the same batches, beside fp32 from another seed."""
    torch.set_num_threads(1)
    gaze = name == "SaliencyBranch"
    sizes = {k: v for k, v in DEMO.items() if k != "width"}
    make = (lambda s: make_batch(8, seed=s, **sizes)) if gaze else (lambda s: driving_batch(64, False, seed=s))
    batches, held_out = [make(10 + s) for s in range(6)], make(1)
    loss_fn = gaze_loss if gaze else agent_loss
    print(f"{name} width 0.125, {steps} steps on 6 batches (Adam 2e-4): mean training loss of the first and the last "
          f"{steps // 5} steps, then the fp32 eval loss of the trained weights on a held-out batch")
    for mode, seed in (("fp32", 0), ("bf16", 0), ("fp32", 1)):
        model = build(name, 0.125, seed)
        step = make_step(model, loss_fn, batches, mode, seed)
        losses = [step(i) for i in range(steps)]
        model.eval()
        with torch.no_grad():
            held = float(loss_fn(model, held_out))
        k = steps // 5
        print(f"  {mode:5s} seed {seed}: {np.mean(losses[:k]):.5f} -> {np.mean(losses[-k:]):.5f}   held-out {held:.5f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5, help="timed steps per mode")
    parser.add_argument("--quick", action="store_true", help="demo sizes only")
    parser.add_argument("--train-steps", type=int, default=150, help="steps of the fp32 / bf16 loss comparison")
    args = parser.parse_args()
    agent, gaze = choose("cpu", "agent"), choose("cpu", "gaze")
    chosen = {k: next(m for m, v in MODES.items() if v == (c.precision == "bf16-mixed", c.channels_last))
              for k, c in (("agent", agent), ("gaze", gaze))}
    print(f"torch {torch.__version__}; gazeattn.precision chooses on this CPU: agents {agent}, gaze {gaze}")
    cases = [("CIL", 0.125, 64, 1), ("DualBranchCIL", 0.125, 64, 1), ("SaliencyBranch", 0.125, 8, 1)]
    if not args.quick:
        cases += [("CIL", 1.0, 120, 2), ("DualBranchCIL", 1.0, 120, 2)]
    for name, width, batch_size, threads in cases:
        bench_case(name, width, batch_size, threads, args.steps, chosen["gaze" if name == "SaliencyBranch" else "agent"])
    bench_batch_norm(max(args.steps, 10))
    compare_losses("CIL", args.train_steps)
    compare_losses("SaliencyBranch", args.train_steps)


if __name__ == "__main__":
    main()
