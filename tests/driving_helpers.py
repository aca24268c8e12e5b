"""Tiny CoRL2017-layout HDF5 files for the driving tests, written with h5py (seeded, a few KB each)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

CODES = (2.0, 3.0, 4.0, 5.0, 0.0)  # follow, left, right, straight, none


def frame_targets(n: int, episode_of_row: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(n, 28) float32 targets: controls, speed km/h, positions and game time (ms) that restart per episode."""
    t = np.zeros((n, 28), np.float32)
    t[:, 0] = rng.uniform(-1, 1, n)  # steer
    t[:, 1] = rng.uniform(0, 1, n)  # gas
    t[:, 2] = rng.uniform(0, 1, n) < 0.2  # brake
    t[:, 10] = rng.uniform(0, 40, n)  # speed km/h
    t[:, 24] = rng.choice(CODES, n)
    step = np.zeros(n)
    for i in range(1, n):
        step[i] = 0 if episode_of_row[i] != episode_of_row[i - 1] else step[i - 1] + 1
    t[:, 20] = 1000.0 * episode_of_row + 100.0 * step  # game time, ms; a jump backwards/forwards per episode
    t[:, 8] = 100.0 * episode_of_row + 0.5 * step  # position x (m): 0.5 m per frame, a jump per episode
    t[:, 9] = 7.0
    return t


def image_for(steer: np.ndarray, rng: np.random.Generator, shape=(88, 200)) -> np.ndarray:
    """(n, H, W, 3) uint8 frames whose bright vertical bar sits where the steer says (learnable)."""
    n = len(steer)
    h, w = shape
    img = rng.integers(0, 40, (n, h, w, 3), dtype=np.uint8)
    cols = ((steer + 1) / 2 * (w - 8)).astype(int)
    for i, c in enumerate(cols):
        img[i, :, c : c + 8] = 220
    return img


def write_cil_split(
    folder: Path,
    n_files: int,
    rows: int = 20,
    episode_rows: int = 30,
    seed: int = 0,
    hires: tuple[int, int] | None = None,
    first_number: int = 0,
    towns: list[str] | None = None,
) -> list[Path]:
    """Write `n_files` data_XXXXX.h5 files of `rows` frames, episodes of `episode_rows` frames across files;
    `towns`: each file's `town` attribute (as the synthetic world writes it)."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    total = n_files * rows
    episode = np.arange(total) // episode_rows
    targets = frame_targets(total, episode, rng)
    images = image_for(targets[:, 0], rng)
    paths = []
    for k in range(n_files):
        path = folder / f"data_{first_number + k:05d}.h5"
        sl = slice(k * rows, (k + 1) * rows)
        with h5py.File(path, "w") as f:
            f["rgb"] = images[sl]
            f["targets"] = targets[sl]
            if hires is not None:
                f["rgb_hires"] = image_for(targets[sl, 0], rng, hires)
            if towns is not None:
                f.attrs["town"] = towns[k]
        paths.append(path)
    return paths


def write_cil_root(root: Path, train_files: int = 3, val_files: int = 2, rows: int = 20,
                   val_towns: list[str] | None = None, **kw) -> Path:
    """A CIL root with SeqTrain/ and SeqVal/ folders (val_towns: the SeqVal files' towns); returns root."""
    write_cil_split(root / "SeqTrain", train_files, rows, seed=1, **kw)
    write_cil_split(root / "SeqVal", val_files, rows, seed=2, towns=val_towns, **kw)
    return root


def write_attention(root: Path, split: str, maps_for=None, size=(88, 200)) -> None:
    """Sidecars <root>/attention/<split>/data_XXXXX.h5 (uint8 `attention`), by default a centred blob."""
    for path in sorted((root / split).glob("data_*.h5")):
        with h5py.File(path, "r") as f:
            n = f["rgb"].shape[0]
        yy, xx = np.mgrid[0 : size[0], 0 : size[1]]
        blob = np.exp(-(((yy - size[0] / 2) / 15) ** 2 + ((xx - size[1] / 2) / 30) ** 2))
        maps = (255 * blob).astype(np.uint8)[None].repeat(n, 0) if maps_for is None else maps_for(path, n)
        out = root / "attention" / split / path.name
        out.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(out, "w") as f:
            f["attention"] = maps


def write_mean_map(root: Path, size=(88, 200)) -> np.ndarray:
    """<root>/attention/mean_map.h5 with a float32 `mean_map` rising from left to right; returns it."""
    g = np.tile(np.linspace(0, 1, size[1], dtype=np.float32), (size[0], 1))
    (root / "attention").mkdir(parents=True, exist_ok=True)
    with h5py.File(root / "attention" / "mean_map.h5", "w") as f:
        f["mean_map"] = g
    return g
