"""Towns: a grid of two-lane roads with intersections, sidewalks, lane markings, buildings and distractors.

Traffic drives on the right. A direction d = (dx, dy) has its right-hand side at (-dy, dx) (CARLA's left-handed
axes: yaw 90 degrees is a right turn). Every static thing a driver might look at is an object with an id.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from gazeattn.synthetic.mesh import Faces, box_faces, concat_faces, quad

__all__ = ["Layout", "LAYOUTS", "Town", "build_town", "right_of", "KINDS", "ROAD_HALF", "LANE", "SIDEWALK"]

ROAD_HALF = 3.5  # metres from the centre line to the kerb (two 3.5 m lanes)
LANE = 1.75  # lane centre offset from the centre line
SIDEWALK = 2.5  # sidewalk width beyond the kerb
KERB_Z = 0.12
KINDS = ("building", "tree", "vending", "mailbox", "sign", "light", "vehicle", "pedestrian")
DISTRACTORS = ("building", "tree", "vending", "mailbox", "sign")

ASPHALT = (78, 78, 84)
SIDEWALK_COLOUR = (150, 146, 140)
MARKING = (230, 230, 225)


@dataclass(frozen=True)
class Layout:
    """A town's grid: nx x ny intersections spaced (sx, sy) metres, with its building palette and clutter."""

    name: str
    nx: int
    ny: int
    sx: float
    sy: float
    palette: tuple[tuple[int, int, int], ...]
    grass: tuple[int, int, int]
    clutter: float  # distractors per 10 m of sidewalk


LAYOUTS: dict[str, Layout] = {
    "Town01": Layout(
        "Town01", 4, 3, 90.0, 70.0,
        ((170, 90, 70), (200, 180, 140), (120, 130, 150), (210, 205, 195), (150, 110, 90), (90, 110, 100)),
        (85, 130, 65), 1.0,
    ),
    "Town02": Layout(
        "Town02", 3, 3, 65.0, 60.0,
        ((220, 200, 170), (160, 60, 60), (100, 100, 120), (180, 150, 110), (230, 230, 230), (110, 90, 80)),
        (100, 125, 70), 1.2,
    ),
}


def right_of(d: np.ndarray) -> np.ndarray:
    """The right-hand unit vector (..., 2) of directions d (..., 2)."""
    d = np.asarray(d, dtype=np.float64)
    return np.stack([-d[..., 1], d[..., 0]], axis=-1)


@dataclass
class Town:
    """A built town: road graph, static geometry (flat polygons + object faces) and its objects."""

    layout: Layout
    nodes: np.ndarray  # (N, 2) intersection centres
    edges: list[tuple[int, int]]
    neighbours: list[list[int]]
    flat: np.ndarray  # (P, 4, 3) ground-level quads, already in draw order (roads, sidewalks, markings)
    flat_colours: np.ndarray  # (P, 3)
    flat_layer: np.ndarray  # (P,) 0 roads, 1 sidewalks, 2 markings; polygons of one layer never overlap
    faces: Faces  # upright static faces, grouped by object
    obj_kind: np.ndarray  # (O,) index into KINDS; object id k is row k (id 0 is the ground)
    obj_centre: np.ndarray  # (O, 3) a point on the object a gaze can land on
    obj_min: np.ndarray  # (O, 3) axis-aligned bounds
    obj_max: np.ndarray
    lights: dict[tuple[int, int], int]  # (from node, to node) -> object id of the light facing that approach
    lamp_faces: np.ndarray  # (L, 3) face rows of the red, yellow, green lamps of each light
    light_node: np.ndarray  # (L,) intersection of light l;  light_axis (L,): 0 approach along x, 1 along y
    light_axis: np.ndarray
    light_obj: np.ndarray  # (L,) object id of light l

    def is_junction(self, node: int) -> bool:
        """True for intersections with a choice of ways (three or four roads): they have lights and commands."""
        return len(self.neighbours[node]) >= 3

    @property
    def num_objects(self) -> int:
        return len(self.obj_kind)


