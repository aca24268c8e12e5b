"""The high-level command of a leaderboard route: its RoadOptions as CIL commands, at the ego's GNSS position.

RoadOption (CARLA's `agents.navigation.local_planner`): VOID -1, LEFT 1, RIGHT 2, STRAIGHT 3, LANEFOLLOW 4,
CHANGELANELEFT 5, CHANGELANERIGHT 6. coiltraine's mapping to the CoRL2017 planner codes: LEFT 3, RIGHT 4,
STRAIGHT 5, everything else (lane following, lane changes, VOID) 2, i.e. the follow branch.

When a command holds: the leaderboard's global plan keeps the first waypoint of each stretch of one option (the
entry of a junction's LEFT, the exit back to LANEFOLLOW), so a turn's stretch runs from its entry to the next
entry of another option. The command is the turn's from COMMAND_DISTANCE (20 m) before its entry to that next
entry, as the synthetic world's planner gives its commands (20 m before a junction's curve until the curve's
end): the timing the agents learnt. Elsewhere: follow.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.route import COMMAND_DISTANCE
from gazeattn.vocab import command_from_cil

__all__ = ["ROAD_OPTIONS", "CIL_CODES", "command_of", "RouteCommands", "EARTH_RADIUS"]

ROAD_OPTIONS = {"VOID": -1, "LEFT": 1, "RIGHT": 2, "STRAIGHT": 3, "LANEFOLLOW": 4, "CHANGELANELEFT": 5,
                "CHANGELANERIGHT": 6}
OPTION_NAMES = {v: k for k, v in ROAD_OPTIONS.items()}
CIL_CODES = {"LEFT": 3.0, "RIGHT": 4.0, "STRAIGHT": 5.0}  # coiltraine's; any other option: 2.0 (follow)
FOLLOW_CODE = 2.0
EARTH_RADIUS = 6378137.0  # m, the equatorial radius the leaderboard converts locations to GPS with
LOOKAHEAD = 4  # plan segments searched ahead of the current one for the ego's position


def option_name(option: object) -> str:
    """The RoadOption name of an option: an Enum member of any RoadOption class (by its name), its int value or
    its name as a string; GazeattnError for anything else."""
    name = option if isinstance(option, str) else getattr(option, "name", None)
    if name is None:
        try:
            name = OPTION_NAMES.get(int(option))
        except (TypeError, ValueError):
            name = None
    if name not in ROAD_OPTIONS:
        raise GazeattnError(f"RoadOption: expected one of {', '.join(ROAD_OPTIONS)} (or its value), got {option!r}")
    return name


def command_of(option: object) -> int:
    """The command index (gazeattn.vocab.COMMANDS) of a RoadOption: left, right, straight, else follow."""
    return command_from_cil(CIL_CODES.get(option_name(option), FOLLOW_CODE))


class RouteCommands:
    """The commands along a leaderboard global plan [({'lat', 'lon', 'z'}, RoadOption), ...] (`_global_plan`), at
    the ego's GNSS (lat, lon): `command(lat, lon)` (see the module docstring). The ego's place on the route only
    moves forward, to the nearest of the next LOOKAHEAD segments, so a route that passes a place twice is
    followed in its order."""

    def __init__(self, plan: Sequence[tuple[dict, object]], ahead: float = COMMAND_DISTANCE) -> None:
        if not plan:
            raise GazeattnError("global plan: empty (the leaderboard sets it before the first step)")
        try:
            gps = np.array([[float(p["lat"]), float(p["lon"])] for p, _ in plan], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise GazeattnError("global plan: expected ({'lat', 'lon', 'z'}, RoadOption) entries") from None
        self.origin = gps[0]
        self.points = self.metres(gps)  # (N, 2)
        self.commands = [command_of(option) for _, option in plan]
        steps = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(steps)])  # (N,) arc length of each entry
        self.windows: list[tuple[float, float, int]] = []  # (from s, to s, command) of each turn
        follow = command_of("LANEFOLLOW")
        i = 0
        while i < len(plan):
            j = i + 1
            while j < len(plan) and self.commands[j] == self.commands[i]:
                j += 1
            if self.commands[i] != follow:
                self.windows.append((self.s[i] - ahead, self.s[min(j, len(plan) - 1)], self.commands[i]))
            i = j
        self.segment = 0

    def metres(self, gps: np.ndarray) -> np.ndarray:
        """(..., 2) east, north metres from the plan's first entry of (..., 2) (lat, lon) degrees."""
        d = np.radians(np.asarray(gps, dtype=np.float64) - self.origin)
        return np.stack([d[..., 1] * np.cos(np.radians(self.origin[0])), d[..., 0]], axis=-1) * EARTH_RADIUS

    def progress(self, lat: float, lon: float) -> float:
        """The ego's arc length (m) along the plan: its projection on the nearest segment ahead of the last one."""
        p = self.metres(np.array([lat, lon]))
        if len(self.points) == 1:
            return 0.0
        best = None
        for k in range(self.segment, min(self.segment + LOOKAHEAD, len(self.points) - 1)):
            a, b = self.points[k], self.points[k + 1]
            length = max(float(np.linalg.norm(b - a)), 1e-9)
            t = float(np.clip(np.dot(p - a, b - a) / length**2, 0.0, 1.0))
            dist = float(np.linalg.norm(a + t * (b - a) - p))
            if best is None or dist < best[0]:
                best = (dist, k, self.s[k] + t * length)
        self.segment = best[1]
        return best[2]

    def command(self, lat: float, lon: float) -> int:
        """The command index at the ego's GNSS position: a turn's within its window, else follow."""
        s = self.progress(lat, lon)
        for start, end, command in self.windows:
            if start <= s <= end:
                return command
        return command_of("LANEFOLLOW")
