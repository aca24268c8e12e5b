"""Tiny runs of both tasks for the reliability tests: data, CLI arguments, a callback that stalls a run to be killed."""

from __future__ import annotations

import csv
import json
import os
import signal
import time
from pathlib import Path

import torch
from config_helpers import fit_configs
from driving_helpers import write_cil_root
from gaze_data_helpers import write_dreyeve
from lightning.pytorch import Callback

from gazeattn.data.prepare import prepare
from gazeattn.job_process import Job
from gazeattn.workers import job_env

ROOT = Path(__file__).resolve().parents[1]
QUIET = ["--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false"]


def _env() -> dict[str, str]:
    """A subprocess's environment: tests/ importable, one torch thread as in this process (tests/conftest.py),
    so that its sums run in the same order and its numbers equal this process's."""
    threads = str(torch.get_num_threads())
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)]), "OMP_NUM_THREADS": threads}


def gazeattn_job(command: str, args: list[str], log: Path) -> Job:
    """`gazeattn <command> *args` as a process of its own, forked from the fork server the pipeline's jobs come
    from (gazeattn.job_process: torch and Lightning imported once, not once per process), in the repository
    root, with this process's one torch thread; its output in `log`."""
    env = job_env(sorted(os.sched_getaffinity(0)), os.getpid(), threads=torch.get_num_threads())
    return Job([command, *args], log, {**env, "PYTHONPATH": _env()["PYTHONPATH"]}, cwd=str(ROOT))


def checkpoints(every: int) -> list[str]:
    """Only a ModelCheckpoint every `every` steps, keeping all of them and last.ckpt."""
    ckpt = {"every_n_train_steps": every, "save_last": True, "save_top_k": -1}
    return ["--trainer.callbacks", json.dumps([{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                                                "init_args": ckpt}])]  # fmt: skip


def gaze_cache(root: Path) -> Path:
    """A prepared cache of three DR(eye)VE-layout sequences (train 01, 02; test 40: 16 and 8 clips of 4 frames)."""
    for seq in (1, 2, 40):
        write_dreyeve(root / "dr", seq, n=11)
    cache = root / "cache"
    prepare(root=str(root / "dr"), cache=str(cache), reader="dreyeve", full_size=32, coarse_size=16, sigma=2.0,
            flow_scale=2.0)  # fmt: skip
    return cache


def saliency_args(cache: Path, logs: Path, steps: int = 8, version: str = "run", every: int = 2) -> list[str]:
    """`fit` arguments of the demo RGB branch on `gaze_cache` (4-frame clips, random crops and flips, batch 4)."""
    return [
        *fit_configs("gaze/rgb_branch"),
        "--data.init_args.cache", str(cache), "--data.init_args.clip_length", "4",
        "--data.init_args.crop_size", "16", "--data.init_args.batch_size", "4",
        "--data.init_args.num_workers", "0", "--data.init_args.eval_stride", "1",
        "--data.init_args.val", "[dreyeve_40]",
        "--model.init_args.model.init_args.coarse_size", "16", "--model.init_args.model.init_args.full_size", "32",
        "--model.init_args.model.init_args.crop_size", "16", "--model.init_args.model.init_args.width", "0.0625",
        "--trainer.max_steps", str(steps), "--trainer.val_check_interval", str(every * 2),
        "--trainer.logger.init_args.save_dir", str(logs), "--trainer.logger.init_args.version", version,
        *checkpoints(every),
        "--seed_everything", "3", *QUIET,
    ]  # fmt: skip


def cil_root(root: Path) -> Path:
    """A CIL root of 3 train files and 1 val file of 12 frames (episodes of 30 frames)."""
    return write_cil_root(root / "cil", train_files=3, val_files=1, rows=12)


