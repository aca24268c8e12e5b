"""Right of way inside junctions: which of the vehicles at a junction may enter it, and which give way.

A vehicle arrives at a junction when its centre comes within APPROACH metres of its stop point (`s_stop`, where
it halts for a red light) and joins the junction's queue behind those that arrived before it. Arrivals less than
TIE seconds apart are simultaneous: the one coming from the other's right goes first (priority to the right);
of two coming from opposite sides, a left turner lets the other go first; otherwise the earlier arrival does.
Two vehicles conflict when they come from different roads and their ways through the junction (their
footprints, widened by MARGIN, along their lane centres from the stop line to the curve's end) overlap
anywhere.

A vehicle is committed once its front is over its stop line, or once it could no longer stop before the line
braking at YELLOW_DECEL (actors.red_light_stop's commitment); it keeps its claim until its centre leaves the
junction's curve (`s_exit`). A vehicle that is not committed stops at its stop point while a conflicting
vehicle is committed, or is ahead of it in the queue and may go by its light. Where no light rules (a light
OFF) the queue alone decides: the first to arrive goes, the other waits until the junction is clear of it;
simultaneous arrivals go by priority to the right. Where a light rules, a vehicle it holds claims nothing, so
the light decides; the queue orders the vehicles one green lets go together (opposite approaches: the left turn
and the oncoming traffic), and a vehicle still clearing the junction when its light has changed keeps it.
The rule has no randomness: the same world gives the same decisions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeattn.synthetic.actors import COMMITTED, YELLOW_DECEL, red_light_stop
from gazeattn.synthetic.collisions import VEHICLE_HALF, Footprints, overlaps
from gazeattn.synthetic.route import TURN_IN, Junction, Route, route_along
from gazeattn.synthetic.town import Town, right_of
from gazeattn.vocab import COMMAND_INDEX

__all__ = ["RightOfWay", "Claim", "APPROACH", "TIE", "MARGIN"]

APPROACH = 20.0  # metres before its stop point where a vehicle arrives at a junction (it stops from 30 km/h in 11.5)
TIE = 1.0  # seconds: arrivals closer than this are simultaneous
MARGIN = 0.3  # metres added to each half extent of a footprint when two ways are tested for a conflict


@dataclass
class Claim:
    """A vehicle's claim on the junction it approaches or crosses."""

    junction: Junction
    t: float  # arrival time (s)
    committed: bool = False

    @property
    def move(self) -> tuple[int, int, int]:
        """(from node, junction node, to node)."""
        return self.junction.came_from, self.junction.node, self.junction.goes_to


