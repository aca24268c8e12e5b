"""Seed ensembles (gazeattn.models.seed_ensemble) against today's way of training the study's seeds: seed-steps
per wall-second at the study's agent size (CIL width 1/8, batch 64, 88x200, dropout 0, Adam 2e-3, fp32).

Today's way, the plain reference, measured in the same run: two lone runs side by side, each a process of its
own with one thread and one loader worker (`gazeattn fit ... --jobs 2`), each a training loop over the
DrivingDataModule's loader (the study's: batch 64, 1 worker, frames converted in the worker) with the kernels
`gazeattn.precision` chooses here (fused Adam, NCHW batch norm under 16 channels). The two time the same window
(each waits for the other after its warm-up). The ensemble: one process training N seeds, its loader
(`gazeattn.data.seed_batches`, 1 worker) feeding the N seeds' lone streams, each seed's convs with the lone
kernels, the seeds on 2 threads. Lightning's per-step hooks, validation and process start-up are left out of
both (an ensemble pays start-up and validation loading once for its N seeds).

Also, without loading: a training step on fixed batches (forward, loss, backward, Adam) of ensembles in each
way to run them (lone kernels, the seeds on 2 threads at once or one kernel at a time on 2 intra-op threads;
batched kernels: grouped convolutions; torch.func's vmap with `--vmap`) against two lone processes on fixed
batches side by side; the seed loader alone (samples per second); with `--profile`, where an ensemble step's
time goes (torch.profiler, one thread). Times: the least wall time of a few steps after warm-up (other processes
share this machine's cores), and CPU seconds (less sensitive to them) beside it.

Data: 3,000 synthetic CoRL2017 frames (15 files, the study's smallest training set) written once under a
temporary folder by the tests' CoRL2017 writer. `python benchmarks/bench_seed_ensemble.py [--seeds 2 5 10]
[--vmap]`; about 1.5 minutes on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_agent_step import cpu_summary  # noqa: E402
from driving_helpers import write_cil_split  # noqa: E402

from gazeattn.data.driving_batch import ModelBatchCollate  # noqa: E402
from gazeattn.data.driving_datamodule import DrivingDataModule  # noqa: E402
from gazeattn.data.seed_batches import seed_loader  # noqa: E402
from gazeattn.metrics.control import task_weighted_mse  # noqa: E402
from gazeattn.models.cil import CIL  # noqa: E402
from gazeattn.models.seed_ensemble import SeedEnsemble, build  # noqa: E402
from gazeattn.precision import NARROW_CHANNELS, contiguous_batch_norm  # noqa: E402

WIDTH, BATCH, LR, FILES, ROWS = 0.125, 64, 2e-3, 15, 200
LONE_WARM_UP, LONE_STEPS = 3, 25


def lone_net(seed: int) -> CIL:
    """A lone study agent with the kernels gazeattn.precision chooses for fp32 on a CPU (NCHW narrow batch norm)."""
    torch.manual_seed(seed)
    return contiguous_batch_norm(CIL(WIDTH, dropout=0.0), NARROW_CHANNELS)


def ensemble(seeds: list[int], **kw) -> SeedEnsemble:
    return build(CIL, seeds, contiguous_norm_below=NARROW_CHANNELS, width=WIDTH, dropout=0.0, **kw)


def training_step(model: torch.nn.Module) -> Callable[[dict], float]:
    """forward, task-weighted MSE (summed over the seeds of an ensemble), backward, fused Adam."""
    opt = torch.optim.Adam(model.parameters(), lr=LR, fused=True)

    def step(batch: dict) -> float:
        preds = model(batch)
        if preds.ndim == 3:
            loss = sum(task_weighted_mse(preds[i], batch["target"][i]) for i in range(len(preds)))
        else:
            loss = task_weighted_mse(preds, batch["target"])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return float(loss.detach())

    return step


def timed(run: Callable[[], object], steps: int, warm_up: int = 1) -> tuple[float, float]:
    """(least wall s, least CPU s of this process) of `steps` calls after `warm_up` untimed ones."""
    for _ in range(warm_up):
        run()
    wall, cpu = [], []
    for _ in range(steps):
        t, c = time.perf_counter(), time.process_time()
        run()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def fixed_batch(n: int | None, seed: int = 0) -> dict[str, torch.Tensor]:
    """A batch as the loaders deliver it (channels-last frames in [0, 1]); (N, B, ...) for n seeds, else (B, ...)."""
    g = torch.Generator().manual_seed(seed)
    lead = (n, BATCH) if n else (BATCH,)
    image = torch.rand(*lead, 88, 200, 3, generator=g).movedim(-1, -3)
    return {"image": image, "speed": torch.rand(*lead, 1, generator=g),
            "command": torch.randint(0, 5, lead, generator=g), "target": torch.rand(*lead, 4, generator=g)}


def vmap_step(seeds: list[int]) -> Callable[[dict], float]:
    """torch.func: the lone nets' stacked state, functional_call under vmap (batch norm buffers batched too)."""
    from torch.func import functional_call, stack_module_state, vmap

    nets = [lone_net(s) for s in seeds]
    params, buffers = stack_module_state(nets)
    base = copy.deepcopy(nets[0]).to("meta")
    opt = torch.optim.Adam(params.values(), lr=LR, fused=True)

    def one(p, b, image, speed, command):
        return functional_call(base, (p, b), ({"image": image, "speed": speed, "command": command},))

    def step(batch: dict) -> float:
        preds = vmap(one)(params, buffers, batch["image"], batch["speed"], batch["command"])
        loss = sum(task_weighted_mse(preds[i], batch["target"][i]) for i in range(len(seeds)))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return float(loss.detach())

    return step


