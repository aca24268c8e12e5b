"""Reader of the CoRL2017 CIL HDF5 layout: `<root>/<split>/data_XXXXX.h5` with `rgb` and `targets`.

`index_split` scans a split once (shapes and the small `targets` table only, never the images) into a
`CILIndex` of every (file, row), with episodes reconstructed across consecutive files from jumps in
game time or position. `CILFrames` reads images lazily, one at a time or a batch at once, one h5py handle
per file and per process, so it is safe with DataLoader workers (handles are dropped when pickled and
reopened after a fork).
"""

from __future__ import annotations

import fnmatch
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from gazeattn.errors import DataError
from gazeattn.vocab import command_from_cil

IMAGE_SHAPE = (88, 200, 3)  # rgb frames: H, W, C
MIN_COLUMNS = 25  # targets must reach column 24, the high-level command
STEER, GAS, BRAKE, POS_X, POS_Y, SPEED_KMH, GAME_TIME, COMMAND = 0, 1, 2, 8, 9, 10, 20, 24
REQUIRED = (STEER, GAS, BRAKE, SPEED_KMH, COMMAND)  # a NaN in any of these skips the row


def split_files(folder: str | os.PathLike, first: int | None = None, hold_out: int = 0,
                held_out: bool = False) -> list[Path]:
    """The `data_*.h5` files of a split folder in their numeric order; `hold_out`: its last that many files are
    set aside (a validation set carved from the training split), `held_out` gives them instead of the rest;
    `first`: only the first that many of the rest (so a smaller set is a subset of a larger one); a DataError
    naming the folder when it holds fewer."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(folder, "CIL split folder not found")
    files = [p for p in folder.glob("data_*.h5") if p.is_file()]
    if not files:
        raise DataError(folder, "no data_*.h5 files in the CIL split folder")

    def number(p: Path) -> tuple[int, str]:
        m = re.search(r"(\d+)", p.stem)
        return (int(m.group(1)) if m else -1, p.name)

    files = sorted(files, key=number)
    if hold_out < 0 or hold_out >= len(files):
        raise DataError(folder, f"val_files: {hold_out} files to hold out for validation, but the split holds "
                                f"{len(files)} data_*.h5 files (give 0 to {len(files) - 1})")
    if held_out:
        return files[len(files) - hold_out:] if hold_out else []
    files = files[: len(files) - hold_out]
    besides = f" besides the {hold_out} held out for validation (val_files)" if hold_out else ""
    if first is not None:
        if first < 1:
            raise DataError(folder, f"train_files: the first {first} files asked for, give at least 1")
        if first > len(files):
            raise DataError(folder, f"train_files: the first {first} files asked for, but the split holds only "
                                    f"{len(files)} data_*.h5 files{besides}")
        files = files[:first]
    return files


def open_h5(path: str | os.PathLike) -> h5py.File:
    """Open an HDF5 file read-only; an unreadable, truncated or corrupt file is a DataError naming it."""
    try:
        return h5py.File(path, "r")
    except (OSError, ValueError) as err:
        raise DataError(path, f"not a readable HDF5 file ({err})") from None


def _read_file_meta(path: Path) -> tuple[np.ndarray, bool]:
    """(targets (N, 28) float32, has rgb_hires) of one file, after checking the shapes of its datasets."""
    with open_h5(path) as f:
        for name in ("rgb", "targets"):
            if name not in f:
                raise DataError(path, f"dataset '{name}' missing")
        rgb, targets = f["rgb"], f["targets"]
        if rgb.ndim != 4 or rgb.shape[1:] != IMAGE_SHAPE or rgb.dtype != np.uint8:
            raise DataError(path, f"'rgb' must be uint8 (N, 88, 200, 3), got {rgb.dtype} {rgb.shape}")
        if targets.ndim != 2 or targets.shape[1] < MIN_COLUMNS:
            raise DataError(path, f"'targets' must be (N, >= {MIN_COLUMNS}) columns, got {targets.shape}")
        if targets.shape[0] != rgb.shape[0]:
            raise DataError(path, f"'targets' has {targets.shape[0]} rows but 'rgb' {rgb.shape[0]} frames")
        hires = f.get("rgb_hires")
        if hires is not None and (hires.ndim != 4 or hires.shape[0] != rgb.shape[0] or hires.shape[3] != 3):
            raise DataError(path, f"'rgb_hires' must be (N={rgb.shape[0]}, H, W, 3), got {hires.shape}")
        try:
            table = np.asarray(targets[()], dtype=np.float32)
        except OSError as err:
            raise DataError(path, f"'targets' unreadable ({err})") from None
        return table, hires is not None


def _forward_fill(values: np.ndarray) -> np.ndarray:
    """Replace NaN entries of a 1-D array by the last finite value before them."""
    ok = np.isfinite(values)
    idx = np.where(ok, np.arange(len(values)), 0)
    np.maximum.accumulate(idx, out=idx)
    return np.where(ok[idx], values[idx], np.nan)


def episode_starts(game_time: np.ndarray, position: np.ndarray, gap_factor: float, max_jump: float) -> np.ndarray:
    """(N,) bool: True where a new episode begins (time not increasing, a time gap, or a position jump)."""
    n = len(game_time)
    start = np.zeros(n, dtype=bool)
    if n == 0:
        return start
    start[0] = True
    t = _forward_fill(game_time.astype(np.float64))
    dt = np.diff(t)
    positive = dt[np.isfinite(dt) & (dt > 0)]
    if positive.size:  # a column of zeros (time not recorded) leaves the position alone to decide
        typical = float(np.median(positive))
        start[1:] |= np.isfinite(dt) & ((dt <= 0) | (dt > gap_factor * typical))
    pos = np.stack([_forward_fill(position[:, k].astype(np.float64)) for k in range(2)], axis=1)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    start[1:] |= np.isfinite(step) & (step > max_jump)
    return start


TOWN_ATTR = "town"  # optional file attribute: the town a file was driven in (the synthetic world writes it)


def file_towns(files: Sequence[Path], towns: Mapping[str, str] | None = None) -> list[str | None]:
    """The town of each CIL file: the first `towns` pattern (fnmatch on the file name) it matches, else its
    `town` attribute, else None (the released CoRL2017 files carry none: give `towns` for them); with `towns`
    given, a file that matches no pattern is a DataError naming it."""
    out: list[str | None] = []
    for path in files:
        if towns:
            town = next((t for pattern, t in towns.items() if fnmatch.fnmatchcase(path.name, pattern)), None)
            if town is None:
                raise DataError(path, f"matches none of the town patterns {sorted(towns)}")
        else:
            with open_h5(path) as f:
                value = f.attrs.get(TOWN_ATTR)
            town = value.decode() if isinstance(value, bytes) else None if value is None else str(value)
        out.append(town)
    return out


@dataclass
class CILIndex:
    """Every (file, row) of a split, with the columns the agents and the gaze clips need.

    Arrays have one entry per row of every file, in file order; `valid` marks rows without NaN targets.
    `speed` and the target speed are km/h / 3.6 / speed_factor.
    """

    root: Path
    files: list[Path]
    rows: np.ndarray  # (F,) rows per file
    has_hires: bool  # every file holds rgb_hires
    file: np.ndarray  # (N,) int32 file index
    row: np.ndarray  # (N,) int32 row in that file
    target: np.ndarray  # (N, 4) float32 steer, throttle, brake, speed
    speed: np.ndarray  # (N,) float32
    command: np.ndarray  # (N,) int64 0..4
    episode: np.ndarray  # (N,) int64 episode number
    episode_start: np.ndarray  # (N,) int64 global index of the first row of the row's episode
    valid: np.ndarray  # (N,) bool

    def __len__(self) -> int:
        return len(self.file)

    def file_offset(self, file_index: int) -> int:
        """Global index of the first row of a file."""
        return int(self.rows[:file_index].sum())


def index_split(
    folder: str | os.PathLike, speed_factor: float = 25.0, gap_factor: float = 3.0, max_jump: float = 10.0,
    first_files: int | None = None, hold_out: int = 0, held_out: bool = False,
) -> CILIndex:
    """Scan a CIL split folder once: shapes checked, targets read, episodes found, NaN rows counted and warned;
    `first_files`, `hold_out`, `held_out`: which of the split's files (`split_files`)."""
    if speed_factor <= 0:
        raise ValueError(f"speed_factor: must be > 0, got {speed_factor}")
    files = split_files(folder, first_files, hold_out, held_out)
    tables, hires = [], []
    for path in files:
        table, has = _read_file_meta(path)
        tables.append(table)
        hires.append(has)
    rows = np.array([len(t) for t in tables], dtype=np.int64)
    table = np.concatenate(tables) if tables else np.zeros((0, 28), np.float32)
    file_index = np.repeat(np.arange(len(files), dtype=np.int32), rows)
    row = np.concatenate([np.arange(r, dtype=np.int32) for r in rows])
    valid = np.isfinite(table[:, list(REQUIRED)]).all(axis=1)
    if (~valid).any():
        bad = np.unique(file_index[~valid])
        warnings.warn(
            f"{folder}: {int((~valid).sum())} frames with NaN targets skipped, in {len(bad)} files "
            f"(first: {files[bad[0]].name})",
            stacklevel=2,
        )
    speed = table[:, SPEED_KMH] / 3.6 / speed_factor
    target = np.stack([table[:, STEER], table[:, GAS], table[:, BRAKE], speed], axis=1).astype(np.float32)
    command = np.array([command_from_cil(c) for c in table[:, COMMAND]], dtype=np.int64)
    starts = episode_starts(table[:, GAME_TIME], table[:, [POS_X, POS_Y]], gap_factor, max_jump)
    episode = np.cumsum(starts) - 1
    first = np.flatnonzero(starts)
    return CILIndex(
        root=Path(folder),
        files=files,
        rows=rows,
        has_hires=bool(hires) and all(hires),
        file=file_index,
        row=row,
        target=target,
        speed=speed.astype(np.float32),
        command=command,
        episode=episode.astype(np.int64),
        episode_start=first[episode].astype(np.int64),
        valid=valid,
    )


