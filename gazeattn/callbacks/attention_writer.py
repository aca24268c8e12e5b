"""AttentionWriter: stores predicted attention maps in HDF5 sidecars aligned with the CoRL2017 files.

`<attention_root>/<split>/data_XXXXX.h5` holds `attention` (rows, 88, 200), one max-scaled map per row
of the source file: uint8 (round(255 * map / max)) by default or float16 (map / max); and
`<attention_root>/mean_map.h5` holds the gaze training set's mean fixation map G (88, 200), for the
baseline mask (docs/attention.md). A file is written, atomically, once all its rows are predicted, so a
killed run leaves only complete files, and the next run predicts only the missing ones. Under DDP each
rank predicts and writes whole files of its own (DrivingClipsDataModule's SidecarSampler).
`<attention_root>/source.json` names the gaze checkpoint and mean map the maps come from (their sha256): a
later run with another checkpoint or gaze cache is refused, rather than mixing old and new maps.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Literal

import h5py
import numpy as np
from lightning.pytorch.callbacks import BasePredictionWriter

from gazeattn.data.driving_datamodule import MAP_SHAPE, MEAN_MAP_FILE
from gazeattn.errors import DataError
from gazeattn.io import atomic_path

SOURCE_FILE = "source.json"  # which checkpoint and mean map the sidecars of an attention root come from


def write_sidecar(path: Path, maps: np.ndarray, source: Path, dtype: str) -> None:
    """Write one sidecar atomically: `attention` (N, 88, 200) from max-scaled float maps in [0, 1]."""
    data = np.rint(np.clip(maps, 0, 1) * 255).astype(np.uint8) if dtype == "uint8" else maps.astype(np.float16)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        ds = f.create_dataset("attention", data=data, chunks=(1, *MAP_SHAPE))
        ds.attrs["scale"] = "uint8: map / max * 255" if dtype == "uint8" else "float16: map / max"
        f.attrs["source"] = source.name


def write_mean_map(path: Path, mean_map: np.ndarray) -> None:
    """Write G (88, 200) float32 as `mean_map` in `path`, atomically."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("mean_map", data=np.asarray(mean_map, np.float32))


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_source(root: Path, source: dict[str, str], write: bool) -> None:
    """Refuse an attention root whose `source.json` names another checkpoint or mean map; write it if missing."""
    path = root / SOURCE_FILE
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


class AttentionWriter(BasePredictionWriter):
    """Collects AttentionPredictor outputs per source file and writes each sidecar once it is complete."""

    def __init__(self, dtype: Literal["uint8", "float16"] = "uint8") -> None:
        super().__init__(write_interval="batch")
        if dtype not in ("uint8", "float16"):
            raise ValueError(f"dtype: expected uint8 or float16, got {dtype!r}")
        self.dtype = dtype
        self._maps: dict[int, np.ndarray] = {}
        self._done: dict[int, np.ndarray] = {}
        self.written: list[Path] = []

    def on_predict_start(self, trainer, pl_module) -> None:
        dm = trainer.datamodule
        if dm is None or not hasattr(dm, "dataset") or not hasattr(dm, "mean_map"):
            raise ValueError("AttentionWriter: needs the DrivingClipsDataModule (data: its class_path)")
        self.dataset, self._maps, self._done, self.written = dm.dataset, {}, {}, []
        g = np.ascontiguousarray(dm.mean_map, dtype=np.float32)
        source = {"mean_map_sha256": hashlib.sha256(g.tobytes()).hexdigest()}
        checkpoint = getattr(pl_module.hparams, "checkpoint", None)
        if checkpoint is not None:
            source.update(checkpoint=str(checkpoint), checkpoint_sha256=file_sha256(checkpoint))
        check_source(Path(dm.attention_root), source, write=trainer.is_global_zero)
        mean_path = Path(dm.attention_root) / MEAN_MAP_FILE
        if trainer.is_global_zero and not mean_path.is_file():
            write_mean_map(mean_path, dm.mean_map)

    def write_on_batch_end(self, trainer, pl_module, prediction, batch_indices, batch, batch_idx,
                           dataloader_idx=0) -> None:
        maps = prediction["attention"].float().cpu().numpy()
        for sid, row, m in zip(prediction["sidecar"].tolist(), prediction["row"].tolist(), maps, strict=True):
            side = self.dataset.sidecars[sid]
            if sid not in self._maps:
                self._maps[sid] = np.zeros((side.rows, *MAP_SHAPE), np.float32)
                self._done[sid] = np.zeros(side.rows, bool)
            self._maps[sid][row] = m
            self._done[sid][row] = True
            if self._done[sid].all():
                write_sidecar(side.path, self._maps.pop(sid), side.source, self.dtype)
                del self._done[sid]
                self.written.append(side.path)

    def on_predict_end(self, trainer, pl_module) -> None:
        if self._maps:
            names = ", ".join(self.dataset.sidecars[s].path.name for s in sorted(self._maps))
            warnings.warn(f"AttentionWriter: incomplete files not written: {names}", stacklevel=1)
