"""The expert driver (the paper's CARLA autopilot): pure pursuit on the lane centre and rule-based speed control.

It stops at red (and catchable yellow) lights, behind vehicles, for pedestrians in its lane or about to cross
it, where it must give way inside a junction (synthetic/junctions.py), and at the end of its route. Optional
noise perturbs the executed steering (as the CIL data collector does); the recorded controls stay the clean ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeattn.synthetic.route import STEP, Route

__all__ = ["Expert", "Controls", "clamp", "corridor_hit", "speed_limit", "WHEELBASE", "MAX_STEER_DEG", "REASONS"]

WHEELBASE = 2.7
MAX_STEER_DEG = 40.0
CRUISE = 8.3  # m/s (30 km/h)
LAT_ACC = 2.2  # m/s^2 allowed in curves
DECEL = 3.0  # m/s^2 planned braking
VEHICLE_GAP = 7.5  # centre-to-centre distance kept to a stopped lead vehicle
PEDESTRIAN_GAP = 5.5
REASONS = ("free", "light", "vehicle", "pedestrian", "end")


def clamp(x: float, lo: float, hi: float) -> float:
    """x limited to [lo, hi] (a plain float; np.clip is slow on scalars)."""
    return float(min(max(x, lo), hi))


@dataclass
class Controls:
    """One frame of controls: steer [-1, 1], throttle [0, 1], brake [0, 1]."""

    steer: float
    throttle: float
    brake: float


def corridor_hit(route: Route, s: float, positions: np.ndarray, half_width: float, horizon: float) -> float:
    """Arc length of the nearest of positions (N, 2) within half_width of the route in (s, s + horizon]; inf if none."""
    if len(positions) == 0:
        return np.inf
    i0, i1 = route.index(s) + 1, route.index(s + horizon) + 1
    pts = route.points[i0:i1]
    if len(pts) == 0:
        return np.inf
    d2 = ((pts[:, None, :] - positions[None, :, :]) ** 2).sum(-1)  # (W, N)
    near = d2.min(axis=0) < half_width**2
    if not near.any():
        return np.inf
    first = d2.argmin(axis=0)[near].min()
    return float(route.s[i0 + first])


def speed_limit(route: Route, s: float, stops: dict[str, float], cruise: float = CRUISE) -> tuple[float, str]:
    """Target speed (m/s) at arc length s given stop points {reason: arc length}, and the binding reason."""
    i0, i1 = route.index(s), route.index(s + 30.0) + 1
    kappa = np.abs(route.curvature[i0:i1])
    v_curve = np.sqrt(LAT_ACC / np.maximum(kappa, 1e-6))
    ahead = np.maximum(route.s[i0:i1] - s, 0.0)
    v = min(cruise, float(np.min(np.sqrt(v_curve**2 + 2 * DECEL * ahead))))
    reason = "free"
    for name, s_stop in stops.items():
        gap = s_stop - s
        v_stop = 0.0 if gap < 0.25 else float(np.sqrt(2 * DECEL * (gap - 0.25)))
        if v_stop < v:
            v, reason = v_stop, name
    return v, reason


def longitudinal(v_target: float, v: float) -> tuple[float, float]:
    """Throttle and brake that move speed v towards v_target (m/s)."""
    if v_target < 0.05 and v < 0.6:
        return 0.0, 1.0
    err = v_target - v
    if err >= -0.3:
        return clamp(0.2 + 0.45 * err, 0.0, 0.85), 0.0
    return 0.0, clamp(-0.35 * err, 0.05, 1.0)


class Expert:
    """The ego vehicle under the autopilot: a kinematic bicycle driven by pure pursuit along `route`."""

    def __init__(self, route: Route, rng: np.random.Generator, noise_rate: float = 0.0, cruise: float = CRUISE):
        self.route = route
        self.rng = rng
        self.noise_rate = noise_rate  # noise events per second on the executed steering
        self.cruise = cruise
        self.pos = route.points[0].copy()
        self.yaw = float(route.heading[0])
        self.v = 0.0
        self.s = 0.0
        self.acc = np.zeros(2)
        self._noise_left = 0.0
        self._noise_len = 1.0
        self._noise_amp = 0.0

    def progress(self) -> None:
        """Update the arc length s to the route point nearest the vehicle (searching a window ahead)."""
        i = self.route.index(self.s)
        lo, hi = max(0, i - 4), min(len(self.route.s), i + 40)
        d2 = ((self.route.points[lo:hi] - self.pos) ** 2).sum(1)
        self.s = float(self.route.s[lo + int(d2.argmin())])

    def lateral_error(self) -> float:
        """Signed distance (m) of the vehicle from the lane centre, positive to the left of the route."""
        i = self.route.index(self.s)
        h = self.route.heading[i]
        d = self.pos - self.route.points[i]
        return float(d[0] * np.sin(h) - d[1] * np.cos(h))

    def steer(self) -> float:
        """Pure-pursuit steering [-1, 1] towards the lane-centre point one look-ahead distance on."""
        look = min(max(1.5 + 0.5 * self.v, 3.0), 12.0)
        target = self.route.point(self.s + look)
        d = target - self.pos
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        lx, ly = c * d[0] + s * d[1], -s * d[0] + c * d[1]
        alpha = np.arctan2(ly, lx)
        delta = np.arctan2(2.0 * WHEELBASE * np.sin(alpha), max(np.hypot(lx, ly), 1.0))
        return clamp(float(np.degrees(delta)) / MAX_STEER_DEG, -1.0, 1.0)

    def control(self, stops: dict[str, float]) -> tuple[Controls, str]:
        """Clean controls for the current state given stop points {reason: arc length}, and the stop reason."""
        v_target, reason = speed_limit(self.route, self.s, stops, self.cruise)
        throttle, brake = longitudinal(v_target, self.v)
        return Controls(self.steer(), throttle, brake), reason

    def noisy(self, clean: Controls, dt: float) -> tuple[Controls, bool]:
        """The executed controls: clean ones plus, during a noise event, a triangular steering perturbation."""
        if self._noise_left <= 0.0 and self.noise_rate > 0 and self.rng.random() < self.noise_rate * dt:
            self._noise_len = self._noise_left = float(self.rng.uniform(0.5, 1.5))
            self._noise_amp = float(self.rng.uniform(0.15, 0.4) * self.rng.choice([-1.0, 1.0]))
        if self._noise_left <= 0.0:
            return clean, False
        phase = 1.0 - self._noise_left / self._noise_len
        self._noise_left -= dt
        bump = self._noise_amp * (1.0 - abs(2.0 * phase - 1.0))
        return Controls(clamp(clean.steer + bump, -1.0, 1.0), clean.throttle, clean.brake), True

    def apply(self, ctl: Controls, dt: float) -> None:
        """Advance the bicycle model by dt seconds under the executed controls."""
        acc = 4.0 * ctl.throttle - 8.0 * ctl.brake - 0.04 * self.v - (0.1 if self.v > 0 else 0.0)
        v_new = max(0.0, self.v + acc * dt)
        delta = np.radians(ctl.steer * MAX_STEER_DEG)
        v_mid = 0.5 * (self.v + v_new)
        self.yaw += v_mid / WHEELBASE * np.tan(delta) * dt
        heading = np.array([np.cos(self.yaw), np.sin(self.yaw)])
        self.acc = heading * (v_new - self.v) / dt + np.array([-heading[1], heading[0]]) * v_mid**2 / WHEELBASE * np.tan(delta)
        self.pos = self.pos + heading * v_mid * dt
        self.v = v_new
        self.progress()

    @property
    def at_end(self) -> bool:
        return self.s >= self.route.length - 1.0 - STEP