def row_offsets(dataset: h5py.Dataset, dtype: np.dtype) -> np.ndarray | None:
    """(N,) byte offset in the file of each row of an (N, ...) dataset when every row is stored there as the plain
    bytes of `dtype` (contiguous layout or one unfiltered chunk per row, native byte order), else None."""
    dtype, n = np.dtype(dtype), dataset.shape[0] if dataset.ndim else 0
    if dataset.file.driver != "sec2" or dataset.dtype != dtype or not dtype.isnative or n == 0:
        return None
    plist = dataset.id.get_create_plist()
    if plist.get_nfilters() or plist.get_external_count():
        return None
    row_bytes = int(np.prod(dataset.shape[1:])) * dtype.itemsize
    if plist.get_layout() == h5py.h5d.CONTIGUOUS:
        start = dataset.id.get_offset()
        return None if start is None else start + row_bytes * np.arange(n, dtype=np.int64)
    if plist.get_layout() != h5py.h5d.CHUNKED or dataset.chunks != (1, *dataset.shape[1:]):
        return None
    offsets = np.full(n, -1, dtype=np.int64)  # -1: a chunk not written (fill value)
    for k in range(dataset.id.get_num_chunks()):
        info = dataset.id.get_chunk_info(k)
        if info.size == row_bytes and not info.filter_mask:
            offsets[info.chunk_offset[0]] = info.byte_offset
    return offsets if (offsets >= 0).all() else None


