"""The confounded world: the previous action drawn on the camera frame in one small fixed patch (docs/confound.md).

A positive control for attention (de Haan et al. 2019's causal confusion; OREO's and GABRIL's confounded Atari
draw a_{t-1} on the screen): a driver cloned from frames that show what the expert did a moment ago can copy
the cue instead of reading the road, and in the closed loop the cue then echoes its own choices.

The cue is two indicators inside one dashboard patch at the bottom-left corner: a brake lamp (bright red when
the brake is above BRAKE_ON, dark otherwise) and a steering arrow (left or right when |steer| is above
STEER_DEAD_ZONE, none otherwise), so 2 x 3 = 6 cue states. The patch is defined on the CoRL2017 frame
(200x88: rows 76-87, columns 0-27, 336 pixels, 1.9% of the frame) and scaled to any other image size, where
`patch_mask` gives its pixels. Bottom-left is where a left-hand-drive car's instrument cluster sits, and in
this world's roof camera those rows show the ground 2-5 m ahead of the bonnet on the oncoming side: no
target of the gaze observer (the road's far point >= 10 m ahead, lights, vehicles, pedestrians) lies there.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gazeattn.errors import GazeattnError

__all__ = ["Confound", "Cue", "CUES", "NEUTRAL", "BRAKE_ON", "STEER_DEAD_ZONE", "BASE_SIZE", "PATCH",
           "AVOID_MARGIN", "cue_of", "random_cue", "patch_box", "patch_mask", "avoid_mask", "draw_cue", "CueSource",
           "patch_mass", "area_share"]

CUES = ("none", "previous", "random")
BRAKE_ON = 0.1  # brake above this lights the lamp (the expert brakes 0 or at least 0.105: expert.longitudinal)
STEER_DEAD_ZONE = 0.05  # |steer| above this shows an arrow (lane keeping stays under it on straight roads)
BASE_SIZE = (88, 200)  # (H, W) of the frame the patch is defined on: CoRL2017's rgb
PATCH = (76, 88, 0, 28)  # rows [76, 88), columns [0, 28) of the base frame: 12 x 28 = 336 pixels, 1.9%
# the gaze observer keeps this share of the image width away from the patch (its fixations' jitter and the
# fixation maps' blur stay off it)
AVOID_MARGIN = 0.03

# the patch's picture at base size (12 x 28): a dark panel, the lamp at rows 2-9 columns 2-9, the arrow at
# rows 2-9 columns 12-25 ('#': arrow pixels; the right arrow is this one mirrored)
PANEL = (24, 24, 24)
LAMP_ON = (255, 30, 30)
LAMP_OFF = (70, 16, 16)
ARROW = (240, 240, 240)
LAMP_BOX = (2, 10, 2, 10)
ARROW_BOX = (2, 10, 12, 26)
LEFT_ARROW = (
    "...#..........",
    "..##..........",
    ".#############",
    "##############",
    "##############",
    ".#############",
    "..##..........",
    "...#..........",
)


@dataclass
class Confound:
    """The confounded world's switch (docs/confound.md).

    cue: none (today's world, the same bytes), previous (the patch shows the previous action: the expert's in
    the recorded data, the agent's own in the closed loop; the first frame of an episode shows no action) or
    random (a uniformly drawn cue state each frame, from a generator of its own: the uninformative control).
    strength: the patch's opacity in [0, 1] over the scene (1: drawn solid; the knob to weaken the cue).
    """

    cue: str = "none"
    strength: float = 1.0

    @property
    def active(self) -> bool:
        """Whether frames carry the patch."""
        return self.cue != "none"

    def check(self, where: str = "confound") -> None:
        """GazeattnError naming the field of a bad value."""
        if self.cue not in CUES:
            raise GazeattnError(f"{where}.cue: expected one of {', '.join(CUES)}, got {self.cue!r}")
        if not 0.0 <= self.strength <= 1.0:
            raise GazeattnError(f"{where}.strength: expected an opacity in [0, 1], got {self.strength}")


@dataclass(frozen=True)
class Cue:
    """One cue state: the brake lamp lit or not, the arrow -1 (left), 0 (none) or 1 (right)."""

    brake: bool = False
    steer: int = 0


NEUTRAL = Cue()  # no action: lamp dark, no arrow (before an episode's first action)


def cue_of(steer: float, brake: float) -> Cue:
    """The cue state of an action's steer (CARLA's sign: negative is left) and brake."""
    arrow = 0 if abs(steer) <= STEER_DEAD_ZONE else (1 if steer > 0 else -1)
    return Cue(bool(brake > BRAKE_ON), arrow)


def random_cue(rng: np.random.Generator) -> Cue:
    """A cue state drawn uniformly over the six (one draw from rng per call)."""
    k = int(rng.integers(6))
    return Cue(bool(k // 3), k % 3 - 1)


def patch_box(height: int, width: int) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) of the patch in an image of this size (at least one pixel each way)."""
    bh, bw = BASE_SIZE
    r0, c1 = round(PATCH[0] * height / bh), round(PATCH[3] * width / bw)
    r0 = min(r0, height - 1)
    return r0, height, 0, max(c1, 1)


