"""Collisions of the ego: rectangular footprints on the ground against other vehicles, pedestrians and the town.

Every footprint is an oriented rectangle (centre, half extents along and across its yaw). Static objects
(buildings, trees, poles, lights, clutter) are cut at car height: a tree is its trunk, a light its pole, a
sign its post (the crown, the head and the panel are above the car). A contact is an overlap of the ego's
footprint with another; a collision is the start of a contact with an object not touched in the last
RECOUNT_S seconds, and adds EGO_MASS x the relative speed to its kind's intensity, as CARLA 0.8 accumulates
`collision_other`, `collision_pedestrians` and `collision_vehicles` (kg m/s; targets columns 11-13).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeattn.synthetic.town import Town

__all__ = ["Footprints", "overlaps", "static_footprints", "Contacts", "KINDS", "EGO_HALF", "VEHICLE_HALF",
           "PEDESTRIAN_HALF", "EGO_MASS", "RECOUNT_S"]

KINDS = ("other", "pedestrian", "vehicle")  # CoRL2017 targets columns 11, 12, 13
EGO_HALF = (2.25, 0.95)  # half length, half width (m): the body box every vehicle is drawn with
VEHICLE_HALF = EGO_HALF
PEDESTRIAN_HALF = (0.16, 0.25)  # the torso box
CAR_HEIGHT = 1.6  # static parts lower than this can be hit
EGO_MASS = 1500.0  # kg
RECOUNT_S = 2.0  # a contact with the same object within this many seconds is the same collision


@dataclass
class Footprints:
    """N oriented rectangles: centres (N, 2), half extents (N, 2) along/across yaw, yaws (N,) rad, ids (N,)."""

    centre: np.ndarray
    half: np.ndarray
    yaw: np.ndarray
    ids: np.ndarray

    def __len__(self) -> int:
        return len(self.centre)

    def radius(self) -> np.ndarray:
        """(N,) radius of the circle around each rectangle."""
        return np.linalg.norm(self.half, axis=1)


def _axes(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (N, 2) along and across yaws (N,)."""
    u = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
    return u, np.stack([-u[..., 1], u[..., 0]], axis=-1)


def overlaps(centre: np.ndarray, half: tuple[float, float], yaw: float, other: Footprints) -> np.ndarray:
    """(N,) True where the rectangle (centre (2,), half extents, yaw rad) overlaps other's rectangles.

    Separating-axis test over the four edge directions; rectangles that only touch do not overlap.
    """
    if len(other) == 0:
        return np.zeros(0, dtype=bool)
    ua, va = _axes(np.array([yaw]))
    ub, vb = _axes(other.yaw)
    d = other.centre - np.asarray(centre, dtype=np.float64)  # (N, 2)
    ha, wa = half
    hb, wb = other.half[:, 0], other.half[:, 1]
    inside = np.ones(len(other), dtype=bool)
    for axis in (np.broadcast_to(ua, ub.shape), np.broadcast_to(va, ub.shape), ub, vb):
        ra = ha * np.abs(axis @ ua[0]) + wa * np.abs(axis @ va[0])
        rb = hb * np.abs((axis * ub).sum(1)) + wb * np.abs((axis * vb).sum(1))
        inside &= np.abs((d * axis).sum(1)) < ra + rb
    return inside


def static_footprints(town: Town) -> Footprints:
    """The town's objects at car height: one rectangle per object, aligned with its first upright face."""
    f = town.faces
    side = (np.abs(f.normals[:, 2]) < 0.5) & (f.verts[:, :, 2].min(axis=1) < CAR_HEIGHT) & (f.obj > 0)
    obj, verts, normals = f.obj[side], f.verts[side, :, :2], f.normals[side, :2]
    ids, first = np.unique(obj, return_index=True)
    yaw = np.arctan2(normals[first, 1], normals[first, 0])
    row = np.searchsorted(ids, obj)
    u, v = _axes(yaw[row])  # each face's object axes (F, 2)
    along = np.einsum("fkj,fj->fk", verts, u)  # (F, 4)
    across = np.einsum("fkj,fj->fk", verts, v)
    lo = np.full((len(ids), 2), np.inf)
    hi = np.full((len(ids), 2), -np.inf)
    np.minimum.at(lo, row, np.stack([along.min(1), across.min(1)], axis=1))
    np.maximum.at(hi, row, np.stack([along.max(1), across.max(1)], axis=1))
    mid = (lo + hi) / 2
    ou, ov = _axes(yaw)
    centre = ou * mid[:, :1] + ov * mid[:, 1:]
    return Footprints(centre, (hi - lo) / 2, yaw, ids.astype(np.int64))


