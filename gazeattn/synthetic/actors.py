"""Everything that moves besides the ego: traffic lights, other vehicles, pedestrians."""

from __future__ import annotations

import numpy as np

from gazeattn.synthetic.collisions import EGO_HALF
from gazeattn.synthetic.expert import PEDESTRIAN_GAP, VEHICLE_GAP, longitudinal, speed_limit
from gazeattn.synthetic.route import STEP, STOP_BEFORE_NODE, STOP_LINE_BEFORE_NODE, Route, plan_route
from gazeattn.synthetic.town import ROAD_HALF, SIDEWALK, Town, right_of

__all__ = ["LightSchedule", "Traffic", "Pedestrians", "GREEN", "YELLOW", "RED", "OFF", "red_light_stop"]

GREEN, YELLOW, RED = 0, 1, 2
OFF = 3  # a light out of service: no light rules the junction (the right of way does; synthetic/junctions.py)
GREEN_S, YELLOW_S, ALL_RED_S = 9.0, 2.5, 1.5
PERIOD = 2 * (GREEN_S + YELLOW_S + ALL_RED_S)


class LightSchedule:
    """Per-junction cycles: roads along x and along y take turns (green, yellow, all red); random phase each."""

    def __init__(self, town: Town, rng: np.random.Generator):
        self.town = town
        self.offset = rng.uniform(0, PERIOD, size=len(town.nodes))

    def hold_red(self, light: int, seconds: float) -> None:
        """Shift the phase of `light`'s junction so that this light is red from t=0 for `seconds` more."""
        remaining = min(seconds, PERIOD - GREEN_S - YELLOW_S)
        axis = self.town.light_axis[light]
        self.offset[self.town.light_node[light]] = (PERIOD - remaining - axis * PERIOD / 2) % PERIOD

    def states(self, t: float) -> np.ndarray:
        """(L,) state of every light at time t seconds: GREEN, YELLOW or RED."""
        phase = (t + self.offset[self.town.light_node] + self.town.light_axis * PERIOD / 2) % PERIOD
        return np.where(phase < GREEN_S, GREEN, np.where(phase < GREEN_S + YELLOW_S, YELLOW, RED))


# metres past the stop point where a vehicle's front reaches the stop line (1.05): past it, it goes on
COMMITTED = STOP_BEFORE_NODE - STOP_LINE_BEFORE_NODE - EGO_HALF[0]
YELLOW_DECEL = 6.0  # m/s^2: a vehicle stops for a yellow light if it can at this deceleration (8 is full brake)


def red_light_stop(route: Route, s: float, v: float, states: np.ndarray) -> float:
    """Arc length where a vehicle at s with speed v must stop for the next light, or inf if it may go.

    A vehicle that overshoots its stop point (braking lag, arc length in route-point steps) still stops until
    its front is at the stop line. A yellow light is a stop where the vehicle can stop before the stop line
    braking at YELLOW_DECEL, twice the planners' deceleration, so that a vehicle braking for it, lagging its
    plan, does not change its mind.
    """
    j = route.next_junction(s)
    if j is None or s > j.s_stop + COMMITTED:
        return np.inf
    state = states[j.light]
    if state == RED or (state == YELLOW and j.s_stop + COMMITTED - s > v * v / (2 * YELLOW_DECEL)):
        return j.s_stop
    return np.inf


