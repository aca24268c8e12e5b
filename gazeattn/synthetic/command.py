"""`gazeattn synth`: write gaze recordings and CoRL2017 CIL files from the synthetic world.

Outputs: `<out>/recordings/<prefix>_eNN/` and `<out>/corl2017/{SeqTrain,SeqVal}/data_XXXXX.h5`. Each recording
folder and each h5 file is written atomically; a rerun skips what is already complete. Same seed, same bytes.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from gazeattn.ownership import claim
from gazeattn.synthetic.config import CilSpec, Mount, Population, RecordingSpec, SynthConfig
from gazeattn.synthetic.confound import Confound
from gazeattn.synthetic.episodes import cil_stream, record_episode, recording_rows
from gazeattn.synthetic.writers import recording_done, write_cil_file, write_recording
from gazeattn.workers import available_cores, die_with_parent

__all__ = ["synth", "generate", "plan_units"]

SPLITS = ("SeqTrain", "SeqVal")


@dataclass
class _Recording:
    name: str
    town: str
    subject: str
    weather: str
    red_start: bool = False

    def frames(self, cfg: SynthConfig) -> int:
        return cfg.recordings.frames

    def paths(self, out: Path) -> list[Path]:
        return [out / "recordings" / self.name]


@dataclass
class _CilChunk:
    split: str
    key: str
    town: str
    first_file: int
    files: int

    def frames(self, cfg: SynthConfig) -> int:
        return self.files * cfg.cil.frames_per_file

    def paths(self, out: Path) -> list[Path]:
        return [out / "corl2017" / self.split / f"data_{self.first_file + k:05d}.h5" for k in range(self.files)]


def red_starts(k: int, share: float) -> bool:
    """Whether episode k of a set begins at a red light: `share` of every set, evenly spread (k = 1, 4, 7, ...
    at 0.3; 1 of 4, 2 of 8, 5 of 16)."""
    return math.floor((k + 1) * share + 0.5) > math.floor(k * share + 0.5)


def plan_units(cfg: SynthConfig) -> list[_Recording | _CilChunk]:
    """The units of work of a config, in a fixed order: recording episodes, then CIL chunks of files."""
    units: list[_Recording | _CilChunk] = []
    if cfg.recordings is not None:
        weathers = cfg.recordings.weathers
        for si, s in enumerate(cfg.recordings.sets):
            for k in range(s.episodes):
                weather = weathers[(si + k) % len(weathers)]
                red = red_starts(k, cfg.recordings.red_start)
                units.append(_Recording(f"{s.prefix}_e{k:02d}", s.town, s.subject, weather, red))
    if cfg.cil is not None:
        for split, sets in zip(SPLITS, (cfg.cil.train, cfg.cil.val), strict=True):
            first = 0
            for si, s in enumerate(sets):
                for c0 in range(0, s.files, cfg.cil.chunk_files):
                    n = min(cfg.cil.chunk_files, s.files - c0)
                    units.append(_CilChunk(split, f"{split}/{si}/{c0}", s.town, first + c0, n))
                first += s.files
    return units


def _run_unit(unit: _Recording | _CilChunk, cfg: SynthConfig) -> tuple[int, int]:
    """Write one unit's missing outputs; (outputs written, frames rendered)."""
    out = Path(cfg.out)
    if isinstance(unit, _Recording):
        folder = out / "recordings" / unit.name
        if recording_done(folder):
            return 0, 0
        if folder.exists():
            shutil.rmtree(folder)
        spec = cfg.recordings
        meta = {"fps": spec.fps, "width": spec.width, "height": spec.height, "fov": spec.fov, "town": unit.town,
                "weather": unit.weather, "subject": unit.subject}
        frames = record_episode(unit.name, unit.town, unit.weather, spec, cfg.mount, cfg.population, cfg.seed,
                                red_start=unit.red_start, confound=cfg.confound)
        n = write_recording(folder, meta, recording_rows(frames, spec.fps))
        return 1, n
    paths = unit.paths(out)
    missing = [p for p in paths if not p.is_file()]
    if not missing:
        return 0, 0
    per = cfg.cil.frames_per_file
    rgb, hires, targets = [], [], []
    written = 0
    for img, img_hi, row in cil_stream(unit.key, unit.town, cfg.cil, cfg.mount, cfg.population, cfg.seed,
                                       unit.files * per, cfg.confound):
        rgb.append(img)
        hires.append(img_hi)
        targets.append(row)
        if len(rgb) == per:
            path = paths[written]
            if not path.is_file():
                write_cil_file(path, np.stack(rgb), np.stack(targets).astype(np.float32), np.stack(hires), unit.town)
            written += 1
            rgb, hires, targets = [], [], []
    return len(missing), unit.files * per


