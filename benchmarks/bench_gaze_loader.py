"""GazeDataModule clips/s at the demo size (64/32, T=4, rgb+flow) with 2 workers vs one training step of the demo gaze model.

The model must never wait on data: the loader's clips/s should exceed the model's (batch / step time).
The model is the real DR(eye)VE MultiBranch (rgb + flow) at the demo sizes, width 1/8 (a tiny stand-in for
the demo config's width). Data: a fake DR(eye)VE-like cache of 64x64 episodes written to a temporary folder.
python benchmarks/bench_gaze_loader.py [--batches 30] [--batch_size 8] [--width 0.125]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gaze_data_helpers import write_dreyeve  # noqa: E402

from gazeattn.data.gaze_datamodule import GazeDataModule  # noqa: E402
from gazeattn.data.prepare import prepare  # noqa: E402
from gazeattn.models.dreyeve import MultiBranch  # noqa: E402

T, FULL, COARSE = 4, 64, 32


def _loader_clips_per_s(cache: Path, batches: int, batch_size: int, workers: int) -> float:
    dm = GazeDataModule(str(cache), clip_length=T, batch_size=batch_size, num_workers=workers)
    dm.setup("fit")
    loader = dm.train_dataloader()
    it = iter(loader)
    next(it)  # worker start-up, untimed
    n, start = 0, time.perf_counter()
    while n < batches:
        try:
            batch = next(it)
        except StopIteration:
            it = iter(loader)
            continue
        n += 1
    clips = n * batch["target"].shape[0]
    return clips / (time.perf_counter() - start)


def _model_clips_per_s(cache: Path, steps: int, batch_size: int, width: float) -> float:
    dm = GazeDataModule(str(cache), clip_length=T, batch_size=batch_size, num_workers=0)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    model = MultiBranch(
        ("rgb", "flow"), frames=T, coarse_size=COARSE, full_size=FULL, crop_size=COARSE, width=width
    )
    opt = torch.optim.Adam(model.parameters(), 1e-4)

    def kld(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        p = pred.flatten(1) / (pred.flatten(1).sum(1, keepdim=True) + 1e-7)
        q = target.flatten(1) / (target.flatten(1).sum(1, keepdim=True) + 1e-7)
        return (q * torch.log(1e-7 + q / (1e-7 + p))).sum(1).mean()

    def step() -> None:
        out = model(batch)
        loss = kld(out["full"], batch["target"]) + kld(out["crop"], batch["target_crop"])
        opt.zero_grad()
        loss.backward()
        opt.step()

    step()  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * batch_size / (time.perf_counter() - start)


def main() -> None:
    """Print loader and model clips/s and their ratio."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batches", type=int, default=30)
    p.add_argument("--batch_size", type=int, default=8)
    p.add_argument("--width", type=float, default=0.125)
    p.add_argument("--steps", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        root, cache = Path(tmp) / "dr", Path(tmp) / "cache"
        for seq in (1, 2, 40):
            write_dreyeve(root, seq, n=120, width=96, height=64)
        prepare(root=str(root), cache=str(cache), reader="dreyeve", full_size=FULL, coarse_size=COARSE,
                sigma=2.3, flow_scale=2.0, compression=None, workers=2)  # fmt: skip
        ref = _loader_clips_per_s(cache, args.batches, args.batch_size, 0)
        two = _loader_clips_per_s(cache, args.batches, args.batch_size, 2)
        model = _model_clips_per_s(cache, args.steps, args.batch_size, args.width)
    print(f"gaze clips T={T}, full {FULL}, coarse/crop {COARSE}, rgb+flow, batch {args.batch_size}")
    print(f"  loader, in-process (reference): {ref:8.1f} clips/s")
    print(f"  loader, 2 workers:              {two:8.1f} clips/s  ({two / ref:.2f}x the reference)")
    print(f"  training step, MultiBranch width {args.width}: {model:8.1f} clips/s "
          f"({args.batch_size / model * 1000:.0f} ms/step)")  # fmt: skip
    print(f"  loader (2 workers) / model: {two / model:.1f}x  (> 1: the model never waits on data)")


if __name__ == "__main__":
    main()
