"""Shipped rows: exactly what a report reads, in a folder of their own, so that `gazeattn report` and `gazeattn
study-report` write their tables and text again byte for byte in a clone with no runs and no data.

`--rows_out <folder>` of either command writes the rows while it writes the report, so they are what that report
read, and the strings of its text that say where it was written (the episodes' path, the video links, the CPU)
are kept as written; `--rows <folder>` reads them in place of `--logs` and `--cil_root`. The folder mirrors the
logs tree:

    rows.json                        the command and its arguments, the CPU and the drive's strings
    <agent run>/table2_row.csv       as `gazeattn test` wrote it
    <agent run>/test_frames.npz      each test frame's errors (compressed): what the intervals resample
    <agent run>/val_curve.csv        Figure 7's curve
    <agent run>/config.yaml          the run's trainer.precision and data.init_args.val_files alone
    <gaze run>/table1_row[.<data set>].csv and test_scores[.<data set>].npz
    <drive run>/episodes.jsonl.gz    the drive's episode lines (gzip)
    blind/<size>/table2_row.csv      Table II's image-blind rows, fit on the size's training files
    blind/<size>/floor.json          their fit (files held out, speed factor), the curves' split and its floor
    attribution/attribution.md       `gazeattn attribution`'s table

(<size>: `files<N>` for a study's size, `all_files` for the whole training split.) No frame is in the rows: from
rows, Figure 4 (a masked frame of the data) and Figure 5 (the gaze run's test examples) are not drawn, and the
videos and the attribution figure are not there; the report links them as it did (a shipped report ships those
files beside it). Every other figure is drawn again from the rows.
"""

from __future__ import annotations

import gzip
import json
import os
import shutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from gazeattn import ownership
from gazeattn.driving.drive import EPISODES, VIDEOS
from gazeattn.errors import DataError, GazeattnError
from gazeattn.io import atomic_path
from gazeattn.reports import table3
from gazeattn.reports.learning import CurveSplit, curve_split
from gazeattn.reports.table2 import blind_table_rows
from gazeattn.runs import (
    CONFIG,
    CURVE,
    TABLE2_ROW,
    TEST_FRAMES,
    read_table2_rows,
    run_precision,
    run_val_files,
    suffix_of_row,
    table1_row_files,
    test_scores_path,
    write_table2_row,
)

__all__ = ["MANIFEST", "Drive", "DriveNames", "Inputs", "check_rows_out", "start_report", "write_rows"]

MANIFEST = "rows.json"
EPISODES_GZ = EPISODES + ".gz"  # the drive's episode lines, gzipped (a 2,900-episode drive: 1.8 MB, 53 KB)
BLIND = "blind"
FLOOR = "floor.json"
ATTRIBUTION = "attribution"


def size_folder(train_files: int | None) -> str:
    """The folder of a size's image-blind rows under `blind/`: 'files15', or 'all_files' (the whole split)."""
    return "all_files" if train_files is None else f"files{train_files}"


@dataclass(frozen=True)
class DriveNames:
    """How the report names a drive: its episodes file and the links to its videos, relative to the report."""

    episodes: str
    links: tuple[str, ...]

    @classmethod
    def of(cls, drive: Path, out: Path) -> DriveNames:
        """The names of the drive folder `drive` as a report in `out` gives them."""
        videos = sorted((drive / VIDEOS).glob("*.mp4"))
        return cls(str(drive / EPISODES), tuple(f"[{v.stem}]({os.path.relpath(v, out)})" for v in videos))


@dataclass(frozen=True)
class Drive:
    """A drive as a report reads it: its folder, how the report names it, its episode lines."""

    folder: Path
    names: DriveNames
    lines: list[dict]


@dataclass(frozen=True)
class Floor:
    """One size's image-blind rows of Table II and the curves' split, with what they were fit with."""

    rows: list[dict[str, object]]
    hold_out: int
    speed_factor: float
    curves: CurveSplit


def _plain(value: object) -> object:
    """A value as JSON holds it (tuples as lists, paths as strings): what two sets of arguments are compared on."""
    return json.loads(json.dumps(value, default=str))