def agent_args(cil: Path, logs: Path, steps: int = 8, version: str = "run", every: int = 2,
               agent: str = "raw") -> list[str]:  # fmt: skip
    """`fit` arguments of a demo agent (CIL width 1/16 with dropout, batch 8) on `cil_root`."""
    return [
        *fit_configs(f"agents/{agent}/seed1"), "--data.init_args.root", str(cil),
        "--data.init_args.batch_size", "8", "--data.init_args.num_workers", "0",
        "--data.init_args.val_files", "1",  # the demo's validation: SeqTrain's last file here
        "--model.init_args.model.init_args.width", "0.0625",
        "--trainer.max_steps", str(steps), "--trainer.val_check_interval", str(every * 2),
        "--trainer.log_every_n_steps", "1",
        "--trainer.logger.init_args.save_dir", str(logs), "--trainer.logger.init_args.version", version,
        *checkpoints(every),
        "--seed_everything", "5", *QUIET,
    ]  # fmt: skip


class Stall(Callback):
    """Sleeps before the training step after `step` (its checkpoint is then on disk), so the run can be killed."""

    def __init__(self, step: int, seconds: float = 120.0) -> None:
        self.step, self.seconds = step, seconds

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.global_step == self.step:
            time.sleep(self.seconds)


def fit_and_kill(args: list[str], checkpoint: Path, timeout: float = 120.0) -> None:
    """Run `gazeattn fit *args` in a process of its own stalled after the step of `checkpoint`, SIGKILL it once
    that exists."""
    step = int(checkpoint.stem.split("step=")[1])
    stall = ["--trainer.callbacks+=reliability_helpers.Stall", f"--trainer.callbacks.step={step}"]
    log = checkpoint.parent.parent.with_suffix(".fit.log")
    checkpoint.parent.parent.parent.mkdir(parents=True, exist_ok=True)
    job = gazeattn_job("fit", [*args, *stall], log)
    deadline = time.monotonic() + timeout
    try:
        while not checkpoint.is_file():
            if job.poll() is not None:
                raise AssertionError(f"fit ended (rc {job.poll()}) before {checkpoint.name}: "
                                     f"{log.read_text()[-2000:]}")  # fmt: skip
            if time.monotonic() > deadline:
                raise AssertionError(f"no {checkpoint.name} after {timeout} s")
            time.sleep(0.1)
        time.sleep(0.5)  # the stall starts right after the checkpoint; give the file its last bytes
    finally:
        job.kill()
    assert job.poll() == -signal.SIGKILL


def run_and_kill(command: str, args: list[str], outputs: Path, pattern: str, timeout: float = 120.0) -> list[Path]:
    """Run `gazeattn <command> *args` in a process of its own, SIGKILL it once a file matching `pattern` is under
    `outputs`; returns the files matching `pattern` at the kill (the run may have finished by then)."""
    outputs.mkdir(parents=True, exist_ok=True)
    job = gazeattn_job(command, args, outputs.with_suffix(".log"))
    deadline = time.monotonic() + timeout
    try:
        while not (found := sorted(outputs.glob(pattern))) and job.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        job.kill()
    assert found, f"{command} wrote no {pattern} under {outputs} (rc {job.poll()})"
    return found


def read_row(path: Path) -> dict[str, float]:
    """The numeric fields of a one-row CSV (table1_row.csv / table2_row.csv)."""
    with open(path, newline="") as f:
        (row,) = list(csv.DictReader(f))
    out = {}
    for key, value in row.items():
        try:
            out[key] = float(value)
        except ValueError:
            continue
    return out


def run_cli(command: str, args: list[str], processes: int = 1, timeout: float = 240.0) -> None:
    """`gazeattn <command> *args` in a process of its own (`gazeattn_job`); with processes > 1 under DDP on the
    CPU (gloo), its ranks forked from it (Lightning's `ddp_fork`: the DDP of `ddp`, without a new interpreter
    per rank)."""
    ddp = ["--trainer.strategy", "ddp_fork", "--trainer.accelerator", "cpu", "--trainer.devices", str(processes)]
    log = Path(os.environ.get("TMPDIR", "/tmp")) / f"gazeattn-run-cli-{os.getpid()}-{time.monotonic_ns()}.log"
    job = gazeattn_job(command, [*args, *(ddp if processes > 1 else [])], log)
    try:
        code = job.wait(timeout)
        if code is None:
            job.kill()
        assert code == 0, log.read_text()[-3000:]
    finally:
        log.unlink(missing_ok=True)
