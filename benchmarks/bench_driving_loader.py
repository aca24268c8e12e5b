"""DrivingDataModule throughput (batch 120, 2 workers, raw and dual) against one CIL training step and
against a plain loader that opens the HDF5 files for every item. Prints samples/s and the ratios.

Aims (issue 6): loader >= 3x the training rate; >= 5x the plain loader.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from driving_helpers import write_attention, write_cil_split  # noqa: E402

from gazeattn import masks  # noqa: E402
from gazeattn.data.driving_datamodule import DrivingDataModule, collate  # noqa: E402
from gazeattn.models.cil import CIL, DualBranchCIL  # noqa: E402
from gazeattn.tasks.agent import AgentTask  # noqa: E402

BATCH, WORKERS, FILES, ROWS, BATCHES = 120, 2, 8, 200, 12


class PlainDataset(Dataset):
    """The reference: opens the source file (and the sidecar) for every item; same collate as ours."""

    def __init__(self, split: Path, attention: Path | None) -> None:
        self.files = sorted(split.glob("data_*.h5"))
        self.attention = attention

    def __len__(self) -> int:
        return len(self.files) * ROWS

    def __getitem__(self, k: int) -> dict[str, np.ndarray]:
        path, row = self.files[k // ROWS], k % ROWS
        with h5py.File(path, "r") as f:
            rgb, t = f["rgb"][row], f["targets"][row]
        out = {"image": rgb.transpose(2, 0, 1),
               "speed": np.array([t[10] / 3.6 / 25.0], np.float32),
               "command": np.int64(int(t[24]) - 2 if 2 <= t[24] <= 5 else 4),
               "target": np.array([t[0], t[1], t[2], t[10] / 90.0], np.float32)}
        if self.attention is not None:
            with h5py.File(self.attention / path.name, "r") as f:
                att = f["attention"][row]
            out["image_masked"] = masks.hard(rgb, att).transpose(2, 0, 1)
        return out


def rate(loader, convert=None) -> float:
    """Samples per second over BATCHES batches after the first (worker start-up excluded)."""
    it = iter(loader)
    next(it)
    n, start = 0, time.perf_counter()
    for _ in range(BATCHES):
        batch = next(it)
        if convert is not None:
            batch = convert(batch, 0)
        n += len(batch["target"])
    return n / (time.perf_counter() - start)


def train_rate(model: torch.nn.Module, batch: dict, steps: int = 3) -> float:
    """Samples per second of AgentTask training steps (forward, loss, backward, Adam) on one batch."""
    task = AgentTask(model)
    opt = task.configure_optimizers()
    batch = {k: (v.float() / 255 if v.dtype == torch.uint8 else v) for k, v in batch.items()}
    times = []
    for _ in range(steps + 1):
        t = time.perf_counter()
        loss = torch.nn.functional.mse_loss(task(batch), batch["target"])
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t)
    return len(batch["target"]) / float(np.median(times[1:]))


def main() -> None:
    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        write_cil_split(root / "SeqTrain", FILES, ROWS, episode_rows=500)
        write_attention(root, "SeqTrain")
        print(f"{FILES} files x {ROWS} frames, batch {BATCH}, {WORKERS} workers")
        for input in ("raw", "dual"):
            dm = DrivingDataModule(str(root), input=input, batch_size=BATCH, num_workers=WORKERS)
            dm.datasets["train"] = dm.dataset("SeqTrain", train=True)
            ours = rate(dm.train_dataloader(), dm.on_after_batch_transfer)
            plain_ds = PlainDataset(root / "SeqTrain", root / "attention" / "SeqTrain" if input == "dual" else None)
            plain = rate(DataLoader(plain_ds, batch_size=BATCH, shuffle=True, num_workers=WORKERS, collate_fn=collate))
            batch = next(iter(DataLoader(dm.datasets["train"], batch_size=BATCH, collate_fn=collate)))
            cls = DualBranchCIL if input == "dual" else CIL
            for width in (1.0, 0.125):
                train = train_rate(cls(width), batch)
                print(f"{input:5s} width {width:<5g}: loader {ours:7.0f} samples/s, training {train:6.0f} samples/s "
                      f"-> loader/training {ours / train:5.1f}x (aim >= 3x)")
            print(f"{input:5s}            : plain per-item-open loader {plain:7.0f} samples/s "
                  f"-> ours/plain {ours / plain:5.1f}x (aim >= 5x)")


if __name__ == "__main__":
    main()