def bench_raw(seed_counts: list[int], with_vmap: bool) -> None:
    """Training steps on fixed batches, against two lone processes side by side on fixed batches."""
    torch.set_num_threads(1)
    lone_step, lone_batch = training_step(lone_net(0)), fixed_batch(None)
    lone, lone_cpu = timed(lambda: lone_step(lone_batch), 5, 2)
    print(f"without loading (fixed batches), a training step: lone net alone, 1 thread: {1e3 * lone:6.1f} ms "
          f"(cpu {1e3 * lone_cpu:6.1f})")
    pair = bench_lone_pair("-")[0]
    ways = {"lone kernels, seeds on 2 threads": (1, {"threads": 2}),
            "lone kernels, 2 intra-op threads": (2, {}),
            "batched kernels (grouped convs), 2 intra-op threads": (2, {"kernels": "batched"})}
    for n in seed_counts:
        batch = fixed_batch(n)
        for name, (intra, kw) in ways.items():
            if kw.get("kernels") == "batched" and n != max(seed_counts):
                continue
            torch.set_num_threads(intra)
            step = training_step(ensemble(list(range(n)), **kw))
            wall, cpu = timed(lambda step=step, batch=batch: step(batch), 3 if n <= 5 else 2)
            print(f"  N={n:2d} {name:52s} {1e3 * wall:7.1f} ms (cpu {1e3 * cpu:7.1f}): {n / wall:5.1f} "
                  f"seed-steps/s, {n / wall / pair:4.2f}x two lone runs")
        if with_vmap and n == max(seed_counts):
            torch.set_num_threads(2)
            step = vmap_step(list(range(n)))
            wall, cpu = timed(lambda step=step, batch=batch: step(batch), 2)
            print(f"  N={n:2d} {'torch.func vmap, 2 intra-op threads':52s} {1e3 * wall:7.1f} ms (cpu {1e3 * cpu:7.1f}): "
                  f"{n / wall:5.1f} seed-steps/s, {n / wall / pair:4.2f}x two lone runs")
    torch.set_num_threads(1)


def cpu_seconds(batches: object) -> float:
    """CPU seconds so far of this process and of a DataLoader iterator's worker processes (Linux /proc)."""
    ticks = 0
    for worker in getattr(batches, "_workers", []):
        with open(f"/proc/{worker.pid}/stat") as f:
            ticks += sum(int(t) for t in f.read().rsplit(")", 1)[1].split()[11:13])
    return time.process_time() + ticks / os.sysconf("SC_CLK_TCK")


def bench_profile(n: int) -> None:
    """The operators of an ensemble training step (n seeds, lone kernels, one thread) by their own CPU time."""
    from torch.profiler import ProfilerActivity, profile

    torch.set_num_threads(1)
    step, batch = training_step(ensemble(list(range(n)))), fixed_batch(n)
    step(batch)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        step(batch)
    events = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)
    total = sum(e.self_cpu_time_total for e in events)
    print(f"where an N={n} step's time goes (one thread, {total / 1e3:.0f} ms of CPU):")
    for e in events[:8]:
        print(f"  {e.key:40s} {e.self_cpu_time_total / 1e3:7.1f} ms  {100 * e.self_cpu_time_total / total:4.1f}%")


def lone_child(root: str, seed: int, sync: str) -> None:
    """(In a child process) a lone run's training loop over its DrivingDataModule loader (root "-": on a fixed
    batch): JSON {steps_per_s, cpu}."""
    torch.set_num_threads(1)
    os.environ["PL_GLOBAL_SEED"] = str(seed)
    step = training_step(lone_net(seed))
    if root == "-":
        batches, fixed = None, fixed_batch(None, seed)
    else:
        data = DrivingDataModule(root, batch_size=BATCH, num_workers=1)
        data.datasets["train"] = data.dataset("SeqTrain", train=True)  # what setup("fit") indexes, less val
        batches = iter(data.train_dataloader())

    def next_batch() -> dict:
        nonlocal batches
        if batches is None:
            return fixed
        try:
            return next(batches)
        except StopIteration:
            batches = iter(data.train_dataloader())
            return next(batches)

    for _ in range(LONE_WARM_UP):
        step(next_batch())
    Path(sync, f"ready{seed}").touch()
    while len(list(Path(sync).glob("ready*"))) < 2:  # both time the same window
        time.sleep(0.01)
    t, c = time.perf_counter(), cpu_seconds(batches)
    for _ in range(LONE_STEPS):
        step(next_batch())
    print(json.dumps({"steps_per_s": LONE_STEPS / (time.perf_counter() - t), "cpu": cpu_seconds(batches) - c}))


