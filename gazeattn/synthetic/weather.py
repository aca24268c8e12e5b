"""Weather presets named as CARLA's: sky, sun, ambient light, colour tint, fog, rain and wet roads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Weather", "WEATHERS", "TRAIN_WEATHERS", "TEST_WEATHERS", "get_weather"]


@dataclass(frozen=True)
class Weather:
    """Lighting and atmosphere of one preset; colours are RGB 0..255, the sun a direction (elevation, azimuth)."""

    name: str
    sky_top: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    sun_elevation: float  # degrees above the horizon
    sun_azimuth: float  # degrees, world yaw the light comes from
    ambient: float
    diffuse: float
    tint: tuple[float, float, float]
    fog_distance: float  # metres at which 63% of a colour is the horizon colour
    rain: float  # 0..1 streak density
    wetness: float  # 0..1 darkens and smooths the road

    def sun_vector(self) -> np.ndarray:
        """(3,) unit vector from the ground towards the sun (CARLA axes)."""
        el, az = np.radians(self.sun_elevation), np.radians(self.sun_azimuth)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])

    def shade(self, colours: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Lit colours (N, 3) of faces with base colours (N, 3) and unit normals (N, 3): ambient + Lambert, tinted."""
        lambert = np.clip(normals @ self.sun_vector(), 0.0, 1.0)
        light = self.ambient + self.diffuse * lambert
        return np.clip(colours * light[:, None] * np.asarray(self.tint), 0.0, 255.0)

    def fog(self, colours: np.ndarray, distance: np.ndarray) -> np.ndarray:
        """Colours (N, 3) blended towards the horizon colour with distance (N,) metres."""
        f = 1.0 - np.exp(-np.asarray(distance) / self.fog_distance)
        return colours * (1.0 - f[:, None]) + np.asarray(self.sky_horizon) * f[:, None]


WEATHERS: dict[str, Weather] = {
    w.name: w
    for w in (
        Weather("ClearNoon", (60, 120, 215), (175, 205, 240), 60, 30, 0.55, 0.55, (1.0, 1.0, 1.0), 450, 0.0, 0.0),
        Weather("CloudyNoon", (150, 155, 165), (205, 205, 210), 60, 30, 0.8, 0.15, (0.97, 0.97, 1.0), 260, 0.0, 0.0),
        Weather(
            "MidRainySunset", (95, 85, 100), (205, 150, 120), 12, 200, 0.62, 0.25, (1.05, 0.88, 0.8), 150, 0.45, 0.6
        ),
        Weather("HardRainNoon", (95, 100, 110), (150, 155, 162), 55, 30, 0.62, 0.1, (0.9, 0.93, 1.0), 85, 1.0, 1.0),
        Weather("WetNoon", (70, 125, 210), (180, 205, 235), 60, 30, 0.55, 0.5, (0.98, 0.98, 1.0), 380, 0.0, 0.85),
        Weather("ClearSunset", (80, 100, 175), (250, 165, 105), 9, 200, 0.45, 0.65, (1.12, 0.9, 0.72), 300, 0.0, 0.0),
        # CARLA's two test weathers of CoRL2017 (ids 4 and 14): only the driving suite's new-weather conditions
        Weather("WetCloudyNoon", (135, 142, 155), (195, 198, 205), 60, 30, 0.75, 0.2, (0.95, 0.97, 1.0), 230, 0.0, 0.8),
        Weather(
            "SoftRainSunset", (105, 95, 125), (230, 165, 125), 10, 200, 0.55, 0.35, (1.08, 0.9, 0.8), 190, 0.25, 0.5
        ),
    )
}
TEST_WEATHERS = ("WetCloudyNoon", "SoftRainSunset")  # held out of every training split
TRAIN_WEATHERS = tuple(name for name in WEATHERS if name not in TEST_WEATHERS)


def get_weather(name: str) -> Weather:
    """The preset called `name` (a CARLA weather name)."""
    if name not in WEATHERS:
        raise ValueError(f"weather: unknown preset {name!r}; choose from {', '.join(WEATHERS)}")
    return WEATHERS[name]
