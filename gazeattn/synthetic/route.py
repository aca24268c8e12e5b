"""Routes of random turns on a town's lanes: a dense lane-centre polyline with its junctions and commands."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gazeattn.synthetic.town import LANE, ROAD_HALF, Town, right_of
from gazeattn.vocab import COMMAND_INDEX

__all__ = ["Junction", "Route", "plan_route", "route_along", "TURN_IN", "COMMAND_DISTANCE"]

TURN_IN = 7.0  # a turn's curve starts this far before the junction centre and ends as far after it
COMMAND_DISTANCE = 20.0  # metres before a junction's curve at which the planner gives its command
STEP = 0.5  # metres between route points
STOP_LINE_BEFORE_NODE = ROAD_HALF + 0.9  # a junction's stop line, this far before its centre
# a vehicle's centre halts this far before a junction centre: 1 m before the stop line, half a car length back
STOP_BEFORE_NODE = STOP_LINE_BEFORE_NODE + 1.0 + 2.3


@dataclass
class Junction:
    """A junction on the route: its command, the arc lengths of its curve and of the red-light stop point, and
    the move through it (from node `came_from` to node `goes_to`)."""

    node: int
    command: int  # COMMAND_INDEX of left, right or straight
    s_entry: float
    s_exit: float
    s_stop: float  # where the vehicle centre halts for a red light
    light: int  # row in the town's light arrays of the light facing this approach
    came_from: int = -1
    goes_to: int = -1

    @property
    def s_command(self) -> float:
        return self.s_entry - COMMAND_DISTANCE


@dataclass
class Route:
    """Lane-centre points (M, 2) every STEP metres, headings (M,) rad, arc lengths (M,), curvature (M,) 1/m."""

    points: np.ndarray
    heading: np.ndarray
    s: np.ndarray
    curvature: np.ndarray
    junctions: list[Junction] = field(default_factory=list)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def index(self, s: float) -> int:
        """Row of the route point at arc length s (clamped)."""
        return min(max(int(s / STEP + 0.5), 0), len(self.s) - 1)

    def point(self, s: float) -> np.ndarray:
        """(2,) lane-centre point at arc length s (clamped to the route)."""
        return self.points[self.index(s)]

    def command(self, s: float) -> int:
        """High-level command index at arc length s: the next junction's turn when close, else follow."""
        for j in self.junctions:
            if j.s_command <= s <= j.s_exit:
                return j.command
            if s < j.s_command:
                break
        return COMMAND_INDEX["follow"]

    def cut(self, s: float) -> Route:
        """The route up to arc length s: its points to there and the junctions completely passed by then."""
        keep = self.s <= s + 1e-9
        return Route(self.points[keep], self.heading[keep], self.s[keep], self.curvature[keep],
                     [j for j in self.junctions if j.s_exit <= self.s[keep][-1]])

    def next_junction(self, s: float) -> Junction | None:
        """The first junction whose curve has not yet been left at arc length s."""
        for j in self.junctions:
            if s <= j.s_exit:
                return j
        return None


def _bezier(p0, c, p2, n: int = 24) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * c + t**2 * p2