def bench_lone_pair(root: Path | str) -> tuple[float, float]:
    """Today's way: two lone runs side by side (processes; root "-": fixed batches, no loader): (seed-steps per
    second together, CPU s a seed-step)."""
    with tempfile.TemporaryDirectory() as sync:
        procs = [subprocess.Popen([sys.executable, __file__, "--lone-child", str(root), str(seed), sync],
                                  stdout=subprocess.PIPE, text=True) for seed in (1, 2)]
        rates = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    total = sum(r["steps_per_s"] for r in rates)
    cpu = sum(r["cpu"] for r in rates) / (2 * LONE_STEPS)
    how = "1 thread, 1 loader worker each" if root != "-" else "1 thread each, fixed batches"
    print(f"today's way: two lone runs side by side ({how}), {LONE_STEPS} steps: "
          f"{' + '.join(format(r['steps_per_s'], '.2f') for r in rates)} = {total:5.2f} seed-steps/s; "
          f"cpu {1e3 * cpu:5.1f} ms a seed-step (training processes and their workers)")
    return total, cpu


def bench_ensemble(root: Path, n: int, steps: int, reference: tuple[float, float]) -> None:
    """An ensemble of n seeds over the seed loader (1 worker): seed-steps per second and CPU per seed-step, and
    their ratios to `reference`'s."""
    torch.set_num_threads(1)
    dataset = DrivingDataModule(str(root)).dataset("SeqTrain", train=True)
    loader = seed_loader(dataset, list(range(1, n + 1)), BATCH, ModelBatchCollate("raw"), num_workers=1)
    step = training_step(ensemble(list(range(1, n + 1)), threads=2))
    batches = iter(loader)
    step(next(batches))
    t, c = time.perf_counter(), cpu_seconds(batches)
    for _ in range(steps):
        step(next(batches))
    rate, cpu = n * steps / (time.perf_counter() - t), (cpu_seconds(batches) - c) / (n * steps)
    print(f"  N={n:2d}, {steps:2d} steps: {rate:5.1f} seed-steps/s -> {rate / reference[0]:4.2f}x today's way; cpu "
          f"{1e3 * cpu:5.1f} ms a seed-step (this process and its worker) -> {reference[1] / cpu:4.2f}x less")


def bench_loader(root: Path, n: int, workers: int) -> None:
    """The seed loader alone: samples per second of N streams."""
    dataset = DrivingDataModule(str(root)).dataset("SeqTrain", train=True)
    loader = seed_loader(dataset, list(range(n)), BATCH, ModelBatchCollate("raw"), num_workers=workers)
    batches = iter(loader)
    for _ in range(2):
        next(batches)
    t, count = time.perf_counter(), 0
    for _ in range(8):
        count += next(batches)["target"].shape[:2].numel()
    print(f"seed loader alone, N={n}, {workers} worker(s): {count / (time.perf_counter() - t):6.0f} samples/s "
          f"({count / 8:.0f} a step)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[2, 5, 10], help="ensemble sizes")
    parser.add_argument("--vmap", action="store_true", help="also torch.func's vmap (slow: seconds a step)")
    parser.add_argument("--profile", action="store_true", help="also profile an ensemble step of the most seeds")
    parser.add_argument("--lone-child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.lone_child:
        return lone_child(args.lone_child[0], int(args.lone_child[1]), args.lone_child[2])
    print(f"CPU: {cpu_summary()}; torch {torch.__version__}, fp32; CIL width {WIDTH}, batch {BATCH}, dropout 0")
    bench_raw(sorted(args.seeds), args.vmap)
    if args.profile:
        bench_profile(max(args.seeds))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        write_cil_split(root / "SeqTrain", FILES, ROWS, episode_rows=500)
        print(f"with loading ({FILES * ROWS} frames):")
        for workers in (1, 2):
            bench_loader(root, max(args.seeds), workers)
        reference = bench_lone_pair(root)
        for n in sorted(args.seeds):
            bench_ensemble(root, n, max(3, 40 // n), reference)
        print("again (the machine's load changes; both references count):")
        again = bench_lone_pair(root)
        bench_ensemble(root, max(args.seeds), 4, again)


if __name__ == "__main__":
    main()
