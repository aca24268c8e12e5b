"""CIL-style photometric augmentation of the driving frames (brightness, contrast, blur, noise), keyed draws."""

from __future__ import annotations

import cv2
import numpy as np

from gazeattn.data.driving_batch import SCALE


class Photometric:
    """CIL-style photometric augmentation of an (H, W, 3) uint8 frame: brightness, contrast, blur, noise.

    The draws of a frame come from (seed, key), the key its EpochSampler key (`epoch * n + index`): the same
    whatever ran before, in any worker, so a resumed fit augments as the uninterrupted one.
    """

    def __init__(self, p: float = 0.5, brightness: float = 0.2, contrast: float = 0.3, blur: float = 1.5,
                 noise: float = 0.03, seed: int = 0) -> None:
        self.p, self.brightness, self.contrast, self.blur, self.noise = p, brightness, contrast, blur, noise
        self.seed = seed

    def __call__(self, rgb: np.ndarray, key: int) -> np.ndarray:
        """Augmented copy of an (H, W, 3) uint8 frame, drawn from (seed, key); float32 and in place throughout."""
        rng = np.random.default_rng([self.seed % 2**64, int(key)])
        img = np.multiply(rgb, SCALE, dtype=np.float32)
        if rng.random() < self.p:
            img += np.float32(rng.uniform(-self.brightness, self.brightness))
        if rng.random() < self.p:
            mean, gain = img.mean(), np.float32(rng.uniform(1 - self.contrast, 1 + self.contrast))
            img -= mean
            img *= gain
            img += mean
        if rng.random() < self.p:
            img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.1, self.blur))
        if rng.random() < self.p:
            noise = rng.standard_normal(img.shape, dtype=np.float32)
            noise *= np.float32(self.noise)
            img += noise
        img *= np.float32(255.0)
        np.clip(np.rint(img, out=img), 0, 255, out=img)
        return img.astype(np.uint8)
