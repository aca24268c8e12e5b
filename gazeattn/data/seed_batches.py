"""Training batches of N seeds at once, for a seed ensemble (gazeattn.models.seed_ensemble): one dataset, N orders.

Seed i's stream is its lone run's: an `EpochSampler(seed=i)` order over the same dataset, cut into batches of B
as the lone run's DataLoader cuts it (the last batch of an epoch shorter). `SeedBatchSampler` yields, per step,
the N seeds' batches of that step as one list of N * B keys, so one DataLoader reads them all in one
`__getitems__` (rows in file order, `gazeattn.data.cil_hdf5`); `SeedCollate` batches them with the lone
collate and gives every tensor a seed dimension, (N, B, ...), a view: seed i's frames are the lone run's batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from itertools import islice

import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from gazeattn.data.resumable import EpochSampler
from gazeattn.workers import DieWithLoader, loader_workers


class SeedBatchSampler(Sampler[list[int]]):
    """Per step, the next batch of every seed's sampler, concatenated (seed 0's B keys, then seed 1's, ...).
    The samplers must draw from datasets of one length (they then cut their epochs at the same steps)."""

    def __init__(self, samplers: Sequence[EpochSampler], batch_size: int) -> None:
        if not samplers or batch_size < 1:
            raise ValueError(f"expected >= 1 sampler and batch_size >= 1, got {len(samplers)}, {batch_size}")
        if len({s.n for s in samplers}) != 1:
            raise ValueError(f"samplers: of datasets of different lengths {sorted({s.n for s in samplers})}")
        self.samplers, self.batch_size = list(samplers), batch_size

    def set_epoch(self, epoch: int) -> None:
        """Every seed's sampler to `epoch`."""
        for sampler in self.samplers:
            sampler.set_epoch(epoch)

    def __len__(self) -> int:
        return math.ceil(len(self.samplers[0]) / self.batch_size)

    def __iter__(self) -> Iterator[list[int]]:
        streams = [iter(s) for s in self.samplers]
        while True:
            batches = [list(islice(stream, self.batch_size)) for stream in streams]
            if not batches[0]:
                return
            if len({len(b) for b in batches}) != 1:
                raise RuntimeError(f"seed batches of unequal sizes {[len(b) for b in batches]}: skips differ")
            yield [k for batch in batches for k in batch]


class SeedCollate:
    """A collate_fn: the lone collate of the N * B samples, then every tensor (N * B, ...) as (N, B, ...)."""

    def __init__(self, collate_fn: Callable[[Sequence], dict[str, torch.Tensor]], seeds: int) -> None:
        self.collate_fn, self.seeds = collate_fn, seeds

    def __call__(self, samples: Sequence) -> dict[str, torch.Tensor]:
        return {k: v.unflatten(0, (self.seeds, -1)) for k, v in self.collate_fn(samples).items()}


def seed_samplers(n: int, seeds: Sequence[int], keys: bool = True,
                  epochs: Callable[[], int] | None = None) -> list[EpochSampler]:
    """Each seed's lone training sampler over a dataset of n samples (`ResumableTraining.train_sampler`'s)."""
    return [EpochSampler(n, shuffle=True, seed=seed, keys=keys, epochs=epochs) for seed in seeds]


def seed_loader(dataset: Dataset, seeds: Sequence[int], batch_size: int,
                collate_fn: Callable[[Sequence], dict[str, torch.Tensor]], num_workers: int = 1,
                epochs: Callable[[], int] | None = None) -> DataLoader:
    """A DataLoader of (N, B, ...) batches: seed seeds[i]'s lone stream of `dataset` along the first dimension.
    A dataset that augments (its `augment`) is refused: it seeds its draws with the one run seed."""
    if getattr(dataset, "augment", None) is not None:
        raise ValueError("dataset: augments with one run seed; a seed ensemble needs each seed's own draws")
    sampler = SeedBatchSampler(seed_samplers(len(dataset), seeds, epochs=epochs), batch_size)
    workers = loader_workers(num_workers)
    return DataLoader(dataset, batch_sampler=sampler, num_workers=workers, collate_fn=SeedCollate(collate_fn, len(seeds)),
                      worker_init_fn=DieWithLoader() if workers else None, persistent_workers=workers > 0)
