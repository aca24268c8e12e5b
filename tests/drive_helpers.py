"""Tiny trained-looking run folders (config.yaml + checkpoint) of gaze models and agents, for the closed-loop tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
import yaml

from gazeattn.checkpoints import model_class_name
from gazeattn.data import cache as gaze_cache
from gazeattn.models.cil import CIL, DualBranchCIL
from gazeattn.models.dreyeve import IntentionBranched
from gazeattn.synthetic.config import CilSpec

GAZE_SIZES = {"frames": 4, "coarse_size": 16, "full_size": 32, "crop_size": 16, "width": 0.0625, "prior": True}
FARNEBACK = {"pyr_scale": 0.5, "levels": 1, "winsize": 5, "iterations": 2, "poly_n": 5, "poly_sigma": 1.1, "flags": 0}
CAMERA = CilSpec(hires_width=64, hires_height=32)  # the CoRL2017 frame (the agents' input) and a small hires one
AGENT_WIDTH = 0.0625


def write_cache(folder: Path) -> Path:
    """A gaze cache of only its settings (index.json) and mean map, as the predict and online clips read them."""
    folder.mkdir(parents=True)
    index = {"version": gaze_cache.VERSION, "full_size": [32, 32], "coarse_size": [16, 16], "flow_scale": 2.0,
             "flow_quant": 64.0, "farneback": FARNEBACK, "episodes": {}}
    (folder / gaze_cache.INDEX).write_text(json.dumps(index))
    g = np.zeros((32, 32), np.float32)
    g[8:24, 4:28] = 1.0
    gaze_cache.write_mean_map(folder / gaze_cache.MEAN_MAP, g / g.sum(), ["ep"], 10)
    return folder


def _save_run(run: Path, model: torch.nn.Module, config: dict, hparams: dict | None = None) -> Path:
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    state = {f"model.{k}": v for k, v in model.state_dict().items()}
    torch.save({"state_dict": state, "hyper_parameters": hparams or {}}, run / "checkpoints" / "last.ckpt")
    return run


def gaze_run(run: Path, cache: Path, seed: int = 0) -> Path:
    """An intention-branched gaze run: positive random weights (varied maps), different per command branch."""
    torch.manual_seed(seed)
    model = IntentionBranched(**GAZE_SIZES)
    for p in model.parameters():
        p.data.uniform_(0.0, 0.2)
    spec = {"class_path": "gazeattn.models.IntentionBranched", "init_args": {"domains": ["rgb", "flow"], **GAZE_SIZES}}
    config = {"model": {"class_path": "gazeattn.tasks.SaliencyTask", "init_args": {"model": spec}},
              "data": {"class_path": "gazeattn.data.GazeDataModule", "init_args": {"cache": str(cache)}}}
    run = _save_run(run, model, config)
    ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    ckpt["model_class"] = model_class_name(model)
    torch.save(ckpt, run / "checkpoints" / "last.ckpt")
    return run


def agent_run(run: Path, input: str, root: Path, seed: int = 1, dual: bool = False, lam: float = 0.5,
              controls: tuple[float, float, float] | None = None) -> Path:
    """An AgentTask run of a 1/16-width CIL (DualBranchCIL for dual inputs), random weights, trained on `root`;
    `controls`: every head outputs these (steer, throttle, brake) whatever it sees (e.g. off the road, fast)."""
    torch.manual_seed(seed)
    model = (DualBranchCIL if dual else CIL)(width=AGENT_WIDTH, dropout=0.0)
    if controls is not None:
        for head in model.control.heads:
            head[-1].weight.data.zero_()
            head[-1].bias.data.copy_(torch.tensor([*controls, 0.0]))
    spec = {"class_path": f"gazeattn.models.{type(model).__name__}", "init_args": {"width": AGENT_WIDTH, "dropout": 0.0}}
    config = {"seed_everything": seed,
              "model": {"class_path": "gazeattn.tasks.AgentTask", "init_args": {"model": spec, "agent": input}},
              "data": {"class_path": "gazeattn.data.DrivingDataModule",
                       "init_args": {"root": str(root), "input": input, "lam": lam, "speed_factor": 25.0}}}
    return _save_run(run, model, config, {"agent": input})