def generate(cfg: SynthConfig, progress: bool = True) -> dict:
    """Write everything `cfg` asks for under cfg.out (skipping complete outputs); a summary dict."""
    cfg.check()
    units = plan_units(cfg)
    out = claim(cfg.out, "synth")  # never beside a data set of the user's: only a new, empty or gazeattn's folder
    todo = [u for u in units if not all(p.is_dir() and recording_done(p) or p.is_file() for p in u.paths(out))]
    total = sum(u.frames(cfg) for u in todo)
    start = time.perf_counter()
    written = rendered = 0
    with tqdm(total=total, unit="frame", desc="synth", disable=not progress or not todo) as bar:
        workers = min(cfg.workers, available_cores())  # results do not depend on it: each unit is seeded alone
        if workers == 1 or len(todo) <= 1:
            for u in todo:
                w, n = _run_unit(u, cfg)
                written, rendered = written + w, rendered + n
                bar.update(u.frames(cfg))
        else:
            # fork where there is one: no __main__ guard needed in callers' scripts; the workers share no state
            methods = multiprocessing.get_all_start_methods()
            ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
            with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=die_with_parent,
                                        initargs=(os.getpid(),)) as pool:  # no worker writes on after a kill
                futures = {pool.submit(_run_unit, u, cfg): u for u in todo}
                for fut in cf.as_completed(futures):
                    w, n = fut.result()
                    written, rendered = written + w, rendered + n
                    bar.update(futures[fut].frames(cfg))
    seconds = time.perf_counter() - start
    summary = {
        "out": str(out),
        "units": len(units),
        "skipped_units": len(units) - len(todo),
        "outputs_written": written,
        "frames": rendered,
        "seconds": round(seconds, 2),
    }
    if progress:
        tqdm.write(f"synth: {written} outputs ({rendered} frames) in {seconds:.1f} s under {out}; "
                   f"{summary['skipped_units']} of {len(units)} units already complete")
    return summary


def synth(
    out: str = "data/synth",
    seed: int = 0,
    workers: int = 1,
    mount: Mount | None = None,
    population: Population | None = None,
    recordings: RecordingSpec | None = None,
    cil: CilSpec | None = None,
    confound: Confound | None = None,
) -> dict:
    """Generate the synthetic world's gaze recordings and CoRL2017 CIL files (see docs/formats.md).

    Args:
        out: output folder (recordings/ and corl2017/ are written under it).
        seed: everything is a function of the seed: the same seed gives the same bytes.
        workers: processes generating episodes in parallel.
        mount: the roof camera on the vehicle (shared by recordings and CIL data).
        population: other vehicles and pedestrians per episode.
        recordings: gaze recordings to write (omit for none).
        cil: CIL HDF5 files to write (omit for none).
        confound: the previous action drawn in a patch on every frame (docs/confound.md; omit for none).
    """
    cfg = SynthConfig(out=out, seed=seed, workers=workers, mount=mount or Mount(), population=population or Population(),
                      recordings=recordings, cil=cil, confound=confound or Confound())
    return generate(cfg)

