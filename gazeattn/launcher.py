"""Pipeline runs as cluster jobs through submitit (`gazeattn demo --launcher slurm`).

Each run of a stage becomes a job with the stage's `resources` (submitit's names: `timeout_min`, `gpus_per_node`,
`cpus_per_task`, `mem_gb`, `nodes`, `tasks_per_node`, and `slurm_*` ones such as `slurm_partition`); the
pipeline waits on a run's jobs before it starts the runs that depend on it. A job preempted or timed out is
requeued by SLURM (submitit's checkpointing) and its fit resumes from the run's `last.ckpt`. Each run's
submitit folder, with the jobs' logs, is `<run>/submitit/`. `submitit_local` runs the same code path as local
processes (the tests use it). submitit is an optional dependency: `pip install gazeattn[slurm]`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from gazeattn.errors import GazeattnError

Launcher = Literal["local", "slurm", "submitit_local"]
CLUSTERS = {"slurm": "slurm", "submitit_local": "local"}


def _submitit():
    try:
        import submitit
    except ImportError:
        raise GazeattnError("launcher: submitit is not installed (pip install gazeattn[slurm])") from None
    return submitit


class Command:
    """A `gazeattn` command line as a submitit job; on preemption or time-out it is requeued, and a fit then
    resumes from its run's last checkpoint."""

    def __init__(self, argv: list[str], threads: int | None = None) -> None:
        """threads: torch intra-op threads in the job (default: torch's choice on the job's cores)."""
        self.argv, self.threads = list(argv), threads

    def __call__(self) -> int:
        from gazeattn.cli import main

        if self.threads is not None:
            import torch

            torch.set_num_threads(self.threads)
        return main(self.argv)

    def checkpoint(self, *args: Any, **kwargs: Any):
        """The submission that continues this command after a preemption (submitit's requeue hook)."""
        argv = self.argv
        if argv[:1] == ["fit"] and "--ckpt_path" not in argv:
            argv = [*argv, "--ckpt_path", "last"]
        return _submitit().helpers.DelayedSubmission(Command(argv, self.threads))


def submit_and_wait(argv: list[str], folder: Path, name: str, resources: dict[str, Any], launcher: Launcher,
                    threads: int | None = None) -> int:
    """Run one command as a job of `launcher` with `resources` (and `threads` intra-op threads); its exit code
    once it has finished."""
    submitit = _submitit()
    executor = submitit.AutoExecutor(folder=folder, cluster=CLUSTERS[launcher])
    executor.update_parameters(name=name, **resources)
    job = executor.submit(Command(argv, threads))
    try:
        return int(job.result())
    except submitit.core.utils.FailedJobError as err:
        raise GazeattnError(f"{folder}: job {job.job_id} of `gazeattn {' '.join(argv[:1])}` failed ({err})") from None
