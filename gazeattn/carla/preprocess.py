"""The cameras the CARLA agent asks for, and their BGRA frames made into the frames its run was trained on.

Two rigs, one per kind of training data:

- `corl2017` (the released CoRL2017 data set): one 800x600 camera, fov 100, 2.0 m ahead, 1.4 m up, pitch -15
  (the CoRL2017 suite's and the data collector's); rows 115:510 kept and resized to 200x88 with PIL's bilinear
  filter, the `scipy.misc.imresize` call of the CoRL2017 agent and of coiltraine. That data set has no
  `rgb_hires`, so the gaze model sees the 200x88 frame, as `gazeattn predict` feeds it there.
- `synthetic` (data of `gazeattn synth`): the synth config's two renders from one mount, `rgb` at its
  width x height and `rgb_hires` at hires_width x hires_height, both at its fov; no crop, no resize: those are
  the sizes the frames were rendered at.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.config import CilSpec, Mount

__all__ = ["Camera", "Rig", "CORL2017_CROP", "FRAME_SIZE", "bgra_to_rgb", "crop_resize", "corl2017_rig",
           "synthetic_rig", "RIGS"]

FRAME_SIZE = (200, 88)  # width, height of the agents' frames (the CoRL2017 `rgb`)
CORL2017_CROP = (115, 510)  # rows kept of the 800x600 frame (the CoRL2017 agent's image_cut)
RIGS = ("corl2017", "synthetic")


@dataclass(frozen=True)
class Camera:
    """One `sensor.camera.rgb` of the rig: its sensor id, image size, horizontal fov (deg) and mount (m, deg)."""

    id: str
    width: int
    height: int
    fov: float
    x: float
    z: float
    pitch: float

    def spec(self) -> dict:
        """The leaderboard's sensor dict of this camera."""
        return {"type": "sensor.camera.rgb", "id": self.id, "x": self.x, "y": 0.0, "z": self.z, "roll": 0.0,
                "pitch": self.pitch, "yaw": 0.0, "width": self.width, "height": self.height, "fov": self.fov}

    def rgb(self, bgra: object) -> np.ndarray:
        """(H, W, 3) uint8 RGB of this camera's frame as the leaderboard delivers it, (H, W, 4) uint8 BGRA."""
        return bgra_to_rgb(bgra, f"input_data[{self.id!r}]", (self.height, self.width))


@dataclass(frozen=True)
class Rig:
    """The cameras of one kind of training data and how their frames become `rgb` and `rgb_hires`; fps: the rate
    of the training frames, the rate the agent steps at."""

    name: str
    cameras: tuple[Camera, ...]
    fps: float
    crop: tuple[int, int] | None = None  # rows kept before the resize to FRAME_SIZE; None: taken as rendered

    def frames(self, bgra: dict[str, object]) -> dict[str, np.ndarray]:
        """`rgb` (88, 200, 3) and `rgb_hires` (Hh, Wh, 3) uint8 of the cameras' BGRA frames {sensor id: frame}."""
        first = self.cameras[0]
        rgb = first.rgb(bgra[first.id])
        if self.crop is not None:
            rgb = crop_resize(rgb, self.crop)
        hires = self.cameras[1].rgb(bgra[self.cameras[1].id]) if len(self.cameras) > 1 else rgb
        return {"rgb": rgb, "rgb_hires": hires}


def bgra_to_rgb(bgra: object, where: str = "frame", shape: tuple[int, int] | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB, contiguous, of a (H, W, 4) uint8 BGRA camera frame; GazeattnError naming `where`
    for anything else (or another (H, W) than `shape`)."""
    a = np.asarray(bgra)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 4:
        raise GazeattnError(f"{where}: expected a BGRA camera frame (H, W, 4) uint8, got {a.dtype} {a.shape}")
    if shape is not None and a.shape[:2] != tuple(shape):
        raise GazeattnError(f"{where}: expected a {shape[1]}x{shape[0]} frame (the camera asked for), got "
                            f"{a.shape[1]}x{a.shape[0]}")
    return np.ascontiguousarray(a[..., 2::-1])


def crop_resize(rgb: np.ndarray, crop: tuple[int, int] = CORL2017_CROP) -> np.ndarray:
    """(88, 200, 3) uint8 of rows crop[0]:crop[1] of an (H, W, 3) uint8 frame, resized with PIL's bilinear filter
    (what scipy.misc.imresize did: the CoRL2017 frames' preprocessing)."""
    top, bottom = crop
    if not 0 <= top < bottom <= rgb.shape[0]:
        raise GazeattnError(f"crop: rows {top}:{bottom} do not fit a frame of height {rgb.shape[0]}")
    image = Image.fromarray(np.ascontiguousarray(rgb[top:bottom]))
    return np.array(image.resize(FRAME_SIZE, Image.BILINEAR), dtype=np.uint8)  # writable, as a frame


def corl2017_rig(crop: tuple[int, int] = CORL2017_CROP) -> Rig:
    """The CoRL2017 camera: 800x600, fov 100 at (2.0, 0, 1.4) m, pitch -15; 10 Hz frames cropped and resized."""
    return Rig("corl2017", (Camera("rgb", 800, 600, 100.0, 2.0, 1.4, -15.0),), 10.0, tuple(crop))


def synthetic_rig(camera: CilSpec | None = None, mount: Mount | None = None) -> Rig:
    """The synthetic world's CIL camera (a synth config's `cil` sizes, fov and fps, and its `mount`): `rgb` and
    `rgb_hires` as two cameras on one mount."""
    c, m = camera or CilSpec(), mount or Mount()
    return Rig("synthetic", (Camera("rgb", c.width, c.height, c.fov, m.x, m.z, m.pitch),
                             Camera("rgb_hires", c.hires_width, c.hires_height, c.fov, m.x, m.z, m.pitch)), c.fps)
