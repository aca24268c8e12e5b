"""How many loader worker processes a DataModule starts: what it was asked for, at most the cores it may use."""

from __future__ import annotations

import os


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one, else the CPU count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def loader_workers(requested: int) -> int:
    """`requested` loader workers, capped at the available cores: a paper config's 4 workers on a 2-core laptop
    start 2 (more would only compete with training; results do not depend on the worker count)."""
    if requested < 0:
        raise ValueError(f"num_workers: expected >= 0, got {requested}")
    return min(requested, available_cores())
