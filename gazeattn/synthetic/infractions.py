"""Infractions of a drive and the ends of an episode, defined as CARLA's benchmarks define them (docs/driving.md).

Lane shares are CoRL2017's `intersection_otherlane` and `intersection_offroad` (targets columns 14, 15);
collisions come from gazeattn.synthetic.collisions. An episode ends at the goal (success), at a route
deviation, when blocked too long or at the time-out (and, for NoCrash, at a collision).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeattn.synthetic.actors import RED
from gazeattn.synthetic.collisions import EGO_HALF, Contacts
from gazeattn.synthetic.route import STOP_BEFORE_NODE, STOP_LINE_BEFORE_NODE, Route
from gazeattn.synthetic.town import LANE, ROAD_HALF
from gazeattn.synthetic.world import Frame, World

__all__ = ["INFRACTIONS", "ENDS", "lane_shares", "stop_line", "timeout_s", "red_lights_run", "Monitor", "Step",
           "HALF_WIDTH",
           "SUCCESS_RADIUS", "DEVIATION_M", "BLOCKED_S", "BLOCKED_SPEED", "OTHERLANE_SHARE", "OFFROAD_SHARE"]

HALF_WIDTH = EGO_HALF[1]  # half the ego's width (m)
KERB_OFFSET = ROAD_HALF - LANE  # lane centre to the centre line on the left, and to the kerb on the right
SUCCESS_RADIUS = 2.0  # CoRL2017: within 2 m of the goal
TIMEOUT_SPEED = 10.0 / 3.6  # CoRL2017: the route length at 10 km/h ...
TIMEOUT_EXTRA = 10.0  # ... plus 10 s
DEVIATION_M = 5.0  # metres from the route's lane centre that end the episode (a wrong turn, leaving the road)
BLOCKED_SPEED, BLOCKED_S = 0.1, 60.0  # slower than this (m/s) this long (s) ends it (leaderboard: 0.1, 180 s)
OTHERLANE_SHARE, OFFROAD_SHARE = 0.4, 0.3  # CoRL2017 thresholds of an opposite-lane / sidewalk intersection
RECOUNT_S = 2.0  # CoRL2017: after a counted lane intersection the next 20 frames (10 fps) are not counted

INFRACTIONS = ("collision_other", "collision_pedestrian", "collision_vehicle", "red_light", "opposite_lane",
               "sidewalk")
ENDS = ("goal", "collision", "route_deviation", "blocked", "timeout")


def lane_shares(lateral: float, in_junction: bool) -> tuple[float, float]:
    """Shares of the ego's width over the centre line and over a kerb (0, 0 inside intersections).

    lateral: metres left of the lane centre. CoRL2017's targets columns 14 and 15.
    """
    if in_junction:
        return 0.0, 0.0
    width = 2 * HALF_WIDTH
    opposite = np.clip(lateral + HALF_WIDTH - KERB_OFFSET, 0.0, width) / width
    right = np.clip(-lateral + HALF_WIDTH - KERB_OFFSET, 0.0, width) / width
    left = np.clip(lateral + HALF_WIDTH - KERB_OFFSET - 2 * LANE, 0.0, width) / width  # over the far kerb
    return float(opposite), float(max(right, left))


def stop_line(s_stop: float) -> float:
    """Arc length of a junction's stop line, given where the vehicle centre halts for it (s_stop)."""
    return s_stop + STOP_BEFORE_NODE - STOP_LINE_BEFORE_NODE


def timeout_s(route_length: float) -> float:
    """CoRL2017's time-out (s) of a route of route_length metres."""
    return route_length / TIMEOUT_SPEED + TIMEOUT_EXTRA


def red_lights_run(route: Route, front0: float, front1: float, states: np.ndarray) -> int:
    """Stop lines of red lights that the ego's front crossed going from arc length front0 to front1."""
    return sum(1 for j in route.junctions if front0 < stop_line(j.s_stop) <= front1 and states[j.light] == RED)


@dataclass
class Step:
    """One step's infractions {kind: count}, and the end of the episode if it ended (an ENDS name or None)."""

    infractions: dict[str, int]
    end: str | None = None
    distance_to_goal: float = 0.0
    progress: float = 0.0  # route completion 0..1


class Monitor:
    """Infractions and the end of one episode of a World, frame by frame; `totals` counts each kind."""

    def __init__(self, world: World, timeout: float, end_on_collision: bool = False):
        self.world, self.timeout, self.end_on_collision = world, timeout, end_on_collision
        self.totals = dict.fromkeys(INFRACTIONS, 0)
        self.contacts = Contacts(world)
        self.best_s = 0.0  # furthest route progress (m)
        self.distance = 0.0  # metres driven
        self._front = world.ego.s + EGO_HALF[0]
        self._pos = world.ego.pos.copy()
        self._still_since = world.t
        self._lane_at = {"opposite_lane": -np.inf, "sidewalk": -np.inf}

    def moved_to(self, pos: np.ndarray) -> None:
        """The ego was put back at pos (stopped by a static object): the odometer starts from there."""
        self._pos = np.asarray(pos, dtype=np.float64).copy()

    def update(self, frame: Frame) -> Step:
        """The step that has just brought the world to its current time, whose Frame is `frame`."""
        w = self.world
        ego, route, t = w.ego, w.route, w.t
        found = dict.fromkeys(INFRACTIONS, 0)
        for name, n in zip(INFRACTIONS[:3], self.contacts.update(w), strict=True):
            found[name] = int(n)
        front = ego.s + EGO_HALF[0]
        found["red_light"] = red_lights_run(route, self._front, front, w.light_states())
        self._front = max(self._front, front)
        for name, share, limit in zip(("opposite_lane", "sidewalk"), lane_shares(frame.lateral, frame.in_junction),
                                      (OTHERLANE_SHARE, OFFROAD_SHARE), strict=True):
            if share > limit and t - self._lane_at[name] >= RECOUNT_S - 1e-9:
                found[name], self._lane_at[name] = 1, t
        for k, n in found.items():
            self.totals[k] += n
        self.best_s = max(self.best_s, ego.s)
        self.distance += float(np.linalg.norm(ego.pos - self._pos))
        self._pos = ego.pos.copy()
        if ego.v >= BLOCKED_SPEED:
            self._still_since = t
        to_goal = float(np.linalg.norm(ego.pos - route.points[-1]))
        end = None
        if to_goal <= SUCCESS_RADIUS:
            end = "goal"
        elif self.end_on_collision and any(found[k] for k in INFRACTIONS[:3]):
            end = "collision"
        elif np.linalg.norm(ego.pos - route.point(ego.s)) > DEVIATION_M:
            end = "route_deviation"
        elif t - self._still_since >= BLOCKED_S:
            end = "blocked"
        elif t >= self.timeout - 1e-9:
            end = "timeout"
        progress = 1.0 if end == "goal" else min(self.best_s / route.length, 1.0)
        return Step(found, end, to_goal, progress)
