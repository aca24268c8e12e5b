"""Scene geometry as quads: boxes (vehicles, buildings, ...) and flat ground polygons, in CARLA world metres."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Faces", "box_faces", "quad", "concat_faces"]

# unit cube corners (x fwd, y right, z up) in [-0.5, 0.5]^2 x [0, 1]; faces: +x, -x, +y, -y, +z, -z
_CORNERS = np.array(
    [[sx, sy, sz] for sz in (0.0, 1.0) for sy in (-0.5, 0.5) for sx in (-0.5, 0.5)], dtype=np.float64
)
_FACE_IDX = np.array(
    [[1, 3, 7, 5], [0, 4, 6, 2], [2, 6, 7, 3], [0, 1, 5, 4], [4, 5, 7, 6], [0, 2, 3, 1]], dtype=np.int64
)
_FACE_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)


@dataclass
class Faces:
    """Upright quads: verts (F, 4, 3), unit normals (F, 3), base colours (F, 3) RGB, object id (F,) int."""

    verts: np.ndarray
    normals: np.ndarray
    colours: np.ndarray
    obj: np.ndarray

    def __len__(self) -> int:
        return len(self.verts)


def box_faces(centre, size, yaw_deg, colours, obj, bottom: bool = False) -> Faces:
    """Faces of B boxes: centre (B, 3) of the base, size (B, 3) length/width/height, yaw (B,) degrees, colours (B, 3)."""
    centre = np.atleast_2d(np.asarray(centre, dtype=np.float64))
    size = np.atleast_2d(np.asarray(size, dtype=np.float64))
    yaw = np.radians(np.broadcast_to(np.asarray(yaw_deg, dtype=np.float64), (len(centre),)))
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((len(centre), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    nf = 6 if bottom else 5
    local = _CORNERS[None] * size[:, None, :]  # (B, 8, 3)
    world = np.einsum("bij,bkj->bki", rot, local) + centre[:, None, :]
    verts = world[:, _FACE_IDX[:nf]]  # (B, nf, 4, 3)
    normals = np.einsum("bij,fj->bfi", rot, _FACE_NORMALS[:nf])
    cols = np.broadcast_to(np.asarray(colours, dtype=np.float64).reshape(-1, 1, 3), (len(centre), nf, 3))
    ids = np.broadcast_to(np.asarray(obj, dtype=np.int64).reshape(-1, 1), (len(centre), nf))
    return Faces(verts.reshape(-1, 4, 3), normals.reshape(-1, 3), cols.reshape(-1, 3).copy(), ids.reshape(-1).copy())


def quad(p0, u, v) -> np.ndarray:
    """(4, 3) corners of the parallelogram p0, p0 + u, p0 + u + v, p0 + v."""
    p0, u, v = (np.asarray(a, dtype=np.float64) for a in (p0, u, v))
    return np.stack([p0, p0 + u, p0 + u + v, p0 + v])


def concat_faces(parts: list[Faces]) -> Faces:
    """One Faces holding all parts in order (the order is the draw order within an object)."""
    parts = [p for p in parts if len(p)]
    if not parts:
        return Faces(np.zeros((0, 4, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    return Faces(
        np.concatenate([p.verts for p in parts]),
        np.concatenate([p.normals for p in parts]),
        np.concatenate([p.colours for p in parts]),
        np.concatenate([p.obj for p in parts]),
    )
