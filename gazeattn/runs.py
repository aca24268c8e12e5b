"""What a run folder holds: the files tasks and callbacks write there, and reports and the pipeline only read.

A run is one folder, `<logs>/<run>` (e.g. `lightning_logs/demo/gaze/rgb_branch`): the logger's `save_dir/name/version`,
tensorboard events, `config.yaml`, `checkpoints/` (`last.ckpt` and the ModelCheckpoint's kept one), and
- `table1_row.csv` / `.md`: a gaze model's Table I row (SaliencyTask, `gazeattn test`) on the data set it was
  trained on; `table1_row.<data set>.csv` / `.md` its row on another data set's test split (`row_suffix`), so
  each test data set keeps its own row;
- `test_scores.npz` (`test_scores.<data set>.npz` beside a suffixed row): each gaze test frame's KLD and CC,
  driving flag, command and (where the data module says) its episode and frame (SaliencyTask, `gazeattn
  test`), what Table I's intervals resample;
- `table2_row.csv` / `.md`: an agent's Table II row (AgentTask, `gazeattn test`);
- `test_frames.npz`: each test frame's task-weighted errors, command and town (AgentTask, `gazeattn test`),
  what the intervals resample;
- `val_curve.csv`: an agent's test-set errors at every validation (the paper's Figure 7);
- `test_examples.h5`: a few test frames with predicted and true maps (SaliencyTestExamples, Figure 5);
- `.done`: the pipeline's marker of a finished fit-and-test, holding the checkpoint it tested.
`config.yaml` (LightningCLI's) is the run's definition: `run_precision` reads the precision it used,
`rerun_config` rebuilds the run from it to test a checkpoint alone, and `config_conflict` names the first key
where other configs define another model or data (`gazeattn test`, and a fit into a folder holding a run).

This module imports nothing of gazeattn's tasks, callbacks or reports, so each of them can import it.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import yaml

from gazeattn.errors import DataError, GazeattnError
from gazeattn.io import atomic_path
from gazeattn.vocab import COMMANDS, NUM_INTENTIONS, TASKS

CHECKPOINTS = "checkpoints"
LAST_CHECKPOINT = "last.ckpt"
DONE = ".done"
TABLE1_ROW = "table1_row.csv"
TABLE2_ROW = "table2_row.csv"
CURVE = "val_curve.csv"
EXAMPLES = "test_examples.h5"
TEST_FRAMES = "test_frames.npz"
TEST_SCORES = "test_scores.npz"
CONFIG = "config.yaml"

# Table I row: (csv column, Markdown header); the first five are the paper's Table I, the rest the other metrics
TABLE1_COLUMNS = (
    ("model", "Network"),
    ("kld", "D_KL all (↓)"),
    ("cc", "CC all (↑)"),
    ("kld_driving", "D_KL driving (↓)"),
    ("cc_driving", "CC driving (↑)"),
    ("nss", "NSS all"),
    ("sim", "SIM all"),
    ("ig", "IG all (bits)"),
    ("auc", "AUC-J all"),
    ("nss_driving", "NSS driving"),
    ("sim_driving", "SIM driving"),
    ("ig_driving", "IG driving (bits)"),
    ("auc_driving", "AUC-J driving"),
    ("frames", "frames"),
    ("driving_frames", "driving frames"),
    ("dataset", "test data"),  # the test split's data set (the cache's readers, GazeDataModule.dataset_name)
)
TABLE1_FIELDS = tuple(name for name, _ in TABLE1_COLUMNS)
TABLE1_COUNTS = ("frames", "driving_frames")
TABLE1_TEXT = ("model", "dataset")  # the fields that are no numbers
# Table II row: the agent, its seed, trained steps and the training frames it sampled (DrivingDataModule's
# train split, `train_files` of it: the study's sizes), the task-weighted errors, the per-task ones, and the
# task-weighted errors of the row's frames of each command (`none` frames count only in the totals; a command
# without frames: an empty cell; rows of older runs have no such columns and read as NaN)
TABLE2_COMMANDS = COMMANDS[:NUM_INTENTIONS]  # follow, left, right, straight
TABLE2_METRICS = ("mse", "mae", *(f"{k}_{t}" for k in ("mse", "mae") for t in TASKS),
                  *(f"{k}_{c}" for k in ("mse", "mae") for c in TABLE2_COMMANDS))
TABLE2_FIELDS = ("agent", "seed", "step", "train_frames", "town", *TABLE2_METRICS)
ALL_TOWNS = "all"  # the town of a Table II row over the whole test split


# --- checkpoints of a run ---------------------------------------------------------------------------------

def checkpoint_of(run_dir: str | Path) -> Path:
    """The checkpoint a finished run is tested and used from: the one its ModelCheckpoint kept besides
    `last.ckpt` (the best by its monitor, e.g. val/kld; or its newest), else `last.ckpt`."""
    ckpts = Path(run_dir) / CHECKPOINTS
    kept = sorted((p for p in ckpts.glob("*.ckpt") if not p.name.startswith("last")),
                  key=lambda p: p.stat().st_mtime)
    if kept:
        return kept[-1]
    if (ckpts / LAST_CHECKPOINT).exists():
        return ckpts / LAST_CHECKPOINT
    raise DataError(ckpts, f"no checkpoint found (has the run {Path(run_dir).name!r} been trained?)")


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint argument as a file: a `.ckpt` (or state-dict) file as it is, a run folder as its `checkpoint_of`."""
    path = Path(path)
    return checkpoint_of(path) if path.is_dir() else path


