"""Route commands from the vehicle's own motion, for data sets that record the path but no planner's command.

The rule (docs/datasets.md): the command of frame t is read from the vehicle's heading change over the stretch
of path from `behind_m` metres behind it to `ahead_m` metres ahead of it (measured along the path, so a car
waiting at a stop line already carries the command of the turn it is about to take):

- |change| >= `turn_deg`: `left` (heading decreasing) or `right` (increasing);
- otherwise `follow`;
- where junctions are known (a per-frame flag), a turn counts only when the stretch reaches a junction (a bend
  of the road elsewhere stays `follow`, as CARLA's planner says), and a frame in a junction or less than
  `ahead_m` before one that does not turn is `straight` (so from 25 m before the junction to its exit, as the
  synthetic world's planner). Without junction flags `straight` is never derived.

Defaults (25 m ahead, 10 m behind, 45 degrees): a 90-degree junction turn of radius 5-20 m is `left`/`right`
from about 10-18 m before it to its exit, and a bend of radius 45 m or more never reaches the threshold
(35 m of it turn the heading by at most 44.6 degrees), nor does a lane change (its net change is nil).

Headings grow clockwise seen from above, as CARLA's yaw and a compass course do: positions are (x, y) in
CARLA / Unreal world axes (x forward, y right, left-handed) or (north, east) in metres; a positive change is a
right turn. Where a heading is given (yaw, GPS course) it is used, but only at frames where the vehicle moved
(a course read at a standstill is noise); else the heading is the direction of the path itself.
"""

from __future__ import annotations

import numpy as np

from gazeattn.vocab import COMMAND_INDEX

__all__ = ["AHEAD_M", "BEHIND_M", "TURN_DEG", "heading_change", "commands_from_track", "track_from_speed_course",
           "commands_from_speed_course"]

AHEAD_M = 25.0  # path ahead of the frame whose heading change makes its command
BEHIND_M = 10.0  # path behind it (the command holds to the turn's exit)
TURN_DEG = 45.0  # heading change of a turn
MIN_STEP_M = 0.01  # a step between frames shorter than this is a standstill
PATH_STEP_M = 0.5  # resampling step of a path whose heading is taken from its positions


