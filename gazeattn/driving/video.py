"""Episode videos: what an agent saw (with its attention overlay) and did, as an MP4 (OpenCV, mp4v) at the env's fps.

Each frame: the CoRL2017 camera's frame (88, 200) scaled up, the agent's attention map over it in 'jet'
(`gazeattn.overlays.overlay`) where the agent has one, and a strip below with the command, the speed
and the steer / throttle / brake bars.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from gazeattn.io import atomic_path
from gazeattn.overlays import overlay
from gazeattn.vocab import COMMANDS

__all__ = ["EpisodeVideo", "draw_frame"]

SCALE = 3  # 200x88 -> 600x264
STRIP = 36  # px of text and bars below the frame
WHITE, GREY = (255, 255, 255), (90, 90, 90)


def draw_frame(rgb: np.ndarray, attention: np.ndarray | None, command: int, speed: float,
               action: np.ndarray) -> np.ndarray:
    """One video frame (SCALE * H + STRIP, SCALE * W, 3) uint8 RGB of an (H, W, 3) frame, its (h, w) map or None,
    the command index, the speed (m/s) and the (3,) steer, throttle, brake."""
    img = overlay(rgb, attention.astype(np.float32) / 255.0) if attention is not None else np.asarray(rgb)
    h, w = img.shape[:2]
    big = cv2.resize(np.ascontiguousarray(img), (w * SCALE, h * SCALE), interpolation=cv2.INTER_NEAREST)
    strip = np.zeros((STRIP, w * SCALE, 3), np.uint8)
    text = f"{COMMANDS[int(command)]:8s} {3.6 * speed:5.1f} km/h"
    cv2.putText(strip, text, (6, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.55, WHITE, 1, cv2.LINE_AA)
    x0, bar = w * SCALE // 2, (w * SCALE // 2 - 24) // 3
    colours = ((80, 160, 255), (80, 220, 80), (255, 80, 80))  # steer, throttle, brake
    for k, (name, value, colour) in enumerate(zip(("S", "T", "B"), action, colours, strict=True)):
        left = x0 + k * (bar + 8)
        cv2.rectangle(strip, (left, 8), (left + bar, 28), GREY, 1)
        if k == 0:  # steer: from the middle of its bar, left or right
            mid = left + bar // 2
            cv2.rectangle(strip, (mid, 10), (int(mid + float(value) * bar / 2), 26), colour, -1)
        else:
            cv2.rectangle(strip, (left, 10), (int(left + float(value) * bar), 26), colour, -1)
        cv2.putText(strip, name, (left + 2, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WHITE, 1, cv2.LINE_AA)
    return np.concatenate([big, strip], axis=0)


class EpisodeVideo:
    """Collects an episode's frames (`__call__` is `run_episode`'s observer) and writes them as one MP4."""

    def __init__(self, agent, fps: float = 10.0, slot: int = 0) -> None:
        """agent: the agent driving (the map of `slot` in its `last_attention`, where it has one, is drawn); slot:
        the episode's slot in batched driving."""
        self.agent, self.fps, self.slot = agent, float(fps), slot
        self.frames: list[np.ndarray] = []

    def __call__(self, obs: dict, info: dict, action: np.ndarray) -> None:
        attention = getattr(self.agent, "last_attention", {}).get(self.slot)
        self.frames.append(draw_frame(obs["rgb"], attention, int(obs["command"]), float(obs["speed"][0]), action))

    def write(self, path: str | Path) -> Path:
        """Write the frames as an mp4v MP4 at `path`, atomically (a temporary .mp4 beside it, then renamed)."""
        path = Path(path)
        if not self.frames:
            raise ValueError("EpisodeVideo: no frames to write")
        h, w = self.frames[0].shape[:2]
        with atomic_path(path, suffix=".mp4") as tmp:  # OpenCV picks the container by the suffix
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            try:
                if not writer.isOpened():
                    raise OSError(f"{tmp}: OpenCV cannot write mp4v here")
                for frame in self.frames:
                    writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            finally:
                writer.release()
        return path