class RightOfWay:
    """The queues of a town's junctions over one episode; `update` says who gives way (see the module docstring).

    Vehicles are rows 0..V-1 of each update (the World: row 0 the ego, row i + 1 traffic vehicle i).
    """

    def __init__(self, town: Town):
        self.town = town
        self.claims: dict[int, Claim] = {}
        self.queues: dict[int, list[int]] = {}  # junction node -> rows, first in priority first
        self._last: tuple | None = None  # (t, s, v, states, answer) of the last update

    def update(self, t: float, routes: list[Route], s: np.ndarray, v: np.ndarray, states: np.ndarray) -> np.ndarray:
        """(V,) arc length where each vehicle must stop to give way (its junction's stop point), inf where it may go.

        routes, s (V,), v (V,): each vehicle's route, arc length and speed at time t; states: the lights'.
        Arrivals and commitments are recorded, so calling it again at the same time gives the same answer.
        """
        last = self._last
        if last is not None and last[0] == t and all(np.array_equal(a, b) for a, b in zip(last[1:4], (s, v, states),
                                                                                            strict=True)):
            return last[4].copy()  # the World asks again at the same time (observe, then advance)
        for k, route in enumerate(routes):
            j = route.next_junction(float(s[k]))
            c = self.claims.get(k)
            if c is not None and c.junction is not j:
                self._leave(k)
                c = None
            if c is None and j is not None and s[k] >= j.s_stop - APPROACH:
                c = self._arrive(k, Claim(j, t))
            if c is not None and not c.committed:
                to_line = j.s_stop + COMMITTED - s[k]
                c.committed = bool(to_line < 0 or to_line < v[k] ** 2 / (2 * YELLOW_DECEL))
        goes = {k: c.committed or np.isinf(red_light_stop(routes[k], float(s[k]), float(v[k]), states))
                for k, c in self.claims.items()}
        stop = np.full(len(routes), np.inf)
        for k, c in self.claims.items():
            if c.committed:
                continue
            queue = self.queues[c.junction.node]
            ahead = queue[: queue.index(k)]
            for m in queue:
                other = self.claims[m]
                if m != k and (other.committed or (m in ahead and goes[m])) and self.conflict(c, other):
                    stop[k] = c.junction.s_stop
                    break
        self._last = (t, np.array(s, dtype=np.float64), np.array(v, dtype=np.float64), np.array(states), stop.copy())
        return stop

    def _arrive(self, k: int, claim: Claim) -> Claim:
        queue = self.queues.setdefault(claim.junction.node, [])
        at = len(queue)
        while at > 0 and claim.t - self.claims[queue[at - 1]].t < TIE and self._first(claim, self.claims[queue[at - 1]]):
            at -= 1
        queue.insert(at, k)
        self.claims[k] = claim
        return claim

    def _leave(self, k: int) -> None:
        c = self.claims.pop(k)
        self.queues[c.junction.node].remove(k)

    def _incoming(self, j: Junction) -> np.ndarray:
        p = self.town.nodes[j.node]
        d = p - self.town.nodes[j.came_from]
        return d / np.linalg.norm(d)

    def _first(self, a: Claim, b: Claim) -> bool:
        """True if a, arriving at the same time as b, goes first: from b's right, or b turns left across a."""
        da, db = self._incoming(a.junction), self._incoming(b.junction)
        if float(da @ -right_of(db)) > 0.5:  # a comes from b's right
            return True
        if float(da @ db) < -0.5:  # opposite sides
            left = COMMAND_INDEX["left"]
            return b.junction.command == left and a.junction.command != left
        return False

    def conflict(self, a: Claim, b: Claim) -> bool:
        """True if a and b come from different roads and their ways through the junction overlap."""
        if a.junction.came_from == b.junction.came_from:
            return False  # one lane: the vehicle behind follows the one ahead
        return _conflict(self.town, *sorted((a.move, b.move)))


_CONFLICTS: dict[tuple, bool] = {}  # (layout, move, move) -> conflict; the layout fixes the road geometry


def _conflict(town: Town, a: tuple[int, int, int], b: tuple[int, int, int]) -> bool:
    key = (town.layout, a, b)
    if key not in _CONFLICTS:
        wa, wb = _way(town, a), _way(town, b)
        half = (VEHICLE_HALF[0] + MARGIN, VEHICLE_HALF[1] + MARGIN)
        _CONFLICTS[key] = any(overlaps(p, half, y, wb).any() for p, y in zip(wa.centre, wa.yaw, strict=True))
    return _CONFLICTS[key]


def _way(town: Town, move: tuple[int, int, int]) -> Footprints:
    """Widened footprints every STEP metres along the lane centre of a move (from node, junction node, to node)
    through its junction, from its curve's entry (the front at the stop line) to its exit: the planner's own
    route of that move, independent of any vehicle's route."""
    a, n, _ = move
    span = float(np.linalg.norm(town.nodes[n] - town.nodes[a]))
    r = route_along(town, list(move), span - TURN_IN - 1.0)
    j = r.junctions[0]
    rows = np.arange(r.index(j.s_entry), r.index(j.s_exit) + 1)
    half = np.tile([VEHICLE_HALF[0] + MARGIN, VEHICLE_HALF[1] + MARGIN], (len(rows), 1))
    return Footprints(r.points[rows], half, r.heading[rows], np.arange(len(rows)))