class H5Handles:
    """Lazily opened read-only h5py files, one handle per path and per process (fork- and pickle-safe).

    `read_rows` reads a batch of rows: where `row_offsets` finds them stored as plain bytes, with one pread per
    row into the batch array (checked once per dataset against h5py's read of its first and last rows; ~3x less
    CPU than an h5py read of a row, benchmarks/bench_driving_loader.py), else through h5py.
    """

    def __init__(self) -> None:
        self._files: dict[str, h5py.File] = {}
        self._datasets: dict[tuple[str, str], h5py.Dataset] = {}
        self._raw: dict[tuple[str, str, str], tuple[int, np.ndarray] | None] = {}
        self._fds: dict[str, int] = {}
        self._pid = os.getpid()

    def _this_process(self) -> None:
        if self._pid != os.getpid():  # inherited through a fork: never reuse the parent's handles
            self._files, self._datasets, self._raw, self._fds, self._pid = {}, {}, {}, {}, os.getpid()

    def get(self, path: str | os.PathLike) -> h5py.File:
        """The open handle of `path` in this process."""
        self._this_process()
        key = str(path)
        handle = self._files.get(key)
        if handle is None:
            handle = self._files[key] = open_h5(key)
        return handle

    def dataset(self, path: str | os.PathLike, name: str) -> h5py.Dataset:
        """The dataset `name` of `path` (looked up once per process: h5py's name lookup is not free)."""
        self._this_process()
        key = (str(path), name)
        if key not in self._datasets:
            self._datasets[key] = self.get(path)[name]
        return self._datasets[key]

    def _raw_rows(self, path: str, name: str, dtype: np.dtype) -> tuple[int, np.ndarray] | None:
        """(file descriptor, row offsets) of dataset `name` of `path` read as plain `dtype` bytes, else None."""
        key = (path, name, dtype.str)
        if key not in self._raw:
            dataset = self.dataset(path, name)
            offsets, raw = row_offsets(dataset, dtype), None
            if offsets is not None:
                if path not in self._fds:
                    self._fds[path] = os.open(path, os.O_RDONLY)
                fd, buf = self._fds[path], np.empty(dataset.shape[1:], dtype)
                same = [os.preadv(fd, [buf], int(offsets[r])) == buf.nbytes and buf.tobytes() == dataset[r].tobytes()
                        for r in (0, len(offsets) - 1)]
                raw = (fd, offsets) if all(same) else None
            self._raw[key] = raw
        return self._raw[key]

    def read_rows(self, paths: Sequence[str | os.PathLike], name: str, file: np.ndarray, row: np.ndarray,
                  out: np.ndarray) -> np.ndarray:
        """Row row[j] of dataset `name` of paths[file[j]] into out[j] for every j; out (B, *row shape) C-contiguous.

        Reads go file by file and row by row within a file (sorted), whatever the order of j.
        """
        self._this_process()
        for j in np.lexsort((row, file)):
            path, r = str(paths[file[j]]), int(row[j])
            try:
                raw = self._raw_rows(path, name, out.dtype)
                if raw is None:
                    out[j] = self.dataset(path, name)[r]
                elif os.preadv(raw[0], [out[j]], int(raw[1][r])) != out[j].nbytes:
                    raise OSError("file shorter than its dataset")
            except (OSError, KeyError) as err:
                raise DataError(path, f"'{name}' row {r} unreadable ({err})") from None
        return out

    def close(self) -> None:
        """Close every handle this process opened."""
        if self._pid == os.getpid():
            for handle in self._files.values():
                handle.close()
            for fd in self._fds.values():
                os.close(fd)
        self._files, self._datasets, self._raw, self._fds = {}, {}, {}, {}

    def __getstate__(self) -> dict:
        return {}

    def __setstate__(self, state: dict) -> None:
        self.__init__()