def _path(xy: np.ndarray, heading_deg: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(arc length of each frame (N,), arc lengths (M,) and unwrapped headings (M,) in degrees along the path)."""
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    if heading_deg is not None:
        # a given heading counts where the vehicle moves into and out of the frame (not at a stop's first or
        # last frame, whose course a GPS reads at a standstill)
        moved = step >= MIN_STEP_M
        keep = np.concatenate([moved[:1], moved]) & np.concatenate([moved, moved[-1:]])
        if not keep.any():
            return s, np.array([0.0]), np.array([0.0])
        h = np.asarray(heading_deg, np.float64)[keep]
        return s, s[keep], np.degrees(np.unwrap(np.radians(h)))
    if s[-1] < PATH_STEP_M:
        return s, np.array([0.0]), np.array([0.0])
    keep = np.concatenate([[True], step >= MIN_STEP_M])  # positions where the vehicle stands count once
    grid = np.arange(0.0, s[-1] + PATH_STEP_M / 2, PATH_STEP_M)
    xs, ys = (np.interp(grid, s[keep], xy[keep, k]) for k in (0, 1))
    h = np.degrees(np.unwrap(np.arctan2(np.gradient(ys), np.gradient(xs))))
    return s, grid, h


def _check(xy, heading_deg, junction) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    xy = np.asarray(xy, np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise ValueError(f"xy: expected shape (N, 2) of positions in metres, got {xy.shape}")
    if not np.isfinite(xy).all():
        raise ValueError("xy: positions must be finite")
    for name, v in (("heading_deg", heading_deg), ("junction", junction)):
        if v is not None and np.shape(v) != (len(xy),):
            raise ValueError(f"{name}: expected shape ({len(xy)},) like xy, got {np.shape(v)}")
    if heading_deg is not None and not np.isfinite(heading_deg).all():
        raise ValueError("heading_deg: headings must be finite")
    return xy, heading_deg, None if junction is None else np.asarray(junction, bool)


def heading_change(xy, heading_deg=None, ahead_m: float = AHEAD_M, behind_m: float = BEHIND_M) -> np.ndarray:
    """Heading change (N,) in degrees (positive: clockwise, a right turn) from behind_m behind each frame to ahead_m
    ahead of it along the path of positions xy (N, 2) metres; headings (N,) degrees if given. Clipped at the ends."""
    xy, heading_deg, _ = _check(xy, heading_deg, None)
    s, s_path, h_path = _path(xy, heading_deg)
    return np.interp(s + ahead_m, s_path, h_path) - np.interp(s - behind_m, s_path, h_path)


def commands_from_track(
    xy,
    heading_deg=None,
    junction=None,
    ahead_m: float = AHEAD_M,
    behind_m: float = BEHIND_M,
    turn_deg: float = TURN_DEG,
) -> np.ndarray:
    """Command index (N,) int64 (vocab.COMMANDS: follow, left, right, straight) of each frame of a path xy (N, 2) m.

    heading_deg: (N,) yaw or course in degrees, clockwise (default: the path's own direction).
    junction: (N,) bool, the frame lies in a junction (default: unknown; then no `straight`, and every turn counts).
    """
    if not (ahead_m >= 0 and behind_m >= 0 and ahead_m + behind_m > 0):
        raise ValueError(f"ahead_m/behind_m: expected >= 0 and not both 0, got {ahead_m}/{behind_m}")
    if not 0 < turn_deg < 180:
        raise ValueError(f"turn_deg: expected a value in (0, 180), got {turn_deg!r}")
    xy, heading_deg, junction = _check(xy, heading_deg, junction)
    s, s_path, h_path = _path(xy, heading_deg)
    change = np.interp(s + ahead_m, s_path, h_path) - np.interp(s - behind_m, s_path, h_path)
    turn = np.abs(change) >= turn_deg
    out = np.full(len(xy), COMMAND_INDEX["follow"], np.int64)
    if junction is not None:
        s_junction = np.sort(s[junction])
        ends = np.searchsorted(s_junction, s + ahead_m, side="right")
        turn &= np.searchsorted(s_junction, s - behind_m, side="left") < ends  # the stretch reaches a junction
        ahead = np.searchsorted(s_junction, s, side="left") < ends  # ... and one lies at or ahead of the frame
        out[ahead & ~turn] = COMMAND_INDEX["straight"]
    out[turn & (change < 0)] = COMMAND_INDEX["left"]
    out[turn & (change > 0)] = COMMAND_INDEX["right"]
    return out


def track_from_speed_course(speed_mps, course_deg, fps: float) -> np.ndarray:
    """Positions (N, 2) = (north, east) metres from per-frame speed (N,) m/s and course (N,) degrees (0 north, 90 east),
    integrated at `fps` frames per second (each frame moves speed / fps along its course)."""
    speed = np.asarray(speed_mps, np.float64)
    course = np.radians(np.asarray(course_deg, np.float64))
    if speed.shape != course.shape or speed.ndim != 1:
        raise ValueError(f"speed_mps/course_deg: expected two (N,) arrays, got {speed.shape}/{course.shape}")
    if not fps > 0:
        raise ValueError(f"fps: expected > 0, got {fps!r}")
    step = np.clip(speed, 0.0, None)[:-1, None] / fps * np.stack([np.cos(course), np.sin(course)], axis=1)[:-1]
    return np.concatenate([np.zeros((1, 2)), np.cumsum(step, axis=0)])


def commands_from_speed_course(speed_mps: np.ndarray, course_deg: np.ndarray, fps: float) -> np.ndarray:
    """Command index (N,) of each frame from the per-frame speed (N,) m/s and course (N,) degrees (clockwise
    from north), sampled at `fps` (DR(eye)VE's files, BDD-A's vehicle data): the path integrated from them, the heading the course.
    A NaN speed counts as standing still; a NaN course holds the last known one (the first known, before it)."""
    course = np.asarray(course_deg, np.float64)
    known = np.flatnonzero(np.isfinite(course))
    if len(known) == 0:
        raise ValueError("course_deg: no finite course, so no heading to derive commands from")
    course = course[known[np.clip(np.searchsorted(known, np.arange(len(course)), side="right") - 1, 0, None)]]
    speed = np.nan_to_num(np.asarray(speed_mps, np.float64), nan=0.0)
    return commands_from_track(track_from_speed_course(speed, course, fps), course)
