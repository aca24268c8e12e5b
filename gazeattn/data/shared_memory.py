"""Batches in shared memory: how a DataLoader worker hands its arrays to the training process without a copy.

In a worker, a batch's arrays go into one memfd (a shared-memory file) that the training process maps as torch
storages: one file descriptor crosses per batch (torch's pickler sends a shared storage once), and no page is
zero-filled and faulted in before being written, as torch's own shared memory (what default_collate uses) is.
Outside workers, plain tensors. Uses torch's private fd-sharing calls where torch has them, else its shared memory.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import get_worker_info

ALIGN = 64  # byte alignment of each array in a batch's shared memory


def memfd_storage(nbytes: int) -> tuple[torch.UntypedStorage, int] | None:
    """(storage, fd): a shared-memory file of nbytes (> 0) as a torch storage that crosses to other processes by
    its file descriptor, and that descriptor, to pwrite into (owned by the storage); None without memfd."""
    if not (hasattr(os, "memfd_create") and hasattr(torch.UntypedStorage, "_new_shared_fd_cpu")):
        return None
    fd = os.memfd_create("gazeattn-batch", os.MFD_CLOEXEC)
    try:
        os.ftruncate(fd, nbytes)
        storage = torch.UntypedStorage._new_shared_fd_cpu(fd, nbytes)  # maps a dup of fd, kept with it
    finally:
        os.close(fd)
    return storage, storage._share_fd_cpu_()[0]


def shared_tensors(arrays: dict[str, np.ndarray]) -> dict[str, Tensor]:
    """The arrays as tensors. In a DataLoader worker all of them go into one memfd (one pwrite each) that the
    training process maps without a copy, as views of one storage: one file descriptor crosses per batch
    (torch's pickler sends a shared storage once), not one per key, and torch's own shared memory (what
    default_collate uses) would be zero-filled and faulted in page by page before being written. Outside
    workers plain tensors of the arrays (without memfd, torch's shared memory)."""
    arrays = {key: np.ascontiguousarray(a) for key, a in arrays.items()}
    if get_worker_info() is None:
        return {key: torch.from_numpy(a) for key, a in arrays.items()}
    offsets, nbytes = {}, 0
    for key, a in arrays.items():
        offsets[key] = nbytes
        nbytes += -(-a.nbytes // ALIGN) * ALIGN
    shared = memfd_storage(max(nbytes, 1))
    if shared is None:
        return {key: torch.from_numpy(a).clone().share_memory_() for key, a in arrays.items()}
    storage, fd = shared
    out = {}
    for key, a in arrays.items():  # views of the one storage, never touched in this process
        if a.nbytes and os.pwrite(fd, a, offsets[key]) != a.nbytes:
            raise OSError(f"short write of batch array {key!r} {a.shape} to shared memory")
        view, itemsize = torch.empty(0, dtype=torch.from_numpy(a[:0]).dtype), a.dtype.itemsize
        strides = [st // itemsize for st in a.strides]
        out[key] = view.set_(storage, offsets[key] // itemsize, a.shape, strides) if a.nbytes else view.view(a.shape)
    return out


class FloatBatch:
    """A float32 batch array (B, ...) filled a few rows at a time: compute rows [a, b) into `rows(a, b)`,
    then `done(a, b)`; `tensor()` is the batch.

    In a DataLoader worker the rows are computed in a small buffer and written with pwrite into a memfd (as
    `shared_tensor`), which the training process maps without another copy. Outside workers (or without
    memfd) rows are computed in place.
    """

    def __init__(self, shape: tuple[int, ...], chunk: int) -> None:
        """shape: the batch's (B, ...); chunk: the most rows computed at once."""
        self._fd = None
        self._row_bytes = int(np.prod(shape[1:])) * 4
        nbytes = self._row_bytes * shape[0]
        shared = memfd_storage(nbytes) if get_worker_info() is not None and nbytes > 0 else None
        if shared is not None:
            storage, self._fd = shared
            self._tensor = torch.empty(0, dtype=torch.float32).set_(storage).view(shape)  # never touched here
            self._buffer = np.empty((chunk, *shape[1:]), np.float32)
        else:  # outside workers (or without memfd: torch's shared memory, as pickling would move it there)
            self._tensor = torch.empty(shape, dtype=torch.float32)
            if get_worker_info() is not None:
                self._tensor.share_memory_()
            self._array = self._tensor.numpy()

    def rows(self, a: int, b: int) -> np.ndarray:
        """Where to compute rows [a, b) (at most `chunk` rows)."""
        return self._array[a:b] if self._fd is None else self._buffer[: b - a]

    def done(self, a: int, b: int) -> None:
        """Rows [a, b) are computed."""
        if self._fd is not None:
            rows = self._buffer[: b - a]
            if os.pwrite(self._fd, rows, a * self._row_bytes) != rows.nbytes:
                raise OSError(f"short write of batch rows {a}..{b} to shared memory")

    def tensor(self) -> torch.Tensor:
        """The batch, (B, ...) float32."""
        return self._tensor
