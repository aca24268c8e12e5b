"""The runs the statistics take, checked: per-seed scalars, or per-seed lists of items (frames, episodes).

A group is either one value per seed (a 1-D array or a list of floats) or, for the two-level bootstrap, one
array of items per seed (a list of 1-D arrays, ragged allowed, or a 2-D array with one row per seed). Its
mean is the mean over seeds of the per-seed means, so each seed weighs the same whatever its item count.
Bad input raises `GazeattnError` (a ValueError) in one line that names the group.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gazeattn.errors import GazeattnError

__all__ = ["Runs", "is_hierarchical", "seed_scalars", "seed_items", "seed_means", "finite"]

Runs = Sequence[float] | Sequence[Sequence[float]] | np.ndarray
"""One group of runs: (S,) per-seed scalars, or S per-seed arrays of items."""


def finite(values: object, name: str) -> np.ndarray:
    """`values` as a float64 array; GazeattnError if it holds NaN or inf."""
    array = np.asarray(values, dtype=np.float64)
    if not np.isfinite(array).all():
        raise GazeattnError(f"{name} has NaN or inf values")
    return array


def is_hierarchical(values: Runs, name: str) -> bool:
    """Whether `values` holds items per seed (True) or one scalar per seed (False)."""
    if isinstance(values, np.ndarray):
        if values.ndim not in (1, 2):
            raise GazeattnError(f"{name} must be 1-D (per seed) or 2-D (seeds x items), got shape {values.shape}")
        return values.ndim == 2
    if len(values) == 0:
        raise GazeattnError(f"{name} is empty: give one value (or one array of items) per seed")
    ranks = {np.ndim(seed) for seed in values}
    if ranks == {0}:
        return False
    if ranks == {1}:
        return True
    raise GazeattnError(f"{name} mixes scalars and arrays: give one value per seed or one 1-D array per seed")


def _enough(count: int, name: str, least: int) -> None:
    if count == 0:
        raise GazeattnError(f"{name} is empty: give one value (or one array of items) per seed")
    if count < least:
        raise GazeattnError(f"{name} has {count} seed(s); an interval over seeds needs at least {least}")


def seed_scalars(values: Runs, name: str, least: int = 2) -> np.ndarray:
    """(S,) per-seed scalars, S >= `least`."""
    array = finite(values, name)
    if array.ndim != 1:
        raise GazeattnError(f"{name} must be one value per seed (1-D), got shape {array.shape}")
    _enough(array.size, name, least)
    return array


def seed_items(values: Runs, name: str, least: int = 2) -> list[np.ndarray]:
    """S per-seed (N_s,) arrays of items, S >= `least`, each N_s >= 1."""
    seeds = [finite(seed, f"{name}[{i}]") for i, seed in enumerate(values)]
    _enough(len(seeds), name, least)
    for i, seed in enumerate(seeds):
        if seed.ndim != 1 or seed.size == 0:
            raise GazeattnError(f"{name}[{i}] must be a non-empty 1-D array of items, got shape {seed.shape}")
    return seeds


def seed_means(values: Runs, name: str, least: int = 2) -> np.ndarray:
    """(S,) per-seed values: the scalars themselves, or each seed's mean over its items."""
    if is_hierarchical(values, name):
        return np.array([seed.mean() for seed in seed_items(values, name, least)])
    return seed_scalars(values, name, least)
