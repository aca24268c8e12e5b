"""The human gaze model (the paper's VR drivers): a stochastic, task-driven observer.

Each frame it yields one 3D gaze point in world coordinates. Gaze moves in fixations (gamma-distributed
durations) joined by one-frame saccades; a fixation follows its target as it moves (smooth pursuit). Targets are
what a driver needs and can see in the roof camera: the road's far point, the far point of the intended turn
(or the crossing road when going straight), the lead vehicle, the light when approaching, pedestrians near the
road; now and then a distractor, far more often while waiting at a light ('traffic' frames). Blinks lose the
tracker (NaN rows) and brief glances to the side (mirrors) put about 1-2% of frames outside the camera's view.

In the confounded world (gazeattn.synthetic.confound) the observer is given the cue patch's neighbourhood to
avoid: a point projecting there counts as not visible (never a target, a pursuit there ends), a saccade whose
half-way point lands there jumps straight to its target, and a fixation's jitter that would carry it there is
dropped, so no gaze row of a recording falls inside the patch (the one unchecked point, the fallback when
nothing is visible, is the road 15 m straight ahead: the image's centre column, far from a corner patch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeattn.geometry import project
from gazeattn.synthetic.expert import clamp
from gazeattn.synthetic.town import DISTRACTORS, KINDS, LANE, ROAD_HALF, right_of
from gazeattn.synthetic.world import Frame, World
from gazeattn.vocab import COMMAND_INDEX

__all__ = ["Observer", "Glance", "TARGETS"]

TARGETS = ("road", "turn", "vehicle", "light", "pedestrian", "distractor", "offview")
# mean fixation durations (s) while driving and while waiting in traffic
_DURATION = {
    "road": (0.5, 0.7), "turn": (0.45, 0.6), "vehicle": (0.45, 0.8), "light": (0.4, 0.7),
    "pedestrian": (0.5, 0.8), "distractor": (0.35, 0.8), "offview": (0.4, 0.6),
}  # fmt: skip
BLINK_RATE = 0.12  # blinks per second, 2-5 lost frames each: about 1.5% NaN rows
# share of fixation choices that glance outside the camera's view (mirrors, side windows): with ~0.5 s
# fixations this puts about 1.4% of frames outside the image, the paper's 1.36%
OFFVIEW_RATE = 0.02
_DISTRACTOR_KINDS = np.array([KINDS.index(k) for k in DISTRACTORS])


@dataclass
class Glance:
    """One frame of gaze: the world point (3,) (NaN when the tracker lost the eye), what it is on, its object id."""

    point: np.ndarray
    target: str  # a TARGETS name, 'saccade' or 'lost'
    obj: int  # object id in the world (0: ground/road or none)


@dataclass
class _Target:
    kind: str
    ref: int  # object id, vehicle/pedestrian index, or route arc length offset (road/turn)
    point: np.ndarray


class Observer:
    """A driver's eyes at `fps`; `look(world, frame, pose, K, ids)` gives the Glance of that frame.

    avoid: (H, W) bool pixels of the camera image never looked at (the confound's patch and its margin; None:
    none), at the size of the id buffers `look` gets.
    """

    def __init__(self, rng: np.random.Generator, fps: float, avoid: np.ndarray | None = None):
        self.rng = rng
        self.fps = fps
        self.avoid = avoid
        self.blink_rate = BLINK_RATE
        self.offview_rate = OFFVIEW_RATE
        self.current: _Target | None = None
        self.left = 0
        self.blink = 0
        self.last = np.full(3, np.nan)

    # candidate targets ----------------------------------------------------------------------------------------
    def _candidates(self, world: World, frame: Frame, visible) -> list[tuple[_Target, float]]:
        route, s, v = world.route, frame.s, frame.speed
        waiting = frame.traffic
        out: list[tuple[_Target, float]] = []
        ahead = clamp(2.0 * v + 10.0, 10.0, 28.0)
        out.append((_Target("road", 0, self._road_point(world, s + ahead)), 0.6 if waiting else 3.0))
        j = route.next_junction(s)
        cmd = frame.command
        if j is not None and s >= j.s_command and not waiting:
            if cmd in (COMMAND_INDEX["left"], COMMAND_INDEX["right"]):
                mid = 0.5 * (j.s_entry + j.s_exit)
                for s_at, w in ((mid, 2.5), (j.s_exit, 3.0), (j.s_exit + 6.0, 3.0), (j.s_exit + 15.0, 2.0)):
                    out.append((_Target("turn", 0, self._road_point(world, s_at)), w))  # where the turn leads
                if cmd == COMMAND_INDEX["left"]:  # oncoming traffic across the junction, on the left
                    i = route.index(j.s_entry)
                    d_in = np.array([np.cos(route.heading[i]), np.sin(route.heading[i])])
                    p = world.town.nodes[j.node] + d_in * 14.0 - right_of(d_in) * LANE
                    out.append((_Target("turn", 0, np.r_[p, 0.6]), 1.5))
            elif cmd == COMMAND_INDEX["straight"]:
                i = route.index(j.s_entry)
                d_in = np.array([np.cos(route.heading[i]), np.sin(route.heading[i])])
                node = world.town.nodes[j.node]
                for side in (-1.0, 1.0):  # look along the crossing road, both ways
                    p = node + right_of(d_in) * side * 14.0 + d_in * LANE * side
                    out.append((_Target("turn", 0, np.r_[p, 0.6]), 1.0))
                out.append((_Target("turn", 0, self._road_point(world, j.s_exit + 8.0)), 1.2))
        if j is not None and j.s_stop - s < 45.0:
            oid = int(world.town.light_obj[j.light])
            out.append((_Target("light", oid, world.town.obj_centre[oid]), 1.0 if waiting else 2.0))
        pos, _ = world.traffic.poses()
        if len(pos):
            lead = self._lead(world, s, pos)
            for i in range(len(pos)):
                d = np.linalg.norm(pos[i] - frame.pos)
                if d < 40.0:
                    w = 3.0 if i == lead else (0.6 if waiting else 0.4)
                    out.append((_Target("vehicle", i, np.r_[pos[i], 0.85]), w))
        ppos = world.peds.positions()
        if len(ppos):
            d = np.linalg.norm(ppos - frame.pos, axis=1)
            lat = np.abs(world.peds.lat)
            for k in np.flatnonzero(d < 30.0):
                w = 4.0 if world.peds.crossing[k] else (0.5 if lat[k] < ROAD_HALF + 1.0 else 0.15)
                out.append((_Target("pedestrian", int(k), np.r_[ppos[k], 1.15]), w))
        town = world.town
        dd = np.linalg.norm(town.obj_centre[:, :2] - frame.pos, axis=1)
        cand = np.flatnonzero(np.isin(town.obj_kind, _DISTRACTOR_KINDS) & (dd < 40.0))
        pts = np.stack([t.point for t, _ in out])
        objs = np.array([self._obj(world, t) for t, _ in out])
        out = [c for c, good in zip(out, visible(pts, objs), strict=True) if good]
        cand = cand[visible(town.obj_centre[cand], cand)] if len(cand) else cand
        if len(cand):  # a fixed share of attention over the nearest visible distractors
            cand = cand[np.argsort(dd[cand])[:12]]
            share = (3.5 if waiting else 0.3) / len(cand)
            out += [(_Target("distractor", int(o), town.obj_centre[o]), share) for o in cand]
        return out

    @staticmethod
    def _road_point(world: World, s: float) -> np.ndarray:
        return np.r_[world.route.point(min(s, world.route.length)), 0.4]

    @staticmethod
    def _lead(world: World, s: float, pos: np.ndarray) -> int:
        route = world.route
        i0, i1 = route.index(s) + 1, route.index(s + 40.0) + 1
        pts = route.points[i0:i1]
        if len(pts) == 0:
            return -1
        d2 = ((pts[:, None] - pos[None]) ** 2).sum(-1)
        near = np.flatnonzero(d2.min(0) < 1.8**2)
        if len(near) == 0:
            return -1
        return int(near[np.argmin(d2.argmin(0)[near])])

    def _offview_point(self, frame: Frame) -> np.ndarray:
        side = self.rng.choice([-1.0, 1.0])
        ang = frame.yaw + side * np.radians(self.rng.uniform(75, 120))
        dist = self.rng.uniform(3.0, 8.0)
        return np.r_[frame.pos + dist * np.array([np.cos(ang), np.sin(ang)]), 1.2]

    def _update(self, world: World, target: _Target, frame: Frame) -> np.ndarray | None:
        """The target's current point, or None when it is gone."""
        if target.kind == "vehicle":
            pos, _ = world.traffic.poses()
            return np.r_[pos[target.ref], 0.85]
        if target.kind == "pedestrian":
            return np.r_[world.peds.positions()[target.ref], 1.15]
        if target.kind == "road":
            ahead = clamp(2.0 * frame.speed + 10.0, 10.0, 28.0)
            return self._road_point(world, frame.s + ahead)
        return target.point

    def _obj(self, world: World, target: _Target) -> int:
        if target.kind == "vehicle":
            return world.vehicle_id0 + target.ref
        if target.kind == "pedestrian":
            return world.ped_id0 + target.ref
        if target.kind in ("light", "distractor"):
            return target.ref
        return 0

    # one frame ------------------------------------------------------------------------------------------------
    def look(self, world: World, frame: Frame, pose: np.ndarray, K: np.ndarray, ids: np.ndarray) -> Glance:
        """The gaze of this frame, given the world, the ego's frame, the roof camera (pose (4, 4), K (3, 3)) and
        the object ids (H, W) of its rendered frame: only what is visible in that image is looked at."""
        height, width = ids.shape

        def visible(pts: np.ndarray, objs: np.ndarray) -> np.ndarray:
            """Points (N, 3) that project into the image onto their own object ids (N,) (0: ground/road)."""
            uv, ok = project(pts, pose, K, width, height)
            px = np.where(ok[:, None], uv, 0.0).astype(np.int64)
            seen = ok & (ids[px[:, 1], px[:, 0]] == objs)
            return seen if self.avoid is None else seen & ~self.avoid[px[:, 1], px[:, 0]]

        def avoided(pt: np.ndarray) -> bool:
            """Whether a point (3,) projects into the pixels to avoid."""
            if self.avoid is None:
                return False
            uv, ok = project(pt[None], pose, K, width, height)
            return bool(ok[0]) and bool(self.avoid[int(uv[0, 1]), int(uv[0, 0])])

        if self.blink > 0:
            self.blink -= 1
            return Glance(np.full(3, np.nan), "lost", 0)
        if self.rng.random() < self.blink_rate / self.fps:
            self.blink = int(self.rng.integers(2, 6)) - 1
            self.current, self.left = None, 0
            return Glance(np.full(3, np.nan), "lost", 0)
        point = None
        if self.current is not None and self.left > 0:
            point = self._update(world, self.current, frame)
            obj = np.array([self._obj(world, self.current)])
            if point is not None and self.current.kind != "offview" and not visible(point[None], obj)[0]:
                point = None
        if point is None:
            new = self._choose(world, frame, visible)
            saccade = self.current is not None and np.isfinite(self.last).all()
            self.current = new
            mean = _DURATION[new.kind][1 if frame.traffic else 0]
            self.left = max(2, int(round(self.rng.gamma(3.0, mean / 3.0) * self.fps)))
            if saccade:  # one frame in flight, half way to the new target
                half = 0.5 * (self.last + new.point)
                self.last = new.point if avoided(half) else half
                return Glance(self.last.copy(), "saccade", 0)
            point = new.point
        self.left -= 1
        dist = np.linalg.norm(point - pose[:3, 3])
        jitter = self.rng.normal(0.0, 0.004 * dist, 3) if self.current.kind != "offview" else np.zeros(3)
        if avoided(point + jitter):
            jitter = np.zeros(3)
        self.last = point
        return Glance(point + jitter, self.current.kind, self._obj(world, self.current))

    def _choose(self, world: World, frame: Frame, visible) -> _Target:
        if self.rng.random() < self.offview_rate:
            return _Target("offview", 0, self._offview_point(frame))
        cands = self._candidates(world, frame, visible)
        if not cands:
            ahead = np.r_[frame.pos + 15.0 * np.array([np.cos(frame.yaw), np.sin(frame.yaw)]), 0.4]
            return _Target("road", 0, ahead)
        w = np.array([c[1] for c in cands])
        k = int(self.rng.choice(len(cands), p=w / w.sum()))
        return cands[k][0]