def _velocities(speed: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    return np.asarray(speed, dtype=np.float64)[:, None] * np.stack([np.cos(yaw), np.sin(yaw)], axis=1)


class Contacts:
    """The ego's collisions over one episode of a World (duck-typed: town, t, ego, traffic, peds)."""

    def __init__(self, world):
        self.static = static_footprints(world.town)
        self._static_r = self.static.radius()
        self.intensity = np.zeros(len(KINDS))  # accumulated kg m/s per kind, as targets columns 11-13
        self.blocking = False  # the ego overlaps a static object now
        self._last: dict[int, float] = {}  # object id -> time of its last contact

    def touching(self, world) -> list[tuple[int, int, float]]:
        """(kind index, object id, relative speed m/s) of everything the ego's footprint overlaps now."""
        ego = world.ego
        reach = float(np.hypot(*EGO_HALF))
        v_ego = ego.v * np.array([np.cos(ego.yaw), np.sin(ego.yaw)])
        out: list[tuple[int, int, float]] = []
        near = np.flatnonzero(np.linalg.norm(self.static.centre - ego.pos, axis=1) < self._static_r + reach)
        hit = near[overlaps(ego.pos, EGO_HALF, ego.yaw, _take(self.static, near))]
        out += [(0, int(self.static.ids[k]), float(ego.v)) for k in hit]
        self.blocking = len(hit) > 0
        ppos = world.peds.positions()
        if len(ppos):
            yaw = world.peds.yaws()
            fp = Footprints(ppos, np.tile(PEDESTRIAN_HALF, (len(ppos), 1)), yaw, world.ped_id0 + np.arange(len(ppos)))
            near = np.flatnonzero(np.linalg.norm(ppos - ego.pos, axis=1) < reach + np.hypot(*PEDESTRIAN_HALF))
            hit = near[overlaps(ego.pos, EGO_HALF, ego.yaw, _take(fp, near))]
            rel = np.linalg.norm(_velocities(world.peds.speed[hit], yaw[hit]) - v_ego, axis=1)
            out += [(1, int(fp.ids[k]), float(r)) for k, r in zip(hit, rel, strict=True)]
        pos, yaw = world.traffic.poses()
        if len(pos):
            fp = Footprints(pos, np.tile(VEHICLE_HALF, (len(pos), 1)), yaw, world.vehicle_id0 + np.arange(len(pos)))
            near = np.flatnonzero(np.linalg.norm(pos - ego.pos, axis=1) < 2 * reach)
            hit = near[overlaps(ego.pos, EGO_HALF, ego.yaw, _take(fp, near))]
            rel = np.linalg.norm(_velocities(world.traffic.v[hit], yaw[hit]) - v_ego, axis=1)
            out += [(2, int(fp.ids[k]), float(r)) for k, r in zip(hit, rel, strict=True)]
        return out

    def update(self, world) -> np.ndarray:
        """(3,) collisions (other, pedestrian, vehicle) that start at the world's current time."""
        events = np.zeros(len(KINDS), dtype=np.int64)
        for kind, oid, rel in self.touching(world):
            if world.t - self._last.get(oid, -np.inf) > RECOUNT_S:
                events[kind] += 1
                self.intensity[kind] += EGO_MASS * rel
            self._last[oid] = world.t
        return events


def _take(fp: Footprints, rows: np.ndarray) -> Footprints:
    return Footprints(fp.centre[rows], fp.half[rows], fp.yaw[rows], fp.ids[rows])