def run_of_checkpoint(ckpt: str | Path | None) -> Path | None:
    """The run folder of a checkpoint stored as `<run>/checkpoints/<name>.ckpt`, else None."""
    if ckpt is None or str(ckpt) in ("last", "best", "hpc"):
        return None
    ckpt = Path(ckpt)
    return ckpt.parent.parent if ckpt.parent.name == CHECKPOINTS else None


def trainer_run_dir(trainer) -> Path | None:
    """The run folder a Lightning trainer's results go to: the tested checkpoint's run (`<run>/checkpoints/x.ckpt`),
    else the logger's folder. Every rank must call it (the logger's folder is a collective under DDP)."""
    log_dir = trainer.log_dir
    return run_of_checkpoint(getattr(trainer, "ckpt_path", None)) or (Path(log_dir) if log_dir else None)


# --- Table I rows -------------------------------------------------------------------------------------------

def _cell(value: object, count: bool = False) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        return f"{value:.0f}" if count else f"{value:.3f}"
    return str(value) or "n/a"


def table1_markdown(rows: Sequence[Mapping[str, object]]) -> str:
    """Table I rows (dicts over TABLE1_FIELDS) -> a Markdown table, numbers with 3 decimals."""
    lines = ["| " + " | ".join(h for _, h in TABLE1_COLUMNS) + " |", "|" + "---|" * len(TABLE1_COLUMNS)]
    lines += ["| " + " | ".join(_cell(row.get(f, "" if f in TABLE1_TEXT else float("nan")), f in TABLE1_COUNTS)
                                for f in TABLE1_FIELDS) + " |"
              for row in rows]
    return "\n".join(lines) + "\n"