class Traffic:
    """Other vehicles, each following its own random route on rails with the expert's speed rules (the right of
    way inside junctions included: synthetic/junctions.py)."""

    def __init__(self, town: Town, rng: np.random.Generator, count: int, horizon_m: float, avoid: np.ndarray):
        self.routes: list[Route] = []
        spawned: list[np.ndarray] = [np.asarray(avoid, dtype=np.float64)]
        tries = 0
        while len(self.routes) < count and tries < 20 * count + 20:
            tries += 1
            r = plan_route(town, rng, horizon_m)
            if min(np.linalg.norm(r.points[0] - p) for p in spawned) < 12.0:
                continue
            self.routes.append(r)
            spawned.append(r.points[0])
        n = len(self.routes)
        self.s = np.zeros(n)
        self.v = rng.uniform(0.0, 6.0, size=n)
        self.cruise = rng.uniform(6.5, 9.0, size=n)
        palette = np.array([[200, 30, 30], [30, 60, 160], [230, 230, 230], [20, 20, 25], [150, 150, 155],
                            [220, 180, 30], [40, 120, 60], [120, 60, 140]], dtype=np.float64)
        self.colour = palette[rng.integers(len(palette), size=n)]

    def __len__(self) -> int:
        return len(self.routes)

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 2) and yaws (N,) radians of the vehicles."""
        if not self.routes:
            return np.zeros((0, 2)), np.zeros(0)
        idx = [r.index(s) for r, s in zip(self.routes, self.s, strict=True)]
        pos = np.stack([r.points[i] for r, i in zip(self.routes, idx, strict=True)])
        yaw = np.array([r.heading[i] for r, i in zip(self.routes, idx, strict=True)])
        return pos, yaw

    def _windows(self, horizon: float) -> tuple[np.ndarray, np.ndarray]:
        """Route points (N, M, 2) and their arc lengths (N, M) in the `horizon` metres ahead of each vehicle."""
        m = max(1, int(horizon / STEP))
        pts, arcs = np.empty((len(self), m, 2)), np.empty((len(self), m))
        for i, r in enumerate(self.routes):
            idx = np.minimum(r.index(self.s[i]) + 1 + np.arange(m), len(r.s) - 1)
            pts[i], arcs[i] = r.points[idx], r.s[idx]
        return pts, arcs

    def step(self, dt: float, states: np.ndarray, ego_pos: np.ndarray, peds: np.ndarray, ego_blocker: int,
             give_way: np.ndarray) -> None:
        """Advance every vehicle by dt: speed rules against lights, the ego, each other and pedestrians.

        ego_blocker: the vehicle the ego waits for (-1 if none); that one ignores the ego, so neither deadlocks.
        give_way: (N,) arc length where each vehicle stops to give way at a junction (inf: none; RightOfWay).
        """
        if not len(self):
            return
        pos, _ = self.poses()
        n = len(self)
        pts, arcs = self._windows(25.0)
        everyone = np.concatenate([ego_pos[None], pos])  # row 0 the ego, row i + 1 vehicle i
        d2 = ((pts[:, :, None, :] - everyone[None, None]) ** 2).sum(-1)  # (N, M, N + 1)
        d2[np.arange(n), :, np.arange(n) + 1] = np.inf  # not oneself
        blocked, blocker = _first_hit(d2 < 1.6**2, arcs)
        mutual = (blocker > 0) & (blocker[np.maximum(blocker - 1, 0)] == np.arange(n) + 1) & (np.arange(n) < blocker - 1)
        blocked[mutual | ((blocker == 0) & (np.arange(n) == ego_blocker))] = np.inf  # the lower index goes first
        m_ped = int(15.0 / STEP)
        s_ped = np.full(n, np.inf)
        if len(peds):  # only vehicles within reach of a pedestrian's point (15 m ahead + 1.8 m) can meet one
            near = np.flatnonzero((((pos[:, None] - peds[None]) ** 2).sum(-1) < (15.0 + STEP + 1.8) ** 2).any(1))
            d2p = ((pts[near, :m_ped, None, :] - peds[None, None]) ** 2).sum(-1)
            s_ped[near], _ = _first_hit(d2p < 1.8**2, arcs[near, :m_ped])
        for i, r in enumerate(self.routes):
            stops = {
                "light": red_light_stop(r, self.s[i], self.v[i], states),
                "vehicle": min(blocked[i] - VEHICLE_GAP, give_way[i]),
                "pedestrian": s_ped[i] - PEDESTRIAN_GAP,
                "end": r.length - 1.0,
            }
            v_target, _ = speed_limit(r, self.s[i], stops, self.cruise[i])
            throttle, brake = longitudinal(v_target, self.v[i])
            acc = 4.0 * throttle - 8.0 * brake - 0.04 * self.v[i]
            v_new = max(0.0, self.v[i] + acc * dt)
            self.s[i] = min(self.s[i] + 0.5 * (self.v[i] + v_new) * dt, r.length)
            self.v[i] = v_new


def _first_hit(inside: np.ndarray, arcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For windows inside (N, M, K) (point m of window n near object k): the arc length (N,) of the first point
    near anything (inf if none) and that object's index (N,) (-1 if none)."""
    any_k = inside.any(axis=2)
    has = any_k.any(axis=1)
    first = any_k.argmax(axis=1)
    rows = np.arange(len(arcs))
    who = np.where(has, inside[rows, first].argmax(axis=1), -1)
    return np.where(has, arcs[rows, first], np.inf), who


