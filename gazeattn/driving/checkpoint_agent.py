"""A trained AgentTask run in the loop: its CIL or dual-branch net sees what it saw in training, step by step.

Input of a step: `obs["rgb"]` (88, 200, 3) uint8 as the CoRL2017 frame, the speed (m/s) / the data module's
`speed_factor`, the command index; the batch is the loader's (uint8 frames, the (1, 88, 200) uint8 map) made
into the agents' batch by `gazeattn.data.driving_batch.to_model_batch` (frames to float, masked by `mask_frames`
with the attention map and lam; dual: `image_masked`; dual_raw: the raw frame on both stacks). Hard, soft and
dual agents get the map from the gaze model in the loop (`OnlineAttention`), baseline the mean map G stored
beside the sidecars it trained with. The gaze-guided nets (gazeattn.models.gaze_agents) that read the map at test
(GMD, ViSaRL: the `gaze` input; AGIL: `dual`) get it from the gaze model too; those whose gaze is train-only (CGL,
GABRIL, GRIL) drive on the raw frame alone (`loop_input`), with no gaze model. Controls: the net's steer,
throttle, brake, clipped to the action space.
`act_batch` does the same for the observations of several episodes (slots) in one call of the gaze model and
one of the net, each row what `act` gives for it alone (the net through `gazeattn.models.batch_invariant`).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from gazeattn.data.driving_batch import ATTENTION_INPUTS, INPUTS, to_model_batch
from gazeattn.data.sidecars import read_mean_map
from gazeattn.driving.attention import OnlineAttention
from gazeattn.driving.loading import RunConfig, load_run_model
from gazeattn.errors import DataError, GazeattnError
from gazeattn.models.batch_invariant import batch_invariant
from gazeattn.precision import BF16, precision_for

__all__ = ["CheckpointAgent", "AGENT_MODELS", "AGENT_TASK", "loop_input"]

GAZE_AGENTS = ("GMDCIL", "AGILCIL", "ViSaRLCIL", "CGLCIL", "GABRILCIL", "GRILCIL")
AGENT_MODELS = ("gazeattn.models.cil.CIL", "gazeattn.models.cil.DualBranchCIL",
                *(f"gazeattn.models.gaze_agents.{name}" for name in GAZE_AGENTS))
AGENT_TASK = ("gazeattn.tasks.AgentTask", "gazeattn.tasks.agent.AgentTask")
LOW, HIGH = np.array([-1.0, 0.0, 0.0], np.float32), np.array([1.0, 1.0, 1.0], np.float32)


def loop_input(cfg: RunConfig) -> str:
    """The input a run's agent sees in the loop: its training input, or raw for a net whose gaze is train-only
    (`gaze_at_test` False: it needs no attention map, so no gaze model)."""
    input = str(cfg.data_args.get("input", "raw"))
    module, _, name = cfg.model_class.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        raise DataError(cfg.path, f"class_path {cfg.model_class!r} is not importable") from None
    return input if getattr(cls, "gaze_at_test", True) else "raw"


class CheckpointAgent:
    """An agent of a trained run: `name` (its Table II row, e.g. hard), `seed` (its training seed), `run`."""

    def __init__(self, model: torch.nn.Module, input: str, name: str, seed: int | None = None, lam: float = 0.5,
                 speed_factor: float = 25.0, attention: OnlineAttention | None = None,
                 mean_map: np.ndarray | None = None, run: str = "", precision: str | None = None) -> None:
        if input not in INPUTS:
            raise GazeattnError(f"input: expected one of {', '.join(INPUTS)}, got {input!r}")
        if input in ATTENTION_INPUTS and attention is None:
            raise GazeattnError(f"gaze: the {input!r} agent {run or name} needs attention maps: give a gaze run")
        if input == "baseline" and mean_map is None:
            raise GazeattnError(f"{run or name}: the 'baseline' agent needs the mean fixation map G")
        self.model, self.input, self.name, self.seed, self.run = batch_invariant(model.eval()), input, name, seed, run
        self.lam, self.speed_factor, self.attention = float(lam), np.float32(speed_factor), attention
        self.mean_map = torch.from_numpy(np.asarray(mean_map, np.float32)) if mean_map is not None else None
        self.autocast = (precision or precision_for("cpu", "agent")) == BF16  # as `gazeattn test` runs agents
        self.last_attention: dict[int, np.ndarray] = {}  # slot -> the map (88, 200) uint8 of its last step (videos)

    @classmethod
    def from_run(cls, run: str | Path, gaze: OnlineAttention | None = None) -> CheckpointAgent:
        """The agent of an AgentTask run folder (model from config.yaml, weights of its checkpoint, weights_only);
        `gaze`: the gaze model in the loop, for the agents that read attention maps at test."""
        model, cfg = load_run_model(run, AGENT_MODELS)
        if cfg.task_class not in AGENT_TASK:
            raise DataError(cfg.path, f"model.class_path is {cfg.task_class or 'missing'}, expected AgentTask")
        input = loop_input(cfg)
        mean_map = None
        if input == "baseline":
            root = cfg.resolve(cfg.data_args.get("attention_root")) or cfg.resolve(cfg.data_args.get("root")) / "attention"
            mean_map = read_mean_map(root)
        name = str(cfg.task_args.get("agent") or cfg.data_args.get("input", "raw"))
        return cls(model, input, name, cfg.seed, float(cfg.data_args.get("lam", 0.5)),
                   float(cfg.data_args.get("speed_factor", 25.0)), gaze, mean_map, str(run))

    def reset(self, slot: int = 0) -> None:
        """A new episode in `slot`: its gaze clip starts again."""
        if self.attention is not None:
            self.attention.reset(slot)
        self.last_attention.pop(slot, None)

    def batch(self, obs: dict) -> dict[str, torch.Tensor]:
        """The agents' batch of one observation (B = 1, slot 0), as the DrivingDataModule makes it."""
        return self.batch_rows({k: np.asarray(v)[None] for k, v in obs.items()}, [0])

    def batch_rows(self, obs: dict[str, np.ndarray], slots: Sequence[int]) -> dict[str, torch.Tensor]:
        """The agents' batch of B observations of the episodes in `slots` ({rgb (B, 88, 200, 3), rgb_hires, speed
        (B, 1), command (B,)}), as the DrivingDataModule makes it from the loader's."""
        command = np.asarray(obs["command"], dtype=np.int64).reshape(-1)
        rgb = np.ascontiguousarray(obs["rgb"], dtype=np.uint8)
        speed = np.asarray(obs["speed"], dtype=np.float32).reshape(-1, 1) / self.speed_factor
        loader = {"image": torch.from_numpy(rgb).permute(0, 3, 1, 2),  # (B, 3, 88, 200) channels-last view
                  "speed": torch.from_numpy(speed), "command": torch.from_numpy(command)}
        if self.input in ATTENTION_INPUTS:
            maps = self.attention.step_batch(list(obs["rgb_hires"]), command.tolist(), slots)
            self.last_attention.update(zip(slots, maps, strict=True))
            loader["attention"] = torch.from_numpy(maps)
        return to_model_batch(loader, self.input, self.lam, self.mean_map)

    def act(self, obs: dict, info: dict) -> np.ndarray:
        """(3,) float32 steer, throttle, brake of the command's head, clipped to the action space (slot 0)."""
        return self.act_batch({k: np.asarray(v)[None] for k, v in obs.items()}, [info], [0])[0]

    def act_batch(self, obs: dict[str, np.ndarray], infos: Sequence[dict], slots: Sequence[int]) -> np.ndarray:
        """(B, 3) float32 controls of B observations of the episodes in `slots` (see `batch_rows`), one net call."""
        batch = self.batch_rows(obs, slots)
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.autocast):
            out = self.model(batch)
        return np.clip(out[:, :3].float().numpy(), LOW, HIGH).astype(np.float32)
