"""Start/goal pairs of the CoRL2017 tasks in a town: routes of the world's planner, cut at a goal mid-road.

straight: no turn; one_turn: exactly one; navigation: two or more (navigation_dynamic drives the same pairs
as navigation, among traffic and pedestrians). Turns are the route's curves (at a junction or a corner). The
goal lies at least GOAL_CLEARANCE metres from every intersection centre, so it is on a straight road,
and its route length is drawn in the task's range. Pair k of a task and town is a function of
(town, seed, task, k) only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.episodes import rng_for
from gazeattn.synthetic.route import Route, plan_route
from gazeattn.synthetic.town import LAYOUTS, Town
from gazeattn.synthetic.weather import WEATHERS

__all__ = ["Task", "TASKS", "POPULATION", "draw_route", "curves", "check_names", "GOAL_CLEARANCE"]

GOAL_CLEARANCE = 12.0  # metres from every intersection centre
CURVING = 0.02  # 1/m: route points more curved than this belong to a turn


@dataclass(frozen=True)
class Task:
    """A CoRL2017 task: turns allowed (min, max), route length range (m), and traffic or not."""

    turns: tuple[int, int]
    length: tuple[float, float]
    dynamic: bool = False
    pairs_of: str | None = None  # the task whose start/goal pairs this one drives (None: its own)


TASKS: dict[str, Task] = {
    "straight": Task((0, 0), (60.0, 200.0)),
    "one_turn": Task((1, 1), (60.0, 250.0)),
    "navigation": Task((2, 99), (150.0, 450.0)),
    "navigation_dynamic": Task((2, 99), (150.0, 450.0), dynamic=True, pairs_of="navigation"),
}
# CoRL2017's other road users in navigation_dynamic (vehicles, pedestrians); every other task has none
POPULATION = {"Town01": (20, 50), "Town02": (15, 50)}


def check_names(town: str | None = None, weather: str | None = None, task: str | None = None) -> None:
    """GazeattnError naming the field of an unknown town, weather or task."""
    for field, value, known in (("town", town, LAYOUTS), ("weather", weather, WEATHERS), ("task", task, TASKS)):
        if value is not None and value not in known:
            raise GazeattnError(f"{field}: unknown {value!r}; choose from {', '.join(known)}")


def curves(route: Route) -> np.ndarray:
    """(C, 2) arc lengths (entry, exit) of the route's turns."""
    bent = np.abs(route.curvature) > CURVING
    edges = np.diff(np.r_[0, bent.astype(np.int8), 0])
    first, last = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return np.stack([route.s[first], route.s[last]], axis=1) if len(first) else np.zeros((0, 2))


def draw_route(town: Town, task: str, k: int, seed: int = 0, tries: int = 1000) -> Route:
    """Pair k of `task` in `town` (built with `seed`): the route from its start to its goal."""
    check_names(task=task)
    spec = TASKS[task]
    rng = rng_for(seed, f"pairs/{town.layout.name}/{spec.pairs_of or task}/{k}")
    lo, hi = spec.length
    for _ in range(tries):
        target = float(rng.uniform(lo, hi))
        route = plan_route(town, rng, hi + 100.0)
        turns_done = np.searchsorted(curves(route)[:, 1], route.s, side="right")
        clear = np.linalg.norm(route.points[:, None] - town.nodes[None], axis=2).min(axis=1) >= GOAL_CLEARANCE
        ok = clear & (turns_done >= spec.turns[0]) & (turns_done <= spec.turns[1]) & (route.s >= lo) & (route.s <= hi)
        if ok.any():
            goal = route.s[ok][np.argmin(np.abs(route.s[ok] - target))]
            return route.cut(float(goal))
    raise RuntimeError(f"{task}: no start/goal pair in {town.layout.name} after {tries} routes")
