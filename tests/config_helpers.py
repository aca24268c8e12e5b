"""The config files of a pipeline's runs, as the pipeline composes them (so tests use what the demo runs)."""

from __future__ import annotations

from pathlib import Path

import yaml

from gazeattn.pipeline import Pipeline, Stage

ROOT = Path(__file__).resolve().parents[1]


def pipeline_stages(pipeline: str = "configs/demo/pipeline.yaml") -> list[Stage]:
    """The stages of a pipeline config file of the repository."""
    return [Stage(**s) for s in yaml.safe_load((ROOT / pipeline).read_text())["stages"]]


def fit_configs(run: str, pipeline: str = "configs/demo/pipeline.yaml") -> list[str]:
    """`--config` arguments (absolute paths) of the fit run named `run` (e.g. gaze/rgb_branch, agents/raw/seed1)."""
    expander = Pipeline(Path("logs"), {"logs": "logs", "data": "data", "report": "report"}, cli=lambda argv: 0)
    for stage in pipeline_stages(pipeline):
        if stage.fit is None:
            continue
        for extra in expander.expand(stage):
            if expander.fill(stage.run_name or stage.name, extra) == run:
                return [arg for path in stage.configs() for arg in ("--config", str(ROOT / expander.fill(path, extra)))]
    raise KeyError(f"{pipeline}: no fit run {run!r}")


def attention_configs(size: str = "demo") -> list[str]:
    """`--config` arguments of the attention-map predict run at a size."""
    return ["--config", str(ROOT / "configs/predict/attention.yaml"), "--config", str(ROOT / f"configs/{size}/attention.yaml")]
