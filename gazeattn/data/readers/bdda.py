"""Reader of BDD-A (Berkeley DeepDrive Attention, Xia et al. 2018) as downloaded.

`<root>/{training,validation,test}/camera_videos/<id>.mp4` with `gazemap_videos/<id>_pure_hm.mp4` (the test
folder may be `testing`, as Xia's README has it). The gaze-map videos are the targets: grey level / 255 of
channel 0, the camera's region cut out of their letterbox (1024 x 768 maps around a 1024 x 576 view: the rows
from `map_crop_y`, default centred, i.e. 96; SCOUT cuts at 91). The two videos run at different rates (camera
30 fps, maps 29 fps, reported), so frames are paired by time, as Xia's own pipeline does: output frame k at
t = k / rate takes camera frame floor(t * camera fps) and map frame floor(t * map fps). BDD-A ships no
fixation points (NSS, IG, AUC-Judd not available), no route commands (`none`) and no speed in the videos.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from gazeattn.data.episodes import Episode
from gazeattn.data.json_file import read_json
from gazeattn.data.readers.media import Video, video_frames, video_info
from gazeattn.errors import DataError, GazeattnError
from gazeattn.vocab import COMMAND_INDEX

__all__ = ["SPLIT_FOLDERS", "open_video_pair", "open_episodes"]

SPLIT_FOLDERS = {"training": "train", "validation": "val", "test": "test", "testing": "test"}
MAP_SUFFIX = "_pure_hm.mp4"


def _read_exclude(path: Path) -> dict[str, set[str]]:
    """SCOUT's exclude_videos.json ({"training": [ids], "validation": [...], "test": [...]}) or a list of ids."""
    data = read_json(path, "missing file (exclude)")
    if isinstance(data, list):
        data = {folder: data for folder in SPLIT_FOLDERS}
    if not isinstance(data, dict):
        raise DataError(path, "expected {split folder: [video ids]} or a list of video ids")
    out: dict[str, set[str]] = {}
    for key, ids in data.items():
        if key not in SPLIT_FOLDERS:
            raise DataError(path, f"unknown split {key!r}; known: {sorted(SPLIT_FOLDERS)}")
        if not isinstance(ids, list) or not all(isinstance(i, (int, str)) for i in ids):
            raise DataError(path, f"field {key!r}: expected a list of video ids")
        out[SPLIT_FOLDERS[key]] = out.get(SPLIT_FOLDERS[key], set()) | {str(i) for i in ids}
    return out


def _crop(cam: Video, gaze: Video, map_crop_y: int | None) -> tuple[int, int]:
    """(first row, rows) of the camera's view inside the gaze-map frame: the map's width at the camera's aspect."""
    rows = int(round(gaze.width * cam.height / cam.width))
    if rows > gaze.height:
        raise DataError(
            gaze.path, f"map is {gaze.width}x{gaze.height}, lower than the camera's view at its width ({gaze.width}x{rows})"
        )
    y = (gaze.height - rows) // 2 if map_crop_y is None else int(map_crop_y)
    if not 0 <= y <= gaze.height - rows:
        raise GazeattnError(f"map_crop_y: {y} puts the {rows} rows of the view outside the {gaze.height}-row map {gaze.path}")
    return y, rows


def open_video_pair(
    camera: Path, split: str | None, sample_hz: float | None = None, map_crop_y: int | None = None,
    map_fps: float | None = None,
) -> Episode:  # fmt: skip
    """One BDD-A video and its gaze-map video as an Episode; checked now, decoded lazily."""
    vid = camera.name[: -len(".mp4")]
    gaze_path = camera.parent.parent / "gazemap_videos" / f"{vid}{MAP_SUFFIX}"
    cam = video_info(camera, "camera video")
    gaze = video_info(gaze_path, f"the gaze-map video of camera_videos/{camera.name}; or exclude the video")
    g_fps = float(map_fps) if map_fps is not None else gaze.fps
    rate = float(sample_hz) if sample_hz is not None else g_fps
    if not rate > 0 or not g_fps > 0:
        raise GazeattnError(f"sample_hz/map_fps: expected > 0, got {sample_hz!r}/{map_fps!r}")
    y0, rows = _crop(cam, gaze, map_crop_y)
    duration = min(cam.duration, gaze.frames / g_fps)
    n = math.ceil(duration * rate - 1e-9)
    times = np.arange(n) / rate
    cam_idx = np.minimum(np.floor(times * cam.fps + 1e-6).astype(int), cam.frames - 1)
    map_idx = np.minimum(np.floor(times * g_fps + 1e-6).astype(int), gaze.frames - 1)
    if n == 0:
        raise DataError(camera, "no frame at the sample rate (video shorter than one sample)")

    def frames() -> Iterator[np.ndarray]:
        for bgr in video_frames(cam, cam_idx):
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def maps() -> Iterator[np.ndarray]:
        for bgr in video_frames(gaze, map_idx):
            yield bgr[y0 : y0 + rows, :, 0].astype(np.float32) / 255.0

    return Episode(
        name=f"bdda_{vid}",
        source="bdda",
        town="bdda",
        fps=rate,
        width=cam.width,
        height=cam.height,
        commands=np.full(n, COMMAND_INDEX["none"], np.int64),
        driving=np.ones(n, bool),
        frames=frames,
        maps=maps,
        has_fixations=False,
        split=split,
        meta={"camera_fps": cam.fps, "map_fps": g_fps, "map_crop": [y0, rows], "map_size": [gaze.width, gaze.height]},
    )


def open_episodes(
    root: str | Path, sample_hz: float | None = None, map_crop_y: int | None = None, map_fps: float | None = None,
    exclude: str | None = None,
) -> list[Episode]:  # fmt: skip
    """Every BDD-A video under `root`'s split folders (training -> train, validation -> val, test/testing -> test).

    sample_hz: output frames per second (default: the gaze-map video's rate; Xia's pipeline samples 3 Hz).
    map_crop_y: first row of the camera's view in the gaze-map frame (default: centred, 96 of 768; SCOUT: 91).
    map_fps: the gaze-map videos' rate, if their containers state it wrongly (default: as stated).
    exclude: a JSON file of video ids to leave out (SCOUT's exclude_videos.json, or a list).
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(root, "missing BDD-A folder")
    present = [f for f in SPLIT_FOLDERS if (root / f).is_dir()]
    if not present:
        raise DataError(root, "no training/, validation/ or test/ (testing/) folder")
    if "test" in present and "testing" in present:
        raise DataError(root, "both test/ and testing/: keep one")
    excluded = _read_exclude(Path(exclude)) if exclude else {}
    episodes, seen = [], {}
    for folder in present:
        split = SPLIT_FOLDERS[folder]
        videos = root / folder / "camera_videos"
        if not videos.is_dir():
            raise DataError(videos, "missing folder")
        cams = sorted(videos.glob("*.mp4"), key=lambda p: (not p.stem.isdigit(), int(p.stem) if p.stem.isdigit() else 0, p.stem))
        for cam in cams:
            if cam.stem in excluded.get(split, ()):
                continue
            if cam.stem in seen:
                raise DataError(cam, f"video id {cam.stem} is also in {seen[cam.stem]}")
            seen[cam.stem] = cam
            episodes.append(open_video_pair(cam, split, sample_hz, map_crop_y, map_fps))
    if not episodes:
        raise DataError(root, "no camera_videos/<id>.mp4 (left after the exclusion list)")
    return episodes