@dataclass
class Inputs:
    """Where a report reads: a pipeline's runs (`logs`) and the CoRL2017 data (`cil_root`), or a rows folder
    (`manifest` read from it, `logs` then the rows). `floors` keeps what each size's floor was, for `write_rows`."""

    logs: Path
    cil_root: Path | None
    manifest: dict | None = None
    floors: dict[int | None, Floor] = field(default_factory=dict)
    _blind: dict[int | None, list[dict[str, object]]] = field(default_factory=dict)

    @classmethod
    def open(cls, logs: str | Path, cil_root: str | Path | None, rows: str | Path | None, command: str,
             args: Mapping[str, object]) -> Inputs:
        """The runs and the data, or (`rows` given) a rows folder that `command` wrote with the same `args`."""
        if rows is None:
            return cls(Path(logs), None if cil_root is None else Path(cil_root))
        rows = Path(rows)
        path = rows / MANIFEST
        if not path.is_file():
            raise DataError(path, "missing: not a rows folder (`--rows_out` of the report writes one)")
        try:
            manifest = json.loads(path.read_text())
        except ValueError as err:
            raise DataError(path, f"not JSON ({err})") from None
        if manifest.get("command") != command:
            raise DataError(path, f"command: written by {manifest.get('command')!r}, read by {command!r}")
        written = manifest.get("args", {})
        for key, value in _plain(dict(args)).items():
            if written.get(key, value) != value:
                raise DataError(path, f"args.{key}: the rows are of {written[key]!r}, this report asks for "
                                      f"{value!r} (give the arguments the rows were written with)")
        return cls(rows, None, manifest)

    @property
    def shipped(self) -> bool:
        """True when reading a rows folder."""
        return self.manifest is not None

    def _shipped_floor(self, train_files: int | None, hold_out: int, speed_factor: float) -> tuple[Path, dict]:
        """A size's folder under `blind/` and its floor.json, checked against the fit the runs ask for."""
        folder = self.logs / BLIND / size_folder(train_files)
        path = folder / FLOOR
        if not path.is_file():
            raise DataError(path, "missing: the rows hold no image-blind floor of this size")
        meta = json.loads(path.read_text())
        for key, value in (("hold_out", hold_out), ("speed_factor", speed_factor)):
            if meta.get(key) != value:
                raise DataError(path, f"{key}: the floor was fit with {meta.get(key)!r}, the runs ask for {value!r}")
        return folder, meta

    def blind_rows(self, train_files: int | None, hold_out: int, speed_factor: float) -> list[dict[str, object]]:
        """Table II's image-blind rows of a size (fit on the first `train_files` training files, the last
        `hold_out` of the split held out): from the data, or as the rows hold them."""
        if self.shipped:
            return read_table2_rows(self._shipped_floor(train_files, hold_out, speed_factor)[0] / TABLE2_ROW)
        rows = blind_table_rows(self._cil_root(), speed_factor, train_files, hold_out)
        self._blind[train_files] = rows
        return rows

    def curves(self, train_files: int | None, hold_out: int, test_floor: Mapping[str, float],
               speed_factor: float) -> CurveSplit:
        """The split of a size's validation curves and its image-blind floor (Table II's `test_floor` where no
        file was held out): from the data (kept with the size's blind rows for `write_rows`), or from the rows."""
        if self.shipped:
            c = self._shipped_floor(train_files, hold_out, speed_factor)[1]["curves"]
            return CurveSplit(c["words"], c["split"], c["floor"])
        on = curve_split(self._cil_root(), hold_out, test_floor, speed_factor, train_files)
        self.floors[train_files] = Floor(self._blind[train_files], hold_out, speed_factor, on)
        return on

    def _cil_root(self) -> Path:
        if self.cil_root is None:
            raise DataError("cil_root", "give the CoRL2017 folder the agents trained on (or --rows)")
        return self.cil_root

    def cpu(self, here: str) -> str:
        """The CPU the report names: the rows' (the machine that wrote them), else `here`."""
        return str(self.manifest["cpu"]) if self.shipped else here

    def drive(self, drive_run: str, out: Path) -> Drive:
        """A drive's episodes and how the report names them (from the rows: as the report that wrote them)."""
        folder = self.logs / drive_run
        if not self.shipped:
            return Drive(folder, DriveNames.of(folder, out), table3.collect([folder]))
        names = self.manifest.get("drive")
        if not names:
            raise DataError(self.logs / MANIFEST, "drive: the rows hold no drive (give drive_run null)")
        path = folder / EPISODES_GZ
        if not path.is_file():
            raise DataError(path, "missing: the rows hold no episodes of this drive")
        with gzip.open(path, "rb") as f:
            lines = [json.loads(line) for line in f.read().splitlines() if line.strip()]
        return Drive(folder, DriveNames(names["episodes"], tuple(names["links"])), lines)

    def attribution(self, folder: Path) -> Path:
        """Where the attribution table is read: `folder`, or the rows' copy."""
        return self.logs / ATTRIBUTION if self.shipped else folder


def _relative(path: Path, logs: Path) -> Path:
    try:
        return path.relative_to(logs)
    except ValueError:
        raise DataError(path, f"lies outside {logs}: the rows mirror the logs tree, so ship runs from under it") from None


def _copy(source: Path, logs: Path, dest: Path) -> None:
    target = dest / _relative(source, logs)
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)


