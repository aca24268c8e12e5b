"""`gazeattn demo`: run a pipeline of stages (pipeline commands and LightningCLI fit/test runs) from one config.

Each stage is skipped when its outputs are complete, so a second run only does what is missing. A stage is
one of
- `run`: a pipeline command line (e.g. `synth --config configs/demo/synth.yaml`) with `done` paths;
- `fit`: LightningCLI config files (applied in order: trainer, data, model, size overlays) trained into
  `<logs>/<run>` and then tested from the run's checkpoint (gazeattn.runs.checkpoint_of); the run is complete
  once its `.done` marker exists. `foreach` expands a stage over the product of value lists (`zip: true`: over
  the lists side by side).
Strings may hold `{name}` (a foreach value), `{logs}`, `{report}`, `{data}` and `{ckpt:<run>}` (the checkpoint
of a finished fit run). The pipeline's one data root and one log root reach every stage through these: a stage
config's own paths are only its defaults when run alone. `overrides` adds arguments to named stages (tests use
it to shrink steps, frames and batches).
"""

from __future__ import annotations

import itertools
import re
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gazeattn.errors import GazeattnError
from gazeattn.runs import DONE, LAST_CHECKPOINT, checkpoint_of


@dataclass
class Stage:
    """One step of the pipeline (see the module docstring)."""

    name: str
    run: str | None = None
    done: list[str] = field(default_factory=list)
    fit: str | list[str] | None = None
    run_name: str | None = None
    args: list[str] = field(default_factory=list)
    test: bool = True
    foreach: dict[str, list[Any]] = field(default_factory=dict)
    zip: bool = False

    def configs(self) -> list[str]:
        """The fit stage's config files, in order."""
        return [self.fit] if isinstance(self.fit, str) else list(self.fit or [])


class Pipeline:
    """Expands and runs stages; `cli` is the function that runs one `gazeattn` command line."""

    def __init__(self, logs: Path, values: dict[str, str], cli=None, overrides: dict[str, list[str]] | None = None):
        self.logs = logs
        self.values = values
        self.overrides = dict(overrides or {})
        if cli is None:
            from gazeattn.cli import main as cli
        self.cli = cli

    def fill(self, text: str, extra: dict[str, Any]) -> str:
        """Substitute `{name}` and `{ckpt:run}` placeholders."""
        def ckpt(match: re.Match) -> str:
            return str(checkpoint_of(self.logs / self.fill(match.group(1), extra)))

        text = re.sub(r"\{ckpt:([^}]+)\}", ckpt, text)
        return text.format(**self.values, **{k: str(v) for k, v in extra.items()})

    def expand(self, stage: Stage) -> list[dict[str, Any]]:
        """The foreach product of a stage as a list of value dicts (one empty dict without foreach)."""
        keys = list(stage.foreach)
        columns = [stage.foreach[k] for k in keys]
        if stage.zip and len({len(c) for c in columns}) > 1:
            raise GazeattnError(f"stage {stage.name!r}: zip needs foreach lists of one length, got {[len(c) for c in columns]}")
        combos = zip(*columns, strict=True) if stage.zip else itertools.product(*columns)
        return [dict(zip(keys, combo, strict=True)) for combo in combos]

    def call(self, argv: list[str]) -> None:
        code = self.cli(argv)
        if code:
            raise GazeattnError(f"stage command failed (exit {code}): gazeattn {shlex.join(argv)}")

    def run_stage(self, stage: Stage) -> None:
        for extra in self.expand(stage):
            label = stage.name + (" " + " ".join(f"{k}={v}" for k, v in extra.items()) if extra else "")
            if stage.run is not None:
                done = [Path(self.fill(p, extra)) for p in stage.done]
                if done and all(p.exists() for p in done):
                    print(f"[demo] {label}: complete, skipped", flush=True)
                    continue
                argv = [*shlex.split(self.fill(stage.run, extra)), *self.overrides.get(stage.name, [])]
                self._timed(label, lambda argv=argv: self.call(argv))
            elif stage.fit is not None:
                self._fit(stage, extra, label)
            else:
                raise GazeattnError(f"stage {stage.name!r}: needs `run` or `fit`")

    def _timed(self, label: str, fn) -> None:
        print(f"[demo] {label}: running", flush=True)
        start = time.perf_counter()
        fn()
        print(f"[demo] {label}: done in {time.perf_counter() - start:.0f} s", flush=True)

    def _fit(self, stage: Stage, extra: dict[str, Any], label: str) -> None:
        run = self.fill(stage.run_name or stage.name, extra)
        run_dir = self.logs / run
        marker = run_dir / DONE
        if marker.exists():
            print(f"[demo] {label}: complete, skipped", flush=True)
            return
        configs = [arg for path in stage.configs() for arg in ("--config", self.fill(path, extra))]
        logger = [
            "--trainer.logger.class_path", "lightning.pytorch.loggers.TensorBoardLogger",
            "--trainer.logger.init_args.save_dir", str(self.logs.parent),
            "--trainer.logger.init_args.name", self.logs.name,
            "--trainer.logger.init_args.version", run,
        ]
        args = [*(self.fill(a, extra) for a in stage.args), *self.overrides.get(stage.name, [])]

        def fit_and_test() -> None:
            resume = []
            if (run_dir / "checkpoints" / LAST_CHECKPOINT).exists():
                resume = ["--ckpt_path", "last"]  # a killed run continues from its last checkpoint
            self.call(["fit", *configs, *logger, *args, *resume])
            if stage.test:
                ckpt = checkpoint_of(run_dir)
                self.call(["test", *configs, *logger, *args, "--ckpt_path", str(ckpt)])
            marker.write_text(str(checkpoint_of(run_dir)) + "\n")

        self._timed(label, fit_and_test)


def demo(
    stages: list[Stage],
    logs: str = "lightning_logs/demo",
    report: str = "reports/demo",
    data: str = "data/demo",
    only: list[str] | None = None,
    threads: int | None = None,
    overrides: dict[str, list[str]] | None = None,
) -> None:
    """Run the pipeline's stages in order (all, or those named in `only`), skipping complete ones.

    Args:
        stages: the stages, in order (see gazeattn.pipeline).
        logs: folder of the runs (`<logs>/<run>` holds each run's tensorboard logs, checkpoints and table rows).
        report: folder of the report and its figures.
        data: folder of the generated data and caches.
        only: names of the stages to run (default: all).
        threads: torch intra-op threads (default: torch's choice). Small models on a few cores train
            several times faster with 1, since OpenMP threads spin while waiting for each other.
        overrides: extra arguments per stage name, appended to its command lines (e.g. `{agents:
            [--trainer.max_steps, "2"]}`).
    """
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
    pipeline = Pipeline(Path(logs), {"logs": logs, "report": report, "data": data}, overrides=overrides)
    names = [s.name for s in stages]
    for name in [*(only or []), *(overrides or {})]:
        if name not in names:
            raise GazeattnError(f"only, overrides: unknown stage {name!r}; stages: {', '.join(names)}")
    start = time.perf_counter()
    for stage in stages:
        if only and stage.name not in only:
            continue
        pipeline.run_stage(stage)
    print(f"[demo] all stages complete in {time.perf_counter() - start:.0f} s; report in {report}", flush=True)
