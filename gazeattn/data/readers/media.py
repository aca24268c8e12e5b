"""Videos and numbered image files as the readers meet them: checked up front, decoded lazily."""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from gazeattn.errors import DataError

__all__ = ["Video", "video_info", "video_frames", "numbered_files", "read_grey"]


@dataclass(frozen=True)
class Video:
    """A video file's frame count, size and frame rate as its container states them."""

    path: Path
    frames: int
    width: int
    height: int
    fps: float

    @property
    def duration(self) -> float:
        """Seconds: frames / fps."""
        return self.frames / self.fps


def video_info(path: Path, what: str = "video") -> Video:
    """The frame count, size and rate of a video; DataError naming the file if it is missing or unreadable."""
    if not path.is_file():
        raise DataError(path, f"missing file ({what})")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise DataError(path, f"unreadable video ({what})")
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
    finally:
        cap.release()
    if n <= 0 or w <= 0 or h <= 0:
        raise DataError(path, f"unreadable video ({what}: no frames)")
    if not fps > 0:
        raise DataError(path, f"unreadable video ({what}: no frame rate)")
    return Video(path, n, w, h, fps)


def video_frames(video: Video, indices: Iterable[int] | None = None) -> Iterator[np.ndarray]:
    """The frames (H, W, 3) uint8 BGR at `indices` (non-decreasing; a repeated index repeats the frame), or all."""
    wanted = range(video.frames) if indices is None else indices
    cap = cv2.VideoCapture(str(video.path))
    try:
        pos, frame = -1, None
        for i in wanted:
            while pos < i:
                ok, frame = cap.read()
                pos += 1
                if not ok:
                    raise DataError(video.path, f"unreadable video frame {pos} of {video.frames}")
            if frame.shape[:2] != (video.height, video.width):
                raise DataError(
                    video.path, f"frame {pos} is {frame.shape[1]}x{frame.shape[0]}, expected {video.width}x{video.height}"
                )
            yield frame
    finally:
        cap.release()


def numbered_files(folder: Path, pattern: str, what: str) -> list[Path]:
    """The files of `folder` whose names match `pattern` (a regex with a group `n`, the frame number), in number
    order; DataError if there are none or the numbers are not consecutive."""
    if not folder.is_dir():
        raise DataError(folder, f"missing folder ({what})")
    rx = re.compile(pattern, re.IGNORECASE)
    found = sorted((int(m["n"]), p) for p in folder.iterdir() if (m := rx.fullmatch(p.name)) and p.is_file())
    if not found:
        raise DataError(folder, f"no {what}")
    numbers = [n for n, _ in found]
    for a, (b, path) in zip(numbers, found[1:], strict=False):
        if b == a:
            raise DataError(path, f"two {what} numbered {b}")
        if b != a + 1:
            raise DataError(folder, f"{what}: number {a + 1} missing (numbers must be consecutive)")
    return [p for _, p in found]


def read_grey(path: Path, width: int | None = None, height: int | None = None) -> np.ndarray:
    """An image file as a (H, W) float32 map in [0, 1] (grey level / 255); DataError if unreadable or not W x H."""
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise DataError(path, "unreadable image")
    if width is not None and img.shape != (height, width):
        raise DataError(path, f"map is {img.shape[1]}x{img.shape[0]}, expected {width}x{height}")
    return img.astype(np.float32) / 255.0