class _Builder:
    def __init__(self):
        self.flat: list[tuple[int, np.ndarray, tuple]] = []  # (layer, quad, colour)
        self.parts: list[Faces] = []
        self.kind = [-1]  # id 0: the ground, roads and sky
        self.centre = [np.zeros(3)]
        self.lo = [np.zeros(3)]
        self.hi = [np.zeros(3)]

    def add_flat(self, layer: int, q: np.ndarray, colour) -> None:
        self.flat.append((layer, q, colour))

    def add_object(self, kind: str, boxes: list[tuple], centre=None) -> int:
        oid = len(self.kind)
        faces = [box_faces([c], [s], yaw, [col], oid, bottom=c[2] > 0.01) for c, s, yaw, col in boxes]
        f = concat_faces(faces)
        self.parts.append(f)
        pts = f.verts.reshape(-1, 3)
        lo, hi = pts.min(0), pts.max(0)
        self.kind.append(KINDS.index(kind))
        self.centre.append(np.asarray(centre, dtype=np.float64) if centre is not None else (lo + hi) / 2)
        self.lo.append(lo)
        self.hi.append(hi)
        return oid


def _strip(b: _Builder, layer: int, a: np.ndarray, u: np.ndarray, length: float, lat0: float, lat1: float,
           z: float, colour, piece: float = 10.0) -> None:
    """Flat strip from a along u for `length`, between lateral offsets lat0..lat1 (right of u), in pieces."""
    r = right_of(u)
    n = max(1, int(np.ceil(length / piece)))
    for k in range(n):
        p0 = a + u * (length * k / n) + r * lat0
        q = quad(np.r_[p0, z], np.r_[u * length / n, 0.0], np.r_[r * (lat1 - lat0), 0.0])
        b.add_flat(layer, q, colour)


def _light_boxes(pos: np.ndarray, d_in: np.ndarray) -> tuple[list[tuple], list[np.ndarray]]:
    """Pole and head of a traffic light at pos facing traffic coming along d_in, and its 3 lamp quads."""
    yaw = float(np.degrees(np.arctan2(d_in[1], d_in[0])))
    boxes = [
        ((pos[0], pos[1], 0.0), (0.2, 0.2, 3.2), yaw, (60, 60, 60)),
        ((pos[0], pos[1], 3.2), (0.4, 0.9, 2.1), yaw, (35, 35, 30)),
    ]
    r = right_of(d_in)
    lamps = []
    for h in (4.75, 4.05, 3.35):  # red, yellow, green from the top
        centre = pos - d_in * 0.23
        p0 = np.r_[centre - r * 0.3, h - 0.3]
        lamps.append(quad(p0, np.r_[r * 0.6, 0.0], [0.0, 0.0, 0.6]))
    return boxes, lamps


