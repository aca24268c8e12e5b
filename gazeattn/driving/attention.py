"""The gaze model in the loop: attention maps of the frames driven so far, as `gazeattn predict` makes them offline.

For the current frame: the clip of the last T frames of `rgb_hires` (the episode's first frame repeated before its
start), resized and with Farneback flow exactly as `DrivingClips` (its `clip_frame`, `clip_flow`, `clip_tensors`,
with the gaze cache's sizes and flow settings), the gaze model's branch of the current command, the map resized
and max-scaled by `AttentionPredictor.forward`, quantised as the sidecars store it (`stored_maps`, uint8), in the
precision `gazeattn predict` runs it with (`gazeattn.precision.precision_for` of the predictor's model_kind: fp32).
Batched driving keeps one clip per slot (an episode under way) and runs the model once on the slots' frames;
`AttentionPredictor` computes each map as a batch of one would (`gazeattn.models.batch_invariant`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from gazeattn.data import cache as gaze_cache
from gazeattn.data.driving_clips import clip_flow, clip_frame, clip_tensors
from gazeattn.data.sidecars import stored_maps
from gazeattn.driving.loading import load_run_model
from gazeattn.errors import DataError
from gazeattn.precision import BF16, precision_for
from gazeattn.tasks.predict_attention import AttentionPredictor

__all__ = ["OnlineClips", "OnlineAttention", "GAZE_MODELS"]

GAZE_MODELS = ("gazeattn.models.dreyeve.IntentionBranched",)  # the command-branched gaze model


class OnlineClips:
    """Gaze samples of a stream of frames, one per `push`, the values DrivingClips gives for the same episode."""

    def __init__(self, frames: int, full_size: int, coarse_size: int, flow_scale: float, farneback_params: dict,
                 flow_quant: float, domains: tuple[str, ...] = ("rgb", "flow")) -> None:
        if frames < 1:
            raise ValueError(f"frames: the clip length must be >= 1, got {frames}")
        self.frames, self.full, self.coarse, self.domains = frames, full_size, coarse_size, tuple(domains)
        self.flow_scale, self.params, self.quant = flow_scale, dict(farneback_params), flow_quant
        self.clip: deque[tuple[dict, dict]] = deque(maxlen=frames)

    @classmethod
    def from_cache(cls, cache: str | Path, frames: int, domains: tuple[str, ...] = ("rgb", "flow")) -> OnlineClips:
        """The clips of a gaze cache's settings (index.json: sizes, Farneback parameters, flow scale and quant)."""
        s = gaze_cache.read_index(cache)
        return cls(frames, int(s["full_size"][0]), int(s["coarse_size"][0]), float(s["flow_scale"]),
                   dict(s["farneback"]), float(s.get("flow_quant", 64.0)), domains)

    def reset(self) -> None:
        """Forget the episode: the next frame starts a new one."""
        self.clip.clear()

    def like(self) -> OnlineClips:
        """An empty clip of the same settings (another episode's)."""
        return OnlineClips(self.frames, self.full, self.coarse, self.flow_scale, self.params, self.quant, self.domains)

    def push(self, hires: np.ndarray) -> dict[str, torch.Tensor]:
        """Add the current frame (H, W, 3) uint8; its gaze sample {rgb,flow}_coarse (C, T, Hc, Wc), _last (C, Hf, Wf)."""
        frame = clip_frame(hires, self.full, self.coarse)
        prev = self.clip[-1][0]["rgb_full"] if self.clip else None
        flow = clip_flow(prev, frame["rgb_full"], self.coarse, self.params, self.quant)
        if not self.clip:  # the episode's first frame, repeated before its start (its flow is zero)
            self.clip.extend([(frame, flow)] * (self.frames - 1))
        self.clip.append((frame, flow))
        frames = [f for f, _ in self.clip] if "rgb" in self.domains else None
        flows = [f for _, f in self.clip] if "flow" in self.domains else None
        return clip_tensors(frames, flows, self.flow_scale)


class OnlineAttention:
    """The attention map (88, 200) uint8 of each frame driven, from a gaze run's intention-branched model.

    One clip per slot: slot 0 is `clips`, the one `reset()` and `step` drive; `step_batch` drives several.
    """

    def __init__(self, predictor: AttentionPredictor, clips: OnlineClips, precision: str | None = None) -> None:
        self.predictor, self.clips = predictor, clips
        self.autocast = (precision or precision_for("cpu", predictor.model_kind)) == BF16  # fp32, as predict runs
        self.episodes: dict[int, OnlineClips] = {0: clips}

    @classmethod
    def from_run(cls, gaze_run: str | Path, cache: str | Path | None = None) -> OnlineAttention:
        """The gaze model of a run folder (built from its config.yaml, weights by `load_model_weights`); `cache`:
        the gaze cache whose flow settings it was trained with (default: the run's own data.init_args.cache)."""
        model, cfg = load_run_model(gaze_run, GAZE_MODELS)
        cache = Path(cache) if cache is not None else cfg.resolve(cfg.data_args.get("cache"))
        if cache is None or not (cache / gaze_cache.INDEX).is_file():
            raise DataError(cache or cfg.path, "gaze cache index.json not found (give the drive's gaze_cache)")
        args = cfg.model_spec.get("init_args") or {}
        predictor = AttentionPredictor(model, str(gaze_run))  # its weights are loaded already: no setup
        predictor.eval()
        return cls(predictor, OnlineClips.from_cache(cache, int(args.get("frames", 16)),
                                                     tuple(args.get("domains", ("rgb", "flow")))))

    def reset(self, slot: int = 0) -> None:
        """A new episode starts in `slot`."""
        if slot in self.episodes:
            self.episodes[slot].reset()
        else:
            self.episodes[slot] = self.clips.like()

    def step(self, hires: np.ndarray, command: int) -> np.ndarray:
        """The current frame's map (88, 200) uint8, max-scaled, as its sidecar row would hold it (slot 0)."""
        return self.step_batch([hires], [command], [0])[0]

    def step_batch(self, hires: Sequence[np.ndarray], commands: Sequence[int], slots: Sequence[int]) -> np.ndarray:
        """The maps (B, 88, 200) uint8 of the current frames (B of (H, W, 3) uint8) of the episodes in `slots`
        under their commands: each slot's clip gets its frame, the model runs once on the B clips."""
        samples = []
        for frame, slot in zip(hires, slots, strict=True):
            if slot not in self.episodes:
                self.reset(slot)
            samples.append(self.episodes[slot].push(frame))
        batch = {k: torch.stack([s[k] for s in samples]) for k in samples[0]}
        batch["command"] = torch.tensor([int(c) for c in commands], dtype=torch.long)
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.autocast):
            maps = self.predictor(batch)
        return stored_maps(maps.float().numpy(), "uint8")
