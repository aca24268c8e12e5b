"""Tiny gaze data for the data-pipeline tests: recordings and DR(eye)VE folders written from known values."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np

from gazeattn.geometry import carla_transform, intrinsics, unproject

HEADER = [
    "frame", "time", "gaze_x", "gaze_y", "gaze_z",
    "cam_x", "cam_y", "cam_z", "cam_pitch", "cam_yaw", "cam_roll",
    "command", "label", "speed",
]  # fmt: skip


def texture(height: int, width: int, seed: int = 0, blur: float = 2.0) -> np.ndarray:
    """A smooth random grey texture (height, width) uint8 spanning 0..255 (good for optical flow)."""
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.random((height, width)).astype(np.float32), (0, 0), blur)
    base = (base - base.min()) / (base.max() - base.min())
    return (base * 255).astype(np.uint8)


def moving_frames(n: int, height: int, width: int, dx: int = 1, seed: int = 0) -> np.ndarray:
    """(n, H, W, 3) uint8 RGB: a texture whose content moves dx pixels right per frame."""
    big = texture(height, width + dx * n + 8, seed)
    grey = np.stack([big[:, dx * (n - t) : dx * (n - t) + width] for t in range(n)])
    return np.stack([grey, 255 - grey, grey // 2 + 64], axis=-1)


def write_recording(
    root: Path,
    name: str,
    n: int = 12,
    width: int = 48,
    height: int = 32,
    fov: float = 90.0,
    uv: np.ndarray | None = None,
    commands: list[str] | None = None,
    labels: list[str] | None = None,
    nan_rows: tuple[int, ...] = (),
    town: str = "Town01",
    seed: int = 0,
) -> dict:
    """Write `<root>/recordings/<name>/` with gaze at pixel uv (n, 2) of each frame (10 m ahead); return the truth."""
    folder = Path(root) / "recordings" / name
    (folder / "frames").mkdir(parents=True, exist_ok=True)
    frames = moving_frames(n, height, width, seed=seed)
    for t in range(n):
        cv2.imwrite(str(folder / "frames" / f"{t:06d}.png"), cv2.cvtColor(frames[t], cv2.COLOR_RGB2BGR))
    if uv is None:
        uv = np.stack([np.linspace(0.3, 0.7, n) * width, np.full(n, 0.5 * height)], axis=1)
    commands = commands or ["follow"] * n
    labels = labels or ["driving"] * n
    loc = np.stack([np.arange(n) * 0.5, np.zeros(n), np.full(n, 1.5)], axis=1)
    rot = np.zeros((n, 3))
    rot[:, 1] = np.linspace(0, 10, n)  # a slow turn
    pose = carla_transform(loc, rot)
    K = intrinsics(width, height, fov)
    gaze = unproject(uv, np.full(n, 10.0), pose, K)
    with open(folder / "gaze.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEADER)
        for t in range(n):
            g = ["", "", ""] if t in nan_rows else [f"{v:.9f}" for v in gaze[t]]
            w.writerow([t, t / 25, *g, *(f"{v:.9f}" for v in loc[t]), *(f"{v:.9f}" for v in rot[t]),
                        commands[t], labels[t], 5.0])  # fmt: skip
    meta = {"fps": 25, "width": width, "height": height, "fov": fov, "town": town, "weather": "ClearNoon",
            "subject": "s01", "frames": n}  # fmt: skip
    (folder / "meta.json").write_text(json.dumps(meta))
    return {"folder": folder, "frames": frames, "uv": uv, "gaze": gaze, "pose": pose, "K": K}


def edit_csv(path: Path, fn) -> None:
    """Rewrite a CSV file through fn(rows) -> rows (rows include the header)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(fn(rows))


def blob_map(height: int, width: int, y: float, x: float, sigma: float = 2.0) -> np.ndarray:
    """(H, W) uint8 map: a Gaussian of max 255 at (y, x)."""
    yy, xx = np.mgrid[0:height, 0:width]
    return np.rint(255 * np.exp(-((yy - y) ** 2 + (xx - x) ** 2) / (2 * sigma**2))).astype(np.uint8)


def write_dreyeve(root: Path, seq: int, n: int = 6, width: int = 40, height: int = 24, unrolled: bool = False,
                  empty: tuple[int, ...] = ()) -> dict:  # fmt: skip
    """Write a fake DR(eye)VE sequence `<root>/NN/`; map t peaks at (y=12, x=8+2t mod (W-16)); frames in `empty` have zero maps."""
    folder = Path(root) / f"{seq:02d}"
    folder.mkdir(parents=True, exist_ok=True)
    frames = moving_frames(n, height, width, seed=seq)
    peaks = [(12, 8 + (2 * t) % max(1, width - 16)) for t in range(n)]
    maps = np.stack([np.zeros((height, width), np.uint8) if t in empty else blob_map(height, width, *peaks[t])
                     for t in range(n)])  # fmt: skip
    if unrolled:
        (folder / "frames").mkdir(exist_ok=True)
        (folder / "saliency_fix").mkdir(exist_ok=True)
        for t in range(n):
            cv2.imwrite(
                str(folder / "frames" / f"{t + 1:06d}.jpg"), cv2.cvtColor(frames[t], cv2.COLOR_RGB2BGR)
            )
            cv2.imwrite(str(folder / "saliency_fix" / f"{t + 1:06d}.png"), maps[t])
    else:
        for fname, stack in (
            ("video_garmin.avi", frames),
            ("video_saliency.avi", np.repeat(maps[..., None], 3, -1)),
        ):
            vw = cv2.VideoWriter(str(folder / fname), cv2.VideoWriter_fourcc(*"MJPG"), 25, (width, height))
            for img in stack:
                vw.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            vw.release()
    speed = np.linspace(0, 36, n)
    (folder / "speed_course_coord.txt").write_text(
        "".join(f"{t}\t{s:.3f}\t90.0\t44.6\t10.9\n" for t, s in enumerate(speed))
    )
    return {"folder": folder, "frames": frames, "maps": maps, "peaks": peaks, "speed_kmh": speed}