def build_town(name: str, seed: int = 0) -> Town:
    """The town `name` (a key of LAYOUTS); its buildings and clutter depend only on (name, seed)."""
    if name not in LAYOUTS:
        raise ValueError(f"town: unknown layout {name!r}; choose from {', '.join(LAYOUTS)}")
    lay = LAYOUTS[name]
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    nodes = np.array([[i * lay.sx, j * lay.sy] for j in range(lay.ny) for i in range(lay.nx)], dtype=np.float64)
    idx = {(i, j): j * lay.nx + i for j in range(lay.ny) for i in range(lay.nx)}
    edges = []
    for (i, j), a in idx.items():
        if i + 1 < lay.nx:
            edges.append((a, idx[(i + 1, j)]))
        if j + 1 < lay.ny:
            edges.append((a, idx[(i, j + 1)]))
    neighbours: list[list[int]] = [[] for _ in nodes]
    for a, c in edges:
        neighbours[a].append(c)
        neighbours[c].append(a)

    b = _Builder()
    ground_z = 0.0
    outer = ROAD_HALF + SIDEWALK
    for n, p in enumerate(nodes):
        b.add_flat(0, quad(np.r_[p - ROAD_HALF, ground_z], [2 * ROAD_HALF, 0, 0], [0, 2 * ROAD_HALF, 0]), ASPHALT)
        for cx in (-1, 1):
            for cy in (-1, 1):  # sidewalk corners
                c0 = p + np.array([cx * ROAD_HALF, cy * ROAD_HALF])
                b.add_flat(1, quad(np.r_[c0, KERB_Z], [cx * SIDEWALK, 0, 0], [0, cy * SIDEWALK, 0]), SIDEWALK_COLOUR)
        for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):  # closed sides of T-junctions and corners
            d = np.array(d, dtype=np.float64)
            if not any(np.allclose((nodes[m] - p) / np.linalg.norm(nodes[m] - p), d) for m in neighbours[n]):
                _strip(b, 1, p + d * ROAD_HALF - right_of(d) * ROAD_HALF, right_of(d), 2 * ROAD_HALF,
                       -SIDEWALK, 0.0, KERB_Z, SIDEWALK_COLOUR)
    for a, c in edges:
        pa, pc = nodes[a], nodes[c]
        length = float(np.linalg.norm(pc - pa))
        u = (pc - pa) / length
        start, run = pa + u * ROAD_HALF, length - 2 * ROAD_HALF
        _strip(b, 0, start, u, run, -ROAD_HALF, ROAD_HALF, ground_z, ASPHALT)
        walk0, walk_run = pa + u * outer, length - 2 * outer  # the corner squares cover the rest: no overlaps
        _strip(b, 1, walk0, u, walk_run, ROAD_HALF, outer, KERB_Z, SIDEWALK_COLOUR)
        _strip(b, 1, walk0, u, walk_run, -outer, -ROAD_HALF, KERB_Z, SIDEWALK_COLOUR)
        s = 1.5
        while s + 3.0 < run - 1.5:  # dashed centre line
            _strip(b, 2, start + u * s, u, 3.0, -0.08, 0.08, 0.02, MARKING)
            s += 6.0
    # stop lines and traffic lights on every approach of a junction
    lights: dict[tuple[int, int], int] = {}
    light_node, light_axis = [], []
    lamp_quads: list[tuple[int, list[np.ndarray], np.ndarray]] = []
    for n, p in enumerate(nodes):
        if len(neighbours[n]) < 3:
            continue
        for m in neighbours[n]:
            d_in = (p - nodes[m]) / np.linalg.norm(p - nodes[m])
            r = right_of(d_in)
            _strip(b, 2, p - d_in * (ROAD_HALF + 0.9) + r * 0.1, d_in, 0.45, 0.0, ROAD_HALF - 0.2, 0.02, MARKING)
            pos = p + d_in * (ROAD_HALF + 1.2) + r * (ROAD_HALF + 1.0)
            boxes, lamps = _light_boxes(pos, d_in)
            oid = b.add_object("light", boxes, centre=np.r_[pos - d_in * 0.25, 4.05])
            lights[(m, n)] = oid
            lamp_quads.append((oid, lamps, -d_in))
            light_node.append(n)
            light_axis.append(0 if abs(d_in[0]) > 0.5 else 1)
    _place_buildings(b, rng, lay, nodes, edges)
    _place_clutter(b, rng, lay, nodes, edges, neighbours)

    # lamps go right after their light's box faces so they are drawn on top of it
    order_parts, lamp_rows = [], []
    lamp_of = {oid: (lamps, normal) for oid, lamps, normal in lamp_quads}
    row = 0
    for part in b.parts:
        order_parts.append(part)
        row += len(part)
        oid = int(part.obj[0])
        if oid in lamp_of:
            q = np.stack(lamp_of[oid][0])
            nrm = np.tile(np.r_[lamp_of[oid][1], 0.0], (3, 1))
            order_parts.append(Faces(q, nrm, np.full((3, 3), 40.0), np.full(3, oid, dtype=np.int64)))
            lamp_rows.append([row, row + 1, row + 2])
            row += 3
    faces = concat_faces(order_parts)
    flat_sorted = sorted(range(len(b.flat)), key=lambda k: b.flat[k][0])
    return Town(
        layout=lay,
        nodes=nodes,
        edges=edges,
        neighbours=neighbours,
        flat=np.stack([b.flat[k][1] for k in flat_sorted]),
        flat_colours=np.array([b.flat[k][2] for k in flat_sorted], dtype=np.float64),
        flat_layer=np.array([b.flat[k][0] for k in flat_sorted], dtype=np.int64),
        faces=faces,
        obj_kind=np.array(b.kind, dtype=np.int64),
        obj_centre=np.stack(b.centre),
        obj_min=np.stack(b.lo),
        obj_max=np.stack(b.hi),
        lights=lights,
        lamp_faces=np.array(lamp_rows, dtype=np.int64).reshape(-1, 3),
        light_node=np.array(light_node, dtype=np.int64),
        light_axis=np.array(light_axis, dtype=np.int64),
        light_obj=np.array([oid for oid, _, _ in lamp_quads], dtype=np.int64),
    )