def write_table1_csv(path: Path, rows: Sequence[Mapping[str, object]]) -> None:
    """Table I rows as CSV over TABLE1_FIELDS (missing numbers NaN, a missing data set empty), atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=TABLE1_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "" if k in TABLE1_TEXT else float("nan")) for k in TABLE1_FIELDS})


def row_suffix(dataset: str) -> str:
    """The file-name suffix of a row on another data set: its name with anything but letters, digits and
    `+-_` as `_` ("bdda" -> "bdda"); ValueError for an empty name."""
    suffix = re.sub(r"[^A-Za-z0-9+_-]", "_", dataset)
    if not suffix:
        raise ValueError("dataset: a row's data set needs a name")
    return suffix


def _suffixed(folder: str | Path, name: str, suffix: str | None) -> Path:
    stem, ext = name.split(".")
    return Path(folder) / (name if suffix is None else f"{stem}.{row_suffix(suffix)}.{ext}")


def table1_row_path(folder: str | Path, suffix: str | None = None) -> Path:
    """`folder/table1_row.csv`, or `folder/table1_row.<suffix>.csv` (a row on another data set)."""
    return _suffixed(folder, TABLE1_ROW, suffix)


def test_scores_path(folder: str | Path, suffix: str | None = None) -> Path:
    """`folder/test_scores.npz`, or `folder/test_scores.<suffix>.npz` (the frames of a suffixed row)."""
    return _suffixed(folder, TEST_SCORES, suffix)


def suffix_of_row(row_file: str | Path) -> str | None:
    """The suffix of a Table I row file's name: `table1_row.csv` -> None, `table1_row.bdda.csv` -> "bdda"."""
    middle = Path(row_file).name.removeprefix(TABLE1_ROW.split(".")[0]).removesuffix(".csv")  # "" or ".<suffix>"
    return middle[1:] or None


def write_table1_row(folder: str | Path, row: Mapping[str, object], suffix: str | None = None) -> Path:
    """Write one model's Table I row as `folder/table1_row[.<suffix>].csv` and `.md` (atomically); returns the
    CSV path."""
    path = table1_row_path(folder, suffix)
    write_table1_csv(path, [row])
    with atomic_path(path.with_suffix(".md")) as tmp:
        tmp.write_text(table1_markdown([row]))
    return path


def _rows_in(folder: Path) -> list[Path]:
    """A folder's own row files: `table1_row.csv` first, then the other data sets' by name."""
    own = [folder / TABLE1_ROW] if (folder / TABLE1_ROW).is_file() else []
    return own + sorted(p for p in folder.glob("table1_row.*.csv") if p.is_file())


def table1_row_files(run: Path) -> list[Path]:
    """The Table I row files of a run: the file itself; the run folder's own rows (one per test data set);
    else the rows of the folder below it with the newest row."""
    if run.is_file():
        return [run]
    if not run.is_dir():
        raise DataError(run, "no such run folder or table1_row.csv")
    own = _rows_in(run)
    if own:
        return own
    found = sorted((p for p in run.rglob("table1_row*.csv") if _rows_in(p.parent)), key=lambda p: p.stat().st_mtime)
    if not found:
        raise DataError(run, f"no {TABLE1_ROW} inside (run `gazeattn test` on this model first)")
    return _rows_in(found[-1].parent)


def read_table1_row(path: str | Path) -> dict[str, object]:
    """One row from a `table1_row.csv` (numbers as floats); DataError naming the file and the missing field."""
    path = Path(path)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if len(rows) != 1:
        raise DataError(path, f"expected one data row, found {len(rows)}")
    row = rows[0]
    for field in ("model", "kld", "cc", "kld_driving", "cc_driving"):
        if field not in row:
            raise DataError(path, f"missing column {field!r}")
    out: dict[str, object] = {"model": row["model"], "dataset": row.get("dataset") or ""}  # older rows: none
    for field in (f for f in TABLE1_FIELDS if f not in TABLE1_TEXT):
        try:
            out[field] = float(row.get(field) or "nan")
        except ValueError:
            raise DataError(path, f"column {field!r} is not a number: {row[field]!r}") from None
    return out


# --- Table II rows ------------------------------------------------------------------------------------------

def _fmt(value: object) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


def _csv_cell(value: object) -> object:
    return "" if isinstance(value, float) and math.isnan(value) else value  # NaN (no frames): an empty cell