class Pedestrians:
    """People walking along sidewalks; some cross the road mid-block when no vehicle is close."""

    def __init__(self, town: Town, rng: np.random.Generator, count: int, cross_rate: float = 0.01):
        self.town = town
        self.rng = rng
        self.cross_rate = cross_rate  # crossings started per pedestrian per second
        n = count
        self.edge = rng.integers(len(town.edges), size=n)
        a = town.nodes[[town.edges[e][0] for e in self.edge]]
        c = town.nodes[[town.edges[e][1] for e in self.edge]]
        self.length = np.linalg.norm(c - a, axis=1)
        self.start = a
        self.u = (c - a) / self.length[:, None]
        self.t = rng.uniform(ROAD_HALF + 1.0, self.length - ROAD_HALF - 1.0)
        self.side = rng.choice([-1.0, 1.0], size=n)
        self.lat = self.side * (ROAD_HALF + SIDEWALK * rng.uniform(0.3, 0.7, size=n))
        self.dir = rng.choice([-1.0, 1.0], size=n)
        self.speed = rng.uniform(0.9, 1.6, size=n)
        self.crossing = np.zeros(n, dtype=bool)
        clothes = np.array([[200, 40, 40], [40, 40, 160], [230, 200, 60], [30, 30, 30], [240, 240, 240],
                            [60, 140, 70], [160, 90, 40], [150, 60, 150]], dtype=np.float64)
        self.colour = clothes[rng.integers(len(clothes), size=n)]

    def __len__(self) -> int:
        return len(self.t)

    def positions(self) -> np.ndarray:
        """(N, 2) world positions."""
        return self.start + self.u * self.t[:, None] + right_of(self.u) * self.lat[:, None]

    def on_road(self) -> np.ndarray:
        """(K, 2) points of the carriageway the pedestrians take: where each one on the road or at its kerb stands,
        and every metre (or less) of the rest of each crossing's way over the road (the lanes it will cross)."""
        kerb = ROAD_HALF + 0.5
        here = self.positions()[np.abs(self.lat) < kerb]
        k = np.flatnonzero(self.crossing)
        if not len(k):
            return here
        target = -self.side[k] * (ROAD_HALF + SIDEWALK / 2)
        steps = int(np.ceil(2 * (ROAD_HALF + SIDEWALK)))  # at most 1 m apart over a whole crossing
        lat = self.lat[k, None] + (target - self.lat[k])[:, None] * np.linspace(0.0, 1.0, steps + 1)[None]  # (K, S)
        at = self.start[k] + self.u[k] * self.t[k, None]  # (K, 2) where each crossing meets the road's axis
        way = at[:, None] + right_of(self.u[k])[:, None] * lat[..., None]  # (K, S, 2)
        return np.concatenate([here, way[np.abs(lat) < kerb]])

    def yaws(self) -> np.ndarray:
        """(N,) headings in radians (walking direction)."""
        d = np.where(self.crossing[:, None], right_of(self.u) * -np.sign(self.side)[:, None], self.u * self.dir[:, None])
        return np.arctan2(d[:, 1], d[:, 0])

    def step(self, dt: float, vehicles: np.ndarray) -> None:
        """Advance by dt seconds; vehicles (V, 2) positions gate the start of crossings."""
        if len(self) == 0:
            return
        walk = ~self.crossing
        self.t[walk] += self.dir[walk] * self.speed[walk] * dt
        lo, hi = ROAD_HALF + 0.8, self.length - ROAD_HALF - 0.8
        turn = walk & ((self.t < lo) | (self.t > hi))
        self.dir[turn] *= -1.0
        self.t[walk] = np.clip(self.t, lo, hi)[walk]
        # crossing: move across towards the other sidewalk
        cross = self.crossing
        target = -self.side * (ROAD_HALF + SIDEWALK / 2)
        self.lat[cross] += np.sign(target[cross] - self.lat[cross]) * self.speed[cross] * dt
        done = cross & (np.abs(self.lat - target) < 0.1 + self.speed * dt)
        self.lat[done] = target[done]
        self.side[done] *= -1.0
        self.crossing[done] = False
        mid = walk & (self.t > STOP_BEFORE_NODE + 6.0) & (self.t < self.length - STOP_BEFORE_NODE - 6.0)
        start = mid & (self.rng.random(len(self)) < self.cross_rate * dt)
        if start.any():
            pos = self.positions()
            for k in np.flatnonzero(start):
                if len(vehicles) == 0 or np.min(np.linalg.norm(vehicles - pos[k], axis=1)) > 22.0:
                    self.crossing[k] = True