def _resample(poly: np.ndarray, cum: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points every STEP metres along a polyline with cumulative lengths cum, their headings and arc lengths."""
    keep = np.r_[True, np.diff(cum) > 1e-9]
    poly, cum = poly[keep], cum[keep]
    s = np.arange(0.0, cum[-1] + 1e-9, STEP)
    pts = np.stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])], axis=1)
    d = np.gradient(pts, axis=0)
    return pts, np.unwrap(np.arctan2(d[:, 1], d[:, 0])), s


def _turn_command(town: Town, prev: int, cur: int, nxt: int) -> int:
    """COMMAND_INDEX of the move prev -> cur -> nxt: straight, right or left."""
    p = town.nodes[cur]
    d_in = (p - town.nodes[prev]) / np.linalg.norm(p - town.nodes[prev])
    d_out = (town.nodes[nxt] - p) / np.linalg.norm(town.nodes[nxt] - p)
    cross = d_in[0] * d_out[1] - d_in[1] * d_out[0]
    if abs(cross) < 0.5:
        return COMMAND_INDEX["straight"]
    return COMMAND_INDEX["right"] if cross > 0 else COMMAND_INDEX["left"]


def plan_route(town: Town, rng: np.random.Generator, length: float, start: tuple[int, int] | None = None,
               start_offset: float | None = None, tally: dict[int, int] | None = None) -> Route:
    """A route of about `length` metres of random turns (no U-turns) from a point on edge `start` (from, to).

    tally: junction commands given so far (COMMAND_INDEX -> count), updated with this route's; when given, each
    junction takes the move whose command is least counted (ties drawn at random), so turns stay balanced.
    """
    if start is None:
        a, c = town.edges[rng.integers(len(town.edges))]
        start = (a, c) if rng.random() < 0.5 else (c, a)
    prev, cur = start
    span = float(np.linalg.norm(town.nodes[cur] - town.nodes[prev]))
    if start_offset is None:
        start_offset = rng.uniform(TURN_IN + 2.0, span - TURN_IN - COMMAND_DISTANCE - 2.0)
    nodes = [prev, cur]
    total = span - start_offset
    planned = dict(tally) if tally is not None else {}
    while total < length + 2 * TURN_IN:
        options = [m for m in town.neighbours[cur] if m != prev] or [prev]
        if tally is not None and town.is_junction(cur) and len(options) > 1:
            used = [planned.get(_turn_command(town, prev, cur, m), 0) for m in options]
            options = [m for m, n in zip(options, used, strict=True) if n == min(used)]
        nxt = options[rng.integers(len(options))]
        if town.is_junction(cur):
            command = _turn_command(town, prev, cur, nxt)
            planned[command] = planned.get(command, 0) + 1
        total += float(np.linalg.norm(town.nodes[nxt] - town.nodes[cur]))
        prev, cur = cur, nxt
        nodes.append(nxt)
    route = route_along(town, nodes, start_offset, length)
    for j in route.junctions if tally is not None else ():  # only the junctions the route keeps count
        tally[j.command] = tally.get(j.command, 0) + 1
    return route


def route_along(town: Town, nodes: list[int], start_offset: float, length: float = np.inf) -> Route:
    """The route through the node sequence `nodes` (each one a neighbour of the one before), starting
    start_offset metres from nodes[0] towards nodes[1] on the right-hand lane, cut at `length` metres; it ends
    TURN_IN before its last node."""
    prev, cur = nodes[0], nodes[1]
    span = float(np.linalg.norm(town.nodes[cur] - town.nodes[prev]))
    d0 = (town.nodes[cur] - town.nodes[prev]) / span
    poly = [town.nodes[prev] + d0 * start_offset + right_of(d0) * LANE]
    marks = []  # (poly index of entry, poly index of exit, node, command, light row, from node, to node)
    light_row = {int(o): k for k, o in enumerate(town.light_obj)}
    for nxt in nodes[2:]:
        p = town.nodes[cur]
        d_in = (p - town.nodes[prev]) / np.linalg.norm(p - town.nodes[prev])
        d_out = (town.nodes[nxt] - p) / np.linalg.norm(town.nodes[nxt] - p)
        entry = p - d_in * TURN_IN + right_of(d_in) * LANE
        exit_ = p + d_out * TURN_IN + right_of(d_out) * LANE
        command = _turn_command(town, prev, cur, nxt)
        i0 = len(poly)
        if command == COMMAND_INDEX["straight"]:
            poly += [entry, exit_]
        else:
            corner = entry + d_in * float(np.dot(exit_ - entry, d_in))
            poly += list(_bezier(entry, corner, exit_))
        if town.is_junction(cur):
            marks.append((i0, len(poly) - 1, cur, command, light_row[town.lights[(prev, cur)]], prev, nxt))
        prev, cur = cur, nxt
    d_last = (town.nodes[cur] - town.nodes[prev]) / np.linalg.norm(town.nodes[cur] - town.nodes[prev])
    poly.append(town.nodes[cur] - d_last * TURN_IN + right_of(d_last) * LANE)
    poly_arr = np.asarray(poly, dtype=np.float64)
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(poly_arr, axis=0), axis=1))]
    pts, heading, s = _resample(poly_arr, cum)
    keep = s <= length  # cut to the asked length; only junctions passed completely remain
    pts, heading, s = pts[keep], heading[keep], s[keep]
    junctions = [
        Junction(node=n, command=cmd, s_entry=float(cum[i0]), s_exit=float(cum[i1]),
                 s_stop=float(cum[i0]) - (STOP_BEFORE_NODE - TURN_IN), light=lr, came_from=a, goes_to=b)
        for i0, i1, n, cmd, lr, a, b in marks
        if cum[i1] <= s[-1]
    ]
    return Route(pts, heading, s, curvature=np.gradient(heading) / STEP, junctions=junctions)