def write_table2_row(folder: str | Path, rows: Mapping[str, object] | Sequence[Mapping[str, object]]) -> Path:
    """Write one run's rows (agent, seed, step, train_frames, town, mse, mae, per-task and per-command errors: the
    whole test split, town "all", then one per town where known) as `table2_row.csv` and `.md` (NaN or a missing
    value: an empty CSV cell)."""
    folder = Path(folder)
    rows = [rows] if isinstance(rows, Mapping) else list(rows)
    with atomic_path(folder / TABLE2_ROW) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=TABLE2_FIELDS)
        writer.writeheader()
        writer.writerows({k: _csv_cell(row.get(k, ALL_TOWNS if k == "town" else "")) for k in TABLE2_FIELDS}
                         for row in rows)
    head = ("agent", "seed", "step", "town", "mse", "mae")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
             *("| " + " | ".join(_fmt(row.get(k, ALL_TOWNS if k == "town" else "")) for k in head) + " |"
               for row in rows)]
    with atomic_path(folder / "table2_row.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return folder / TABLE2_ROW


def read_table2_rows(path: Path) -> list[dict[str, object]]:
    """The rows of a table2_row.csv, numbers as floats (train_frames and the metrics a row lacks, an older run's:
    NaN); DataError naming the file and the bad field."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for row in rows:
        for field in ("agent", "seed", "mse", "mae"):
            if field not in row:
                raise DataError(path, f"missing column {field!r}")
        parsed: dict[str, object] = {"agent": row["agent"], "seed": row["seed"], "step": row.get("step", ""),
                                     "town": row.get("town") or ALL_TOWNS}
        for field in ("train_frames", *TABLE2_METRICS):
            try:
                parsed[field] = float(row.get(field) or "nan")
            except ValueError:
                raise DataError(path, f"column {field!r} is not a number: {row[field]!r}") from None
        out.append(parsed)
    return out


# --- the test frames -----------------------------------------------------------------------------------------

def write_test_frames(folder: str | Path, frames: Mapping[str, np.ndarray], towns: Sequence[str]) -> Path:
    """Write an agent's test frames as `folder/test_frames.npz` (compressed, atomically): `ae`, `se` (N,) float64
    (each frame's task-weighted absolute and squared error: their means are the row's mae and mse), `command`
    (N,) int64 (gazeattn.vocab.COMMANDS), `town` (N,) int64 (an index into `towns`; -1: unknown), `towns` (T,) str."""
    path = Path(folder) / TEST_FRAMES
    arrays = {"ae": np.asarray(frames["ae"], np.float64), "se": np.asarray(frames["se"], np.float64),
              "command": np.asarray(frames["command"], np.int64), "town": np.asarray(frames["town"], np.int64),
              "towns": np.asarray(list(towns), dtype=str)}
    return _write_npz(path, arrays)


def read_test_frames(run: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a run's test_frames.npz (see `write_test_frames`); DataError if the run has none."""
    return _read_npz(Path(run) / TEST_FRAMES, "agent")


def write_test_scores(folder: str | Path, scores: Mapping[str, np.ndarray], episodes: Sequence[str] = (),
                      suffix: str | None = None) -> Path:
    """Write a gaze model's test frames as `folder/test_scores[.<suffix>].npz` (the frames of the Table I row of
    that suffix; compressed, atomically): `kld`, `cc` (N,) float64 (each frame's scores: their means are the
    row's all-frame KLD and CC, those of the driving frames its driving ones), `driving` (N,) bool, `command`
    (N,) int64, `episode` (N,) int64 (an index into `episodes` (E,) str; -1: unknown) and `frame` (N,) int64
    (the frame's index in its episode; -1: unknown)."""
    path = test_scores_path(folder, suffix)
    n = len(scores["kld"])
    unknown = np.full(n, -1, np.int64)
    arrays = {"kld": np.asarray(scores["kld"], np.float64), "cc": np.asarray(scores["cc"], np.float64),
              "driving": np.asarray(scores["driving"], bool), "command": np.asarray(scores["command"], np.int64),
              "episode": np.asarray(scores.get("episode", unknown), np.int64),
              "frame": np.asarray(scores.get("frame", unknown), np.int64),
              "episodes": np.asarray(list(episodes), dtype=str)}
    return _write_npz(path, arrays)


def read_test_scores(run: str | Path, suffix: str | None = None) -> dict[str, np.ndarray]:
    """The arrays of a gaze run's test_scores[.<suffix>].npz (see `write_test_scores`); DataError if it has none."""
    return _read_npz(test_scores_path(run, suffix), "gaze model")


def _write_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """`arrays` as a compressed npz at `path`, written atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return path


def _read_npz(path: Path, model: str) -> dict[str, np.ndarray]:
    """The arrays of a run's npz (plain arrays, no pickles); DataError naming what to run if it is missing."""
    if not path.is_file():
        raise DataError(path, f"missing: run `gazeattn test` on this {model} first")
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


# --- the run's configuration --------------------------------------------------------------------------------

SEED = "{seed}"  # in a logger's version (agents/raw/seed{seed}): the run's seed_everything

# The keys of a run's `model` and `data` sections that say where its frames are read from, which of them and how
# they are batched, not what the model is or what it sees (matched by any part of the key below the section). A
# test, validate or predict of a run may give its own: another data set's cache, another split, a batch size,
# branch checkpoints (the tested checkpoint's weights replace theirs); every other key must be the run's.
TEST_FREE_KEYS = frozenset({
    "root", "cache", "attention_root", "checkpoint", "checkpoints",  # where (data, branch weights)
    "train", "val", "test", "train_split", "val_split", "test_split", "train_files", "val_files", "towns", "eval_stride",  # which
    "batch_size", "num_workers", "convert_on", "augment", "flip",  # how (augment, flip: training only)
})
# What a fit resumed into a run folder may change of the run's model and data: how batches are loaded, not what
# they hold (both give the same batches: docs/reliability.md).
FIT_FREE_KEYS = frozenset({"num_workers", "convert_on"})
# The trainer keys of a run's config that belong to the machine it trained on: a run rebuilt from its config
# (`gazeattn test --ckpt_path RUN/checkpoints/x.ckpt`) takes the testing machine's (Lightning's defaults and
# gazeattn.precision's choice), unless given.
MACHINE_KEYS = ("accelerator", "strategy", "devices", "num_nodes", "precision")


def run_config(run: str | Path) -> dict | None:
    """A run's config.yaml (what LightningCLI saved) as a dict; None where the run has none; DataError where it
    is no YAML mapping."""
    path = Path(run) / CONFIG
    if not path.is_file():
        return None
    try:
        config = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise DataError(path, f"not YAML ({err})") from None
    if not isinstance(config, dict):
        raise DataError(path, "not a LightningCLI config (no mapping)")
    return config


def run_val_files(run: str | Path) -> int:
    """How many of the training split's last files a run held out for validation (its data's `val_files`; 0
    where its config has none)."""
    config = run_config(run) or {}
    data = config.get("data") or {}
    args = data.get("init_args") or {} if isinstance(data, dict) else {}
    return int(args.get("val_files") or 0)


def run_precision(run: str | Path) -> str | None:
    """The trainer precision in a run's config.yaml (what LightningCLI saved: gazeattn.precision's choice where
    it was unset); None where the run has no config.yaml or it names none."""
    config = run_config(run) or {}
    trainer = config.get("trainer")
    precision = trainer.get("precision") if isinstance(trainer, dict) else None
    return None if precision is None else str(precision)


def fill_seed(version: str, seed: object) -> str:
    """A logger version with its `{seed}` filled from seed_everything (`agents/raw/seed{seed}`, 2 ->
    `agents/raw/seed2`); GazeattnError where it holds one and the run has no seed."""
    if SEED not in version:
        return version
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise GazeattnError(f"trainer.logger.init_args.version: {version!r} names the run's seed, but seed_everything "
                            f"is {seed!r}: give --seed_everything N")
    return version.replace(SEED, str(seed))


def rerun_config(run: str | Path) -> dict:
    """The config a run is rebuilt from to test its checkpoints: its config.yaml, less the trainer's machine keys
    (MACHINE_KEYS), its logger writing into the run folder wherever the run now lies; DataError without one."""
    run = Path(run)
    config = run_config(run)
    if config is None:
        raise DataError(run / CONFIG, "missing: a checkpoint is tested alone only beside its run's config.yaml "
                                      "(LightningCLI's); give the fit's --config files")
    trainer = config.get("trainer")
    if isinstance(trainer, dict):
        for key in MACHINE_KEYS:
            trainer.pop(key, None)
        logger = trainer.get("logger")
        args = logger.get("init_args") if isinstance(logger, dict) else None
        if isinstance(args, dict) and "save_dir" in args:
            args.update(_logger_folder(run, args.get("name"), args.get("version")))
    return config


def _logger_folder(run: Path, name: object, version: object) -> dict[str, str]:
    """save_dir, name and version of a logger whose folder is `run`: the run's own name and version where its
    path ends in them (a run moved with its log root), else the run's parent and name."""
    tail = Path(str(name or ""), str(version or "")).parts
    parts = run.parts
    if isinstance(version, str) and version and len(parts) > len(tail) and parts[len(parts) - len(tail):] == tail:
        return {"save_dir": str(Path(*parts[:len(parts) - len(tail)]))}
    return {"save_dir": str(run.parent), "name": "", "version": run.name}


def config_conflict(saved: Mapping, given: Mapping, free: frozenset[str] = TEST_FREE_KEYS,
                    sections: Sequence[str] = ("model", "data")) -> tuple[str, object, object] | None:
    """The first key of `sections` (top-level keys, e.g. model, data, seed_everything; dotted below them, e.g.
    `data.init_args.input`) where `given` (a config as YAML holds it)
    differs from a run's `saved` config, with the saved and the given value; None where they agree. Keys with a
    part in `free`, and keys `given` lacks, are not compared; lists are compared whole."""
    for section in sections:
        if section not in saved or section not in given:
            continue
        found = _first_difference(saved[section], given[section], section, free)
        if found is not None:
            return found
    return None


_MISSING = object()


def _first_difference(saved: object, given: object, key: str, free: frozenset[str]) -> tuple[str, object, object] | None:
    if isinstance(saved, Mapping) and isinstance(given, Mapping):
        for name, value in saved.items():  # in the saved order: a class_path before its init_args
            if str(name) in free:
                continue
            found = _first_difference(value, given.get(name, _MISSING), f"{key}.{name}", free)
            if found is not None:
                return found
        return None
    if given is _MISSING or saved == given:
        return None
    return key, saved, given


# --- the validation curve -----------------------------------------------------------------------------------

def write_curve_point(path: Path, step: int, results: Mapping[str, float]) -> None:
    """Add the validation results at `step` to the curve CSV (atomically); rows from `step` on are
    replaced, so a run resumed from an earlier checkpoint leaves no duplicate or stale points."""
    rows = []
    if path.exists():
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if int(r["step"]) < step]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["step", *results])
        writer.writeheader()
        writer.writerows([*rows, {"step": step, **results}])


def read_curve(run: Path, column: str) -> list[tuple[int, float]]:
    """(step, value) of one column of an agent run's validation curve (the newest value wins per step)."""
    path = Path(run) / CURVE
    if not path.is_file():
        raise DataError(path, "missing: the agent run logged no validation")
    points: dict[int, float] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if column not in row:
                raise DataError(path, f"missing column {column!r}")
            points[int(row["step"])] = float(row[column])
    return sorted(points.items())
