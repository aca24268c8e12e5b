"""The attention sidecars (docs/attention.md): the one module that reads and writes their format.

An attention root (default `<CoRL2017 root>/attention`) holds
- `<split>/data_XXXXX.h5`: `attention` (rows, 88, 200), one max-scaled map per row of the CoRL2017 file of the
  same name: uint8 (round(255 * map / max)) or float16 (map / max);
- `mean_map.h5`: `mean_map` (88, 200) float32, sum 1: the gaze training set's mean fixation map G, for the
  baseline mask;
- `source.json`: the gaze checkpoint and mean map the maps come from (their sha256), so that a later run with
  another checkpoint or gaze cache is refused rather than mixing old and new maps.
The attention writer writes them (`gazeattn predict`), the driving DataModules and the report read them.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import cv2
import h5py
import numpy as np

from gazeattn.data.cil_hdf5 import CILIndex, H5Handles, open_h5
from gazeattn.errors import DataError
from gazeattn.io import atomic_path

MAP_SHAPE = (88, 200)  # (H, W) of a map: the CoRL2017 frame's
DATASET = "attention"
MEAN_MAP_FILE = "mean_map.h5"
SOURCE_FILE = "source.json"
DTYPES = ("uint8", "float16")


def sidecar_path(attention_root: str | os.PathLike, split: str, source: Path) -> Path:
    """The attention sidecar of a source file: `<attention_root>/<split>/<source name>`."""
    return Path(attention_root) / split / Path(source).name


def sidecar_complete(path: Path, rows: int) -> bool:
    """True when `path` is a readable sidecar whose `attention` holds (rows, 88, 200) maps."""
    if not path.is_file():
        return False
    try:
        with h5py.File(path, "r") as f:
            return DATASET in f and f[DATASET].shape == (rows, *MAP_SHAPE)
    except OSError:
        return False


def stored_maps(maps: np.ndarray, dtype: str) -> np.ndarray:
    """Max-scaled float maps (..., 88, 200) in [0, 1] as a sidecar stores them: uint8 round(255 * map) or float16."""
    if dtype not in DTYPES:
        raise ValueError(f"dtype: expected uint8 or float16, got {dtype!r}")
    return np.rint(np.clip(maps, 0, 1) * 255).astype(np.uint8) if dtype == "uint8" else maps.astype(np.float16)


def write_sidecar(path: Path, maps: np.ndarray, source: Path, dtype: str) -> None:
    """Write one sidecar atomically: `attention` (N, 88, 200) from max-scaled float maps in [0, 1]."""
    data = stored_maps(maps, dtype)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        ds = f.create_dataset(DATASET, data=data, chunks=(1, *MAP_SHAPE))
        ds.attrs["scale"] = "uint8: map / max * 255" if dtype == "uint8" else "float16: map / max"
        f.attrs["source"] = Path(source).name


def read_sidecar_row(attention_root: str | os.PathLike, split: str, source: Path, row: int) -> np.ndarray:
    """One stored map (88, 200) as stored (uint8 or float16; max-scaled either way)."""
    path = sidecar_path(attention_root, split, source)
    if not path.is_file():
        raise DataError(path, "attention sidecar missing (run `gazeattn predict` with the attention config)")
    with open_h5(path) as f:
        return f[DATASET][row]


def mean_map_from_cache(cache_mean_map: np.ndarray) -> np.ndarray:
    """G at the maps' size: the gaze cache's mean map (Hf, Wf) area-resized to (88, 200), sum 1 (a zero map stays 0)."""
    g = cv2.resize(np.asarray(cache_mean_map, np.float32), MAP_SHAPE[::-1], interpolation=cv2.INTER_AREA)
    return g / g.sum() if g.sum() > 0 else g


def write_mean_map(attention_root: str | os.PathLike, mean_map: np.ndarray) -> Path:
    """Write G (88, 200) float32 as `mean_map` in `<attention_root>/mean_map.h5`, atomically."""
    path = Path(attention_root) / MEAN_MAP_FILE
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("mean_map", data=np.asarray(mean_map, np.float32))
    return path


def read_mean_map(attention_root: str | os.PathLike) -> np.ndarray:
    """The baseline map G (88, 200) float32 stored beside the sidecars (`mean_map.h5`, dataset `mean_map`)."""
    path = Path(attention_root) / MEAN_MAP_FILE
    if not path.is_file():
        raise DataError(path, "mean fixation map missing (written by `gazeattn predict` with the attention writer)")
    with open_h5(path) as f:
        if "mean_map" not in f or f["mean_map"].shape != MAP_SHAPE:
            got = f["mean_map"].shape if "mean_map" in f else "no 'mean_map' dataset"
            raise DataError(path, f"'mean_map' must be float (88, 200), got {got}")
        return np.asarray(f["mean_map"][()], dtype=np.float32)


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def source_record(mean_map: np.ndarray, checkpoint: str | Path | None) -> dict[str, str]:
    """What `source.json` holds for maps of the gaze model `checkpoint` (a file) and the mean map G."""
    g = np.ascontiguousarray(mean_map, dtype=np.float32)
    source = {"mean_map_sha256": hashlib.sha256(g.tobytes()).hexdigest()}
    if checkpoint is not None:
        source.update(checkpoint=str(checkpoint), checkpoint_sha256=file_sha256(checkpoint))
    return source


def check_source(root: Path, source: dict[str, str], write: bool) -> None:
    """Refuse an attention root whose `source.json` names another checkpoint or mean map; write it if missing."""
    path = Path(root) / SOURCE_FILE
    if path.is_file():
        try:
            have = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise DataError(path, f"not readable JSON ({err})") from None
        for key in ("checkpoint_sha256", "mean_map_sha256"):
            if key in source and have.get(key) != source[key]:
                raise DataError(
                    path,
                    f"{key} is {str(have.get(key))[:12]}, this run's is {source[key][:12]}: the stored maps come "
                    f"from another gaze model or cache; delete {root} (or give another attention_root) to redo them",
                )
    elif write:
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(source, indent=1) + "\n")


class AttentionMaps:
    """Lazy reads of the attention sidecars of an index: `get(i)` -> (88, 200) uint8 or float16."""

    def __init__(self, index: CILIndex, attention_root: str | os.PathLike, split: str) -> None:
        self.index = index
        self.paths = [sidecar_path(attention_root, split, p) for p in index.files]
        missing = [p for p in self.paths if not p.is_file()]
        if missing:
            raise DataError(
                missing[0], f"attention maps missing for {len(missing)} of {len(self.paths)} files "
                "(run `gazeattn predict` with the attention config)"
            )
        dtypes = []
        for path, rows in zip(self.paths, index.rows, strict=True):
            with open_h5(path) as f:
                shape = f[DATASET].shape if DATASET in f else None
                dtypes.append(f[DATASET].dtype if shape else None)
            if shape != (rows, *MAP_SHAPE):
                raise DataError(path, f"'attention' must be ({rows}, 88, 200), got {shape or 'no such dataset'}")
        self.dtype = np.result_type(*dtypes)  # of a batch: holds every file's values exactly
        self.handles = H5Handles()

    def get(self, i: int) -> np.ndarray:
        """Attention map of index row i, (88, 200)."""
        path = self.paths[self.index.file[i]]
        try:
            return self.handles.dataset(path, DATASET)[int(self.index.row[i])]
        except OSError as err:
            raise DataError(path, f"'attention' row {int(self.index.row[i])} unreadable ({err})") from None

    def batch(self, indices: np.ndarray) -> np.ndarray:
        """Attention maps of index rows `indices`, (B, 88, 200) in that order (the values of `get(i)`)."""
        out = np.empty((len(indices), *MAP_SHAPE), self.dtype)
        return self.handles.read_rows(self.paths, DATASET, self.index.file[indices], self.index.row[indices], out)