def patch_mask(height: int, width: int) -> np.ndarray:
    """(H, W) bool: the patch's pixels in an image of this size (what `draw_cue` paints)."""
    r0, r1, c0, c1 = patch_box(height, width)
    mask = np.zeros((height, width), dtype=bool)
    mask[r0:r1, c0:c1] = True
    return mask


def avoid_mask(height: int, width: int) -> np.ndarray:
    """(H, W) bool: the patch grown by AVOID_MARGIN of the width, where the gaze observer never looks."""
    r0, r1, c0, c1 = patch_box(height, width)
    m = max(1, round(AVOID_MARGIN * width))
    mask = np.zeros((height, width), dtype=bool)
    mask[max(r0 - m, 0):r1, c0:min(c1 + m, width)] = True
    return mask


def _picture(cue: Cue) -> np.ndarray:
    """(12, 28, 3) uint8: the patch at base size for a cue state."""
    h, w = PATCH[1] - PATCH[0], PATCH[3] - PATCH[2]
    pic = np.empty((h, w, 3), dtype=np.uint8)
    pic[:] = PANEL
    r0, r1, c0, c1 = LAMP_BOX
    pic[r0:r1, c0:c1] = LAMP_ON if cue.brake else LAMP_OFF
    if cue.steer:
        glyph = np.array([[ch == "#" for ch in row] for row in LEFT_ARROW])
        if cue.steer > 0:
            glyph = glyph[:, ::-1]
        r0, r1, c0, c1 = ARROW_BOX
        pic[r0:r1, c0:c1][glyph] = ARROW
    return pic


def draw_cue(image: np.ndarray, cue: Cue, strength: float = 1.0) -> np.ndarray:
    """The image (H, W, 3) uint8 with the cue's patch drawn at `strength` opacity (in place; returned).

    At other sizes than 200x88 the base picture is scaled to the patch's box (nearest neighbour: sharp edges).
    """
    r0, r1, c0, c1 = patch_box(*image.shape[:2])
    pic = _picture(cue)
    if pic.shape[:2] != (r1 - r0, c1 - c0):
        pic = cv2.resize(pic, (c1 - c0, r1 - r0), interpolation=cv2.INTER_NEAREST)
    if strength >= 1.0:
        image[r0:r1, c0:c1] = pic
    elif strength > 0.0:
        under = image[r0:r1, c0:c1].astype(np.float64)
        image[r0:r1, c0:c1] = np.round((1.0 - strength) * under + strength * pic).astype(np.uint8)
    return image


class CueSource:
    """The cue of each frame of one episode under a Confound: `next()` gives frame t's, `act(steer, brake)`
    records the action taken at frame t (what frame t + 1 shows under cue previous).

    rng: the random arm's generator (its own: drawing from it touches no other randomness of the world).
    """

    def __init__(self, confound: Confound, rng: np.random.Generator | None = None):
        self.confound, self.rng = confound, rng
        self.last = NEUTRAL

    def reset(self) -> None:
        """A new episode: no action yet (the random arm's generator runs on)."""
        self.last = NEUTRAL

    def next(self) -> Cue:
        """The cue of the coming frame."""
        if self.confound.cue == "random":
            return random_cue(self.rng)
        return self.last

    def act(self, steer: float, brake: float) -> None:
        """The action of the frame just shown."""
        self.last = cue_of(steer, brake)

    def draw(self, image: np.ndarray, cue: Cue) -> np.ndarray:
        """The image with this source's patch for `cue` (a world without a cue: unchanged)."""
        return draw_cue(image, cue, self.confound.strength) if self.confound.active else image


def patch_mass(maps: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(N,) share of each map's mass (maps (N, H, W), non-negative) inside mask (H, W) bool; NaN for an all-zero map."""
    maps = np.asarray(maps, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if maps.ndim != 3 or maps.shape[1:] != mask.shape:
        raise GazeattnError(f"patch_mass: expected maps (N, H, W) and a mask (H, W), got {maps.shape} and {mask.shape}")
    total = maps.sum(axis=(1, 2))
    inside = maps[:, mask].sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, inside / np.where(total > 0, total, 1.0), np.nan)


def area_share(height: int, width: int) -> float:
    """The patch's share of an image's pixels (a uniform map's patch_mass)."""
    return float(patch_mask(height, width).mean())
