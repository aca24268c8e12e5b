"""Writers of the two real formats (docs/formats.md): gaze recordings and CoRL2017 CIL HDF5 files.

Both are atomic: a recording folder or an h5 file appears under its final name only once complete.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterable
from pathlib import Path

import cv2
import h5py
import numpy as np

from gazeattn.data.cil_hdf5 import TOWN_ATTR
from gazeattn.io import atomic_path

__all__ = ["RECORDING_COLUMNS", "CIL_COLUMNS", "recording_row", "write_recording", "write_cil_file",
           "recording_done", "clear_stale"]

RECORDING_COLUMNS = (
    "frame", "time", "gaze_x", "gaze_y", "gaze_z",
    "cam_x", "cam_y", "cam_z", "cam_pitch", "cam_yaw", "cam_roll",
    "command", "label", "speed",
)  # fmt: skip
CIL_COLUMNS = 28


def _num(x: float, digits: int = 4) -> str:
    return "" if not math.isfinite(x) else f"{x:.{digits}f}"


def recording_row(frame: int, fps: float, gaze: np.ndarray, location: np.ndarray, rotation: np.ndarray,
                  command: str, label: str, speed: float) -> list[str]:
    """One gaze.csv row: gaze (3,) world metres (NaN: lost), camera location (3,) and rotation (3,) in degrees."""
    lost = not np.isfinite(gaze).all()
    return [
        str(frame), _num(frame / fps),
        *(("", "", "") if lost else (_num(g) for g in gaze)),
        *(_num(v) for v in location), *(_num(v) for v in rotation),
        command, label, _num(speed),
    ]  # fmt: skip


def recording_done(folder: Path) -> bool:
    """True if the recording folder is complete (meta.json is written last, inside the atomic folder)."""
    return (folder / "meta.json").is_file()


def clear_stale(final: Path) -> None:
    """Remove temporary leftovers of `final` from an interrupted earlier run."""
    for tmp in final.parent.glob(f".{final.name}.*.tmp"):
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)


def write_recording(folder: Path, meta: dict, frames: Iterable[tuple[np.ndarray, list[str]]]) -> int:
    """Write one episode folder: frames/NNNNNN.png (RGB), gaze.csv, meta.json; frames yields (image, row)."""
    folder = Path(folder)
    clear_stale(folder)
    with atomic_path(folder) as tmp:
        (tmp / "frames").mkdir(parents=True)
        rows = []
        for k, (img, row) in enumerate(frames):
            if not cv2.imwrite(str(tmp / "frames" / f"{k:06d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
                raise OSError(f"{tmp / 'frames'}: cannot write frame {k}")
            rows.append(row)
        with open(tmp / "gaze.csv", "w", newline="") as fh:
            fh.write(",".join(RECORDING_COLUMNS) + "\n")
            for row in rows:
                fh.write(",".join(row) + "\n")
        (tmp / "meta.json").write_text(json.dumps({**meta, "frames": len(rows)}, indent=1, sort_keys=True) + "\n")
    return len(rows)


def write_cil_file(path: Path, rgb: np.ndarray, targets: np.ndarray, rgb_hires: np.ndarray,
                   town: str | None = None) -> None:
    """One CIL file: rgb (N, 88, 200, 3) uint8, targets (N, 28) float32, rgb_hires (N, Hh, Wh, 3) uint8, and
    the file attribute `town` where given (the released data set has none: gazeattn.data.cil_hdf5.file_towns).

    Images are chunked per frame and gzip-compressed (level 1): h5py reads them transparently.
    """
    path = Path(path)
    if targets.shape[1:] != (CIL_COLUMNS,) or len(rgb) != len(targets) or len(rgb_hires) != len(targets):
        raise ValueError(f"{path}: rgb {rgb.shape}, targets {targets.shape}, rgb_hires {rgb_hires.shape} disagree")
    clear_stale(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=False) as f:
            for name, data in (("rgb", rgb), ("rgb_hires", rgb_hires)):
                f.create_dataset(name, data=np.ascontiguousarray(data, dtype=np.uint8),
                                 chunks=(1, *data.shape[1:]), compression="gzip", compression_opts=1,
                                 track_times=False)
            f.create_dataset("targets", data=np.asarray(targets, dtype=np.float32), track_times=False)
            if town is not None:
                f.attrs[TOWN_ATTR] = town