def _edge_sides(nodes, edges):
    for a, c in edges:
        pa, pc = nodes[a], nodes[c]
        length = float(np.linalg.norm(pc - pa))
        u = (pc - pa) / length
        for side in (-1.0, 1.0):
            yield pa, u, length, side


def _place_buildings(b: _Builder, rng, lay: Layout, nodes, edges) -> None:
    back = ROAD_HALF + SIDEWALK + 1.5
    max_depth = min(14.0, min(lay.sx, lay.sy) / 2 - back - 1.0)
    for pa, u, length, side in _edge_sides(nodes, edges):
        along_x = abs(u[0]) > 0.5
        margin = ROAD_HALF + SIDEWALK + 2.0 + (0.0 if along_x else max_depth + 1.5)
        s = margin + rng.uniform(0, 4)
        r = right_of(u) * side
        while True:
            width = rng.uniform(8, 20)
            if s + width > length - margin:
                break
            depth = rng.uniform(6, max_depth)
            height = rng.uniform(5, 22)
            colour = np.array(lay.palette[rng.integers(len(lay.palette))], dtype=np.float64) * rng.uniform(0.85, 1.1)
            c = pa + u * (s + width / 2) + r * (back + depth / 2)
            yaw = float(np.degrees(np.arctan2(u[1], u[0])))
            face = pa + u * (s + width / 2) + r * back
            b.add_object("building", [((c[0], c[1], 0.0), (width, depth, height), yaw, tuple(colour))],
                         centre=np.r_[face + r * 0.05, min(height / 2, 3.0)])
            s += width + rng.uniform(1, 7)


def _place_clutter(b: _Builder, rng, lay: Layout, nodes, edges, neighbours) -> None:
    for pa, u, length, side in _edge_sides(nodes, edges):
        r = right_of(u) * side
        yaw = float(np.degrees(np.arctan2(u[1], u[0])))
        s = ROAD_HALF + SIDEWALK + 3.0 + rng.exponential(10.0 / lay.clutter)
        while s < length - ROAD_HALF - SIDEWALK - 3.0:
            kind = DISTRACTORS[1 + rng.choice(4, p=[0.45, 0.2, 0.2, 0.15])]
            base = pa + u * s
            if kind == "tree":
                p = base + r * (ROAD_HALF + 0.7)
                crown = rng.uniform(2.0, 3.2)
                green = np.array([50, 110, 45]) * rng.uniform(0.8, 1.2)
                b.add_object("tree", [
                    ((p[0], p[1], 0.0), (0.35, 0.35, 2.6), yaw, (95, 70, 45)),
                    ((p[0], p[1], 2.3), (crown, crown, crown * 1.1), yaw + 45, tuple(green)),
                ], centre=np.r_[p, 2.3 + crown * 0.55])
            elif kind == "vending":
                p = base + r * (ROAD_HALF + SIDEWALK - 0.5)
                colour = ((200, 30, 35), (30, 90, 190), (240, 240, 240))[rng.integers(3)]
                b.add_object("vending", [((p[0], p[1], KERB_Z), (0.9, 0.8, 1.9), yaw, colour)],
                             centre=np.r_[p - r * 0.4, 1.1])
            elif kind == "mailbox":
                p = base + r * (ROAD_HALF + 0.6)
                b.add_object("mailbox", [
                    ((p[0], p[1], KERB_Z), (0.12, 0.12, 0.8), yaw, (70, 70, 70)),
                    ((p[0], p[1], 0.9), (0.5, 0.45, 0.55), yaw, (40, 70, 170)),
                ], centre=np.r_[p, 1.15])
            else:
                p = base + r * (ROAD_HALF + 0.5)
                colour = ((230, 200, 40), (220, 220, 220), (40, 120, 60))[rng.integers(3)]
                b.add_object("sign", [
                    ((p[0], p[1], KERB_Z), (0.1, 0.1, 2.2), yaw, (90, 90, 90)),
                    ((p[0], p[1], 2.1), (0.08, 1.0, 0.7), yaw, colour),
                ], centre=np.r_[p, 2.45])
            s += 2.0 + rng.exponential(10.0 / lay.clutter)
