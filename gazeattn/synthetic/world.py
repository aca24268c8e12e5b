"""One episode of the world: the town, its lights, traffic and pedestrians, and the ego under the expert."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gazeattn.synthetic.actors import LightSchedule, Pedestrians, Traffic, red_light_stop
from gazeattn.synthetic.expert import PEDESTRIAN_GAP, VEHICLE_GAP, Controls, Expert, corridor_hit
from gazeattn.synthetic.junctions import RightOfWay
from gazeattn.synthetic.mesh import Faces, box_faces, concat_faces
from gazeattn.synthetic.route import TURN_IN, Route, plan_route
from gazeattn.synthetic.town import Town
from gazeattn.vocab import COMMAND_INDEX

__all__ = ["World", "Frame", "NONE_DISTANCE", "SUBSTEP"]

NONE_DISTANCE = 10.0  # metres before the route's end from which the command is 'none'
SUBSTEP = 0.05  # longest physics step (s)
STOPPED = 1.0  # m/s under which a held vehicle counts as waiting in traffic


def _substeps(dt: float) -> tuple[int, float]:
    n = max(1, math.ceil(dt / SUBSTEP - 1e-9))
    return n, dt / n


@dataclass
class Frame:
    """The ego's state and the expert's output at one frame."""

    t: float
    pos: np.ndarray  # (2,) world x, y
    yaw: float  # radians
    speed: float  # m/s
    acc: np.ndarray  # (2,) world acceleration m/s^2
    clean: Controls
    executed: Controls
    noise: bool
    command: int  # COMMAND_INDEX
    reason: str  # what limits the speed: free, light, vehicle, pedestrian, end
    s: float
    lateral: float  # metres left of the lane centre
    in_junction: bool

    @property
    def traffic(self) -> bool:
        """True when waiting at a light or in traffic (the paper's 'traffic' label)."""
        return self.speed < STOPPED and self.reason in ("light", "vehicle", "pedestrian")


class World:
    """An episode: the ego drives a route of `route_length` metres among `vehicles` cars and `pedestrians`.

    lead_in: if given, the ego starts that many metres before an intersection (short recordings then show
    junctions and lights); otherwise anywhere on a road. red_for: if given, that intersection's light is red
    for the ego's approach for the first red_for seconds. route: drive this route (a start/goal pair of the
    driving suite) instead of planning one; route_length and lead_in are then unused and draw nothing.
    """

    def __init__(self, town: Town, rng: np.random.Generator, route_length: float, vehicles: int, pedestrians: int,
                 noise_rate: float = 0.0, horizon_s: float = 600.0, lead_in: float | None = None,
                 red_for: float | None = None, route: Route | None = None):
        self.town = town
        self.rng = rng
        self.t = 0.0
        self.lights = LightSchedule(town, rng)
        start = None
        if route is None and lead_in is not None:  # start lead_in metres before an intersection with lights
            for _ in range(100):
                a, c = town.edges[rng.integers(len(town.edges))]
                start = (a, c) if rng.random() < 0.5 else (c, a)
                if town.is_junction(start[1]):
                    break
            span = float(np.linalg.norm(town.nodes[start[1]] - town.nodes[start[0]]))
            lead_in = min(max(span - lead_in, TURN_IN + 2.0), span - TURN_IN - 0.5)
        self.route = route if route is not None else plan_route(town, rng, route_length, start=start,
                                                                start_offset=lead_in)
        if red_for is not None and self.route.junctions:  # the first light turns green in red_for seconds
            self.lights.hold_red(self.route.junctions[0].light, red_for)
        self.ego = Expert(self.route, rng, noise_rate)
        self.traffic = Traffic(town, rng, vehicles, horizon_s * 10.0, avoid=self.route.points[0])
        self.peds = Pedestrians(town, rng, pedestrians)
        self.vehicle_id0 = town.num_objects  # object ids: town objects, then vehicles, then pedestrians
        self.ped_id0 = town.num_objects + len(self.traffic)
        self.right_of_way = RightOfWay(town)
        self._blocker = -1
        self._executed = Controls(0.0, 0.0, 1.0)

    def light_states(self) -> np.ndarray:
        """(L,) current state of every traffic light."""
        return self.lights.states(self.t)

    def give_way(self, states: np.ndarray) -> np.ndarray:
        """(1 + N,) where the ego (row 0) and each other vehicle must stop to give way at a junction (inf: none)."""
        s = np.concatenate(([self.ego.s], self.traffic.s))
        v = np.concatenate(([self.ego.v], self.traffic.v))
        return self.right_of_way.update(self.t, [self.route, *self.traffic.routes], s, v, states)

    def _stops(self, states: np.ndarray, give_way: float) -> dict[str, float]:
        ego, route = self.ego, self.route
        npc, _ = self.traffic.poses()
        s_vehicle = corridor_hit(route, ego.s, npc, 1.6, 25.0)
        self._blocker = -1
        if np.isfinite(s_vehicle):
            self._blocker = int(np.argmin(np.linalg.norm(npc - route.point(s_vehicle), axis=1)))
        return {
            "light": red_light_stop(route, ego.s, ego.v, states),
            "vehicle": min(s_vehicle - VEHICLE_GAP, give_way),
            "pedestrian": corridor_hit(route, ego.s, self.peds.on_road(), 1.8, 15.0) - PEDESTRIAN_GAP,
            "end": route.length - 1.0,
        }

    def command(self, s: float) -> int:
        """The planner's command at arc length s: the route's, and 'none' close to the destination."""
        if s >= self.route.length - NONE_DISTANCE:
            return COMMAND_INDEX["none"]
        return self.route.command(s)

    def observe(self, dt: float) -> Frame:
        """The frame at the current time: ego state and the expert's controls for the next dt seconds."""
        ego = self.ego
        states = self.light_states()
        clean, reason = ego.control(self._stops(states, self.give_way(states)[0]))
        executed, noise = ego.noisy(clean, _substeps(dt)[1])
        self._executed = executed
        j = self.route.next_junction(ego.s)
        return Frame(
            t=self.t, pos=ego.pos.copy(), yaw=ego.yaw, speed=ego.v, acc=ego.acc.copy(), clean=clean,
            executed=executed, noise=noise, command=self.command(ego.s), reason=reason, s=ego.s,
            lateral=ego.lateral_error(), in_junction=j is not None and j.s_entry <= ego.s <= j.s_exit,
        )

    def advance(self, dt: float, controls: Controls | None = None) -> None:
        """Simulate dt seconds in physics steps of at most SUBSTEP.

        Without controls the expert drives: the first step uses the controls of `observe`, later ones its own
        again. With controls (an agent's), they are held for all dt seconds, as CARLA holds a control.
        """
        ego = self.ego
        n, h = _substeps(dt)
        for k in range(n):
            states = self.light_states()
            give_way = self.give_way(states)
            if controls is not None:
                self._executed = controls
            elif k:
                clean, _ = ego.control(self._stops(states, give_way[0]))
                self._executed, _ = ego.noisy(clean, h)
            ego.apply(self._executed, h)
            npc, _ = self.traffic.poses()
            peds = self.peds.on_road()
            self.traffic.step(h, states, ego.pos, peds, self._blocker, give_way[1:])
            self.peds.step(h, np.concatenate([ego.pos[None], npc]))
            self.t += h

    def dynamic_faces(self, radius: float = np.inf) -> Faces:
        """Faces of the other vehicles and pedestrians within radius metres (the ego carries the camera: not drawn)."""
        pos, yaw = self.traffic.poses()
        ids = self.vehicle_id0 + np.arange(len(pos))
        near = np.linalg.norm(pos - self.ego.pos, axis=1) < radius
        pos, yaw, ids, colour = pos[near], yaw[near], ids[near], self.traffic.colour[near]
        parts = []
        if len(pos):
            deg = np.degrees(yaw)
            fwd = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
            z = np.zeros((len(pos), 1))
            parts += [
                box_faces(np.c_[pos, z], np.tile([4.0, 1.8, 0.3], (len(pos), 1)), deg, np.full((len(pos), 3), 25.0),
                          ids),
                box_faces(np.c_[pos, z + 0.3], np.tile([4.5, 1.9, 0.7], (len(pos), 1)), deg, colour, ids),
                box_faces(np.c_[pos - 0.3 * fwd, z + 1.0], np.tile([2.3, 1.7, 0.55], (len(pos), 1)), deg,
                          np.tile([60.0, 75.0, 90.0], (len(pos), 1)), ids, bottom=True),
            ]
        ppos = self.peds.positions()
        near = np.linalg.norm(ppos - self.ego.pos, axis=1) < radius
        ppos, pyaw, pcol = ppos[near], self.peds.yaws()[near], self.peds.colour[near]
        if len(ppos):
            ids = self.ped_id0 + np.flatnonzero(near)
            deg = np.degrees(pyaw)
            z = np.full((len(ppos), 1), 0.12)
            n = len(ppos)
            parts += [
                box_faces(np.c_[ppos, z], np.tile([0.3, 0.42, 0.85], (n, 1)), deg, np.full((n, 3), 45.0), ids),
                box_faces(np.c_[ppos, z + 0.85], np.tile([0.32, 0.5, 0.62], (n, 1)), deg, pcol, ids, bottom=True),
                box_faces(np.c_[ppos, z + 1.49], np.tile([0.22, 0.22, 0.26], (n, 1)), deg,
                          np.tile([225.0, 180.0, 150.0], (n, 1)), ids, bottom=True),
            ]
        faces = concat_faces(parts)
        order = np.argsort(faces.obj, kind="stable")  # each object's parts together, in build order
        return Faces(faces.verts[order], faces.normals[order], faces.colours[order], faces.obj[order])