def _agent_files(run: Path, logs: Path, dest: Path) -> None:
    """An agent run's row, test frames (compressed again), curve and trimmed config into `dest`."""
    rows = sorted(run.rglob(TABLE2_ROW)) if run.is_dir() else []
    if len(rows) != 1:
        raise DataError(run, f"holds {len(rows)} {TABLE2_ROW}: the rows keep one run per folder")
    _copy(rows[0], logs, dest)
    frames = rows[0].parent / TEST_FRAMES
    if frames.is_file():
        target = dest / _relative(frames, logs)
        with np.load(frames, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
        with atomic_path(target) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    if (run / CURVE).is_file():
        _copy(run / CURVE, logs, dest)
    for folder in dict.fromkeys((run, rows[0].parent)):  # machine_section reads the run's, held_out_files the row's
        config = _trimmed_config(folder)
        if config:
            target = dest / _relative(folder, logs) / CONFIG
            with atomic_path(target) as tmp:
                tmp.write_text(yaml.safe_dump(config, sort_keys=True))


def _trimmed_config(run: Path) -> dict[str, object]:
    """What the reports read of a run's config.yaml: trainer.precision and data.init_args.val_files (where set)."""
    config: dict[str, object] = {}
    precision = run_precision(run)
    if precision is not None:
        config["trainer"] = {"precision": precision}
    held = run_val_files(run)
    if held:
        config["data"] = {"init_args": {"val_files": held}}
    return config


def _gaze_files(run: Path, logs: Path, dest: Path) -> None:
    """A gaze run's Table I rows and their test scores into `dest`."""
    for row in table1_row_files(run):
        _copy(row, logs, dest)
        scores = test_scores_path(row.parent, suffix_of_row(row))
        if scores.is_file():
            _copy(scores, logs, dest)


def _floor_files(floors: Mapping[int | None, Floor], dest: Path) -> None:
    for train_files, floor in floors.items():
        folder = dest / BLIND / size_folder(train_files)
        write_table2_row(folder, floor.rows)
        (folder / "table2_row.md").unlink()  # the CSV alone is read
        c = floor.curves
        meta = {"train_files": train_files, "hold_out": floor.hold_out, "speed_factor": floor.speed_factor,
                "curves": {"words": c.words, "split": c.split, "floor": dict(c.floor)}}
        (folder / FLOOR).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")


def start_report(out: str | Path, logs: str | Path, cil_root: str | Path | None, rows: str | Path | None,
                 rows_out: str | Path | None, what: str, args: Mapping[str, object]) -> tuple[Inputs, Path | None]:
    """A report's start: its folder claimed, where its rows go checked (none when it is written from rows: it has
    nothing to add to them, a config's rows_out is for runs), and what it reads opened."""
    ownership.claim(out, what)
    if rows is not None:
        rows_out = None
    if rows_out is not None:
        check_rows_out(rows_out, what)
    return Inputs.open(logs, cil_root, rows, what, args), None if rows_out is None else Path(rows_out)


def check_rows_out(dest: str | Path, what: str) -> None:
    """Refuse (one line) a rows folder `what` may not write: a folder of the user's (`ownership.check_claim`), or
    one of gazeattn's holding anything but earlier rows (a report's folder, say), which the export would replace."""
    dest = Path(dest)
    ownership.check_claim(dest, what)
    if dest.is_dir() and not (dest / MANIFEST).is_file() and any(p.name != ownership.MARKER for p in dest.iterdir()):
        raise GazeattnError(f"{dest}: rows_out holds files that are no report's rows (no {MANIFEST}), and the rows "
                            "replace the whole folder: give a new or empty folder")


def write_rows(dest: str | Path, inputs: Inputs, command: str, args: Mapping[str, object], agent_runs: Iterable[Path],
               gaze_runs: Sequence[Path], cpu: str, drive: Drive | None = None,
               attribution: Path | None = None) -> Path:
    """Write the rows of a report `command` (its `args`) read from `inputs` (the runs and the data) as `dest`: a
    temporary folder beside it, swapped in once whole (a previous export there goes then)."""
    if inputs.shipped:
        raise DataError(dest, "rows_out: the rows are written from the runs, not from other rows")
    dest, logs = Path(dest), inputs.logs
    check_rows_out(dest, command)
    old = dest.with_name(f".{dest.name}.{os.getpid()}.old")
    with atomic_path(dest) as tmp:
        ownership.claim(tmp, command)
        for run in agent_runs:
            _agent_files(run, logs, tmp)
        for run in gaze_runs:
            _gaze_files(run, logs, tmp)
        if drive is not None:
            target = tmp / _relative(drive.folder, logs) / EPISODES_GZ
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "wb") as f, gzip.GzipFile(filename="", mode="wb", fileobj=f, mtime=0) as g:
                g.write("".join(json.dumps(line) + "\n" for line in drive.lines).encode())
        if attribution is not None:
            target = tmp / ATTRIBUTION / "attribution.md"
            target.parent.mkdir(parents=True)
            shutil.copyfile(attribution / "attribution.md", target)
        _floor_files(inputs.floors, tmp)
        manifest = {"command": command, "logs": str(logs), "cpu": cpu, "args": _plain(dict(args)),
                    "drive": None if drive is None else {"episodes": drive.names.episodes,
                                                         "links": list(drive.names.links)}}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
        if dest.exists():  # earlier rows, or a folder holding only the marker (check_rows_out)
            os.replace(dest, old)
    shutil.rmtree(old, ignore_errors=True)
    return dest