class CILFrames:
    """Lazy image reads from an index: `rgb(i)` (88, 200, 3) uint8, `hires(i)` (Hh, Wh, 3) uint8."""

    def __init__(self, index: CILIndex) -> None:
        self.index = index
        self.handles = H5Handles()

    def _read(self, i: int, name: str) -> np.ndarray:
        path = self.index.files[self.index.file[i]]
        try:
            return self.handles.dataset(path, name)[int(self.index.row[i])]
        except (OSError, KeyError) as err:
            raise DataError(path, f"'{name}' row {int(self.index.row[i])} unreadable ({err})") from None

    def rgb(self, i: int) -> np.ndarray:
        """Frame i of the index from `rgb`, (88, 200, 3) uint8."""
        return self._read(i, "rgb")

    def rgb_batch(self, indices: np.ndarray) -> np.ndarray:
        """Frames `indices` of the index from `rgb`, (B, 88, 200, 3) uint8 in that order (the same as `rgb(i)`)."""
        out = np.empty((len(indices), *IMAGE_SHAPE), np.uint8)
        return self.handles.read_rows(self.index.files, "rgb", self.index.file[indices], self.index.row[indices], out)

    def hires(self, i: int) -> np.ndarray:
        """Frame i from `rgb_hires` when every file has it, else from `rgb`; (H, W, 3) uint8."""
        return self._read(i, "rgb_hires" if self.index.has_hires else "rgb")
