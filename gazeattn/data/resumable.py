"""Exact resume of a killed `fit`: a training order that is a function of (seed, epoch), skipping what was consumed.

Lightning restores the weights, optimiser and loop counters from a checkpoint, but on a mid-epoch resume it
starts a fresh iterator over the training loader (a new shuffle, from the batch 0) and it does not restore
the global RNG. `EpochSampler` makes the order depend only on (seed, epoch); `ResumableTraining` (a
DataModule mixin) stores the epoch and the batches consumed in the checkpoint and makes the sampler skip
them on resume; `reseed(step)` seeds torch's RNG from (seed, global step) before each training step, so
dropout draws the same masks with or without a kill. docs/reliability.md says what this covers.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

import torch
from lightning.pytorch.trainer.states import TrainerFn
from torch.utils.data import Sampler

SEED_ENV = "PL_GLOBAL_SEED"  # set by seed_everything (LightningCLI's `seed_everything`)


def run_seed(default: int | None = 0) -> int | None:
    """The run's seed (PL_GLOBAL_SEED, as seed_everything sets it), else `default`."""
    seed = os.environ.get(SEED_ENV)
    return int(seed) if seed is not None else default


def reseed(step: int) -> None:
    """Seed torch's global RNG from (run seed, global step): the step's dropout no longer depends on the past."""
    torch.manual_seed((run_seed() * 1_000_003 + step) % (2**63))


class EpochSampler(Sampler[int]):
    """Indices 0..n-1, permuted by a generator seeded with (seed, epoch) when `shuffle`; `skip(epoch, k)` drops
    the first k indices of that epoch once (the samples a killed run already trained on).

    With `keys`, it yields `epoch * n + index` instead: a dataset that takes `key % n` as the sample and seeds
    its augmentation with the key draws the same crops and flips whatever ran before (GazeClips does).
    """

    def __init__(self, n: int, shuffle: bool = True, seed: int = 0, keys: bool = False,
                 epochs: Callable[[], int] | None = None) -> None:
        """epochs: where to read the epoch at each pass (DDP's wrapper of this sampler does not forward set_epoch)."""
        self.n, self.shuffle, self.seed, self.keys, self.epochs = n, shuffle, seed, keys, epochs
        self.epoch = 0
        self._skip: tuple[int, int] | None = None

    def set_epoch(self, epoch: int) -> None:
        """Called by Lightning at the start of each epoch (not under DDP, where it wraps this sampler)."""
        self.epoch = epoch

    def skip(self, epoch: int, samples: int) -> None:
        """Leave out the first `samples` indices of `epoch` (only the next pass over that epoch)."""
        self._skip = (epoch, samples)

    def order(self, epoch: int) -> torch.Tensor:
        """(n,) the epoch's full order."""
        if not self.shuffle:
            return torch.arange(self.n)
        g = torch.Generator().manual_seed(self.seed * 1_000_003 + epoch)
        return torch.randperm(self.n, generator=g)

    def __len__(self) -> int:
        return self.n  # the full epoch: Lightning counts the skipped batches as already fetched

    def __iter__(self) -> Iterator[int]:
        epoch = self.epochs() if self.epochs is not None else self.epoch
        start = self._skip[1] if self._skip is not None and self._skip[0] == epoch else 0
        self._skip = None
        order = self.order(epoch)[start:]
        return iter((order + epoch * self.n if self.keys else order).tolist())


class ResumableTraining:
    """DataModule mixin: `train_sampler(n)` for the training loader; the checkpoint keeps (epoch, batches done)."""

    _resume_at: tuple[int, int] | None = None

    def train_sampler(self, n: int, batch_size: int, keys: bool = False) -> EpochSampler:
        """The training sampler, skipping the batches of a checkpoint's epoch that were already trained on."""
        sampler = EpochSampler(n, shuffle=True, seed=run_seed(), keys=keys, epochs=self._current_epoch)
        if self._resume_at is not None:
            epoch, batches = self._resume_at
            sampler.skip(epoch, batches * batch_size)
            self._resume_at = None
        return sampler

    def _current_epoch(self) -> int:
        trainer = getattr(self, "trainer", None)
        return trainer.current_epoch if trainer is not None else 0

    def state_dict(self) -> dict[str, Any]:
        """{epoch, batches}: the training epoch and the batches of it already trained on."""
        trainer = getattr(self, "trainer", None)
        if trainer is None or trainer.state.fn != TrainerFn.FITTING:
            return {}
        batches = trainer.fit_loop.epoch_loop.batch_progress.current.processed
        return {"epoch": trainer.current_epoch, "batches": batches}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Remember where the checkpoint's epoch stood, for the next `train_sampler`."""
        if "epoch" in state:
            self._resume_at = (int(state["epoch"]), int(state["batches"]))
