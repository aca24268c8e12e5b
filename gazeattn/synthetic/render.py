"""The roof camera: the 3D scene projected with gazeattn.geometry, clipped at a near plane, painted far to near.

Ground-level polygons (ground, roads, sidewalks, markings) are painted first in layer order; upright objects
(boxes) follow, back faces culled, objects sorted far to near by the distance to their bounding box.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gazeattn.geometry import CARLA_TO_PINHOLE, carla_transform, intrinsics, world_to_camera
from gazeattn.synthetic.mesh import Faces
from gazeattn.synthetic.town import ASPHALT, MARKING, Town
from gazeattn.synthetic.weather import Weather

__all__ = ["CameraRig", "Renderer", "camera_pose"]

SHIFT = 4  # sub-pixel bits for cv2.fillPoly
FOG_BAND = 5.0  # metres: ground polygons share the fog of their distance band (and one fill per colour)
LAMP_LIT = np.array([[255, 45, 35], [255, 200, 30], [60, 255, 90]], dtype=np.float64)
LAMP_OFF = np.array([45.0, 45.0, 45.0])


@dataclass(frozen=True)
class CameraRig:
    """A forward roof camera: image size, horizontal fov (deg), mount offset on the vehicle (m) and pitch (deg)."""

    width: int = 200
    height: int = 88
    fov: float = 90.0
    mount_x: float = 1.0
    mount_z: float = 1.7
    pitch: float = -3.0


def camera_pose(rig: CameraRig, pos: np.ndarray, yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Camera location (3,) and rotation (3,) = (pitch, yaw, roll) deg of the rig on a vehicle at pos (2,), yaw."""
    loc = np.array([pos[0] + rig.mount_x * np.cos(yaw_rad), pos[1] + rig.mount_x * np.sin(yaw_rad), rig.mount_z])
    return loc, np.array([rig.pitch, np.degrees(yaw_rad), 0.0])


def _clip_near(poly: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman clip of a pinhole-space polygon (n, 3) to z >= near."""
    out = []
    n = len(poly)
    for k in range(n):
        a, b = poly[k], poly[(k + 1) % n]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out) if out else np.zeros((0, 3))


class Renderer:
    """Renders one town under one weather for one camera rig; `render` draws a frame from a camera pose."""

    def __init__(self, town: Town, weather: Weather, rig: CameraRig, near: float = 0.3, far: float = 150.0):
        self.town, self.weather, self.rig = town, weather, rig
        self.K = intrinsics(rig.width, rig.height, rig.fov)
        self.near, self.far = near, far
        f = self.K[0, 0]
        self.tan_x = rig.width / (2 * f) * 1.02
        self.tan_y = rig.height / (2 * f) * 1.02
        up = np.tile([0.0, 0.0, 1.0], (len(town.flat), 1))
        flat = weather.shade(town.flat_colours, up)
        road = np.all(town.flat_colours == ASPHALT, axis=1) | np.all(town.flat_colours == MARKING, axis=1)
        flat[road] *= 1.0 - 0.35 * weather.wetness
        self.flat_colours = flat
        self.flat_centre = town.flat.mean(axis=1)
        self.face_colours = weather.shade(town.faces.colours, town.faces.normals)
        self.face_centre = town.faces.verts.mean(axis=1)
        self.grass = weather.shade(np.array([town.layout.grass], dtype=np.float64), up[:1])[0]
        self.sky = self._sky()

    def _sky(self) -> np.ndarray:
        rig, w = self.rig, self.weather
        v = np.arange(rig.height) + 0.5
        elev = -np.degrees(np.arctan((v - self.K[1, 2]) / self.K[1, 1])) + rig.pitch
        mix = np.clip(elev / 35.0, 0.0, 1.0)[:, None]
        rows = np.asarray(w.sky_horizon) * (1 - mix) + np.asarray(w.sky_top) * mix
        return np.repeat(rows[:, None, :], rig.width, axis=1).round().astype(np.uint8)

    def pose(self, pos: np.ndarray, yaw_rad: float) -> np.ndarray:
        """(4, 4) camera-to-world matrix of the rig on a vehicle at pos (2,) with yaw (radians)."""
        return carla_transform(*camera_pose(self.rig, pos, yaw_rad))

    def render(self, pose: np.ndarray, dynamic: Faces | None = None, light_states: np.ndarray | None = None,
               rng: np.random.Generator | None = None, ids: bool = False):
        """RGB frame (H, W, 3) uint8 from camera-to-world pose (4, 4); with ids=True also the object ids (H, W) int32."""
        img = self.sky.copy()
        idbuf = np.zeros(img.shape[:2], dtype=np.int32) if ids else None
        cam = pose[:3, 3]
        # ground: one large quad around the camera
        g = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * 600.0 + cam[:2]
        ground = np.c_[g, np.zeros(4)][None]
        self._fill(img, idbuf, ground, self.weather.fog(self.grass[None], np.array([80.0])), np.zeros(1, np.int64),
                   pose)
        # ground-level polygons, layer by layer; within a layer they never overlap, so one fill per colour
        near = np.linalg.norm(self.flat_centre[:, :2] - cam[:2], axis=1) < self.far
        for layer in range(3):
            sel = near & (self.town.flat_layer == layer)
            band = np.round(np.linalg.norm(self.flat_centre[sel] - cam, axis=1) / FOG_BAND) * FOG_BAND
            self._fill(img, idbuf, self.town.flat[sel], self.weather.fog(self.flat_colours[sel], band),
                       np.zeros(int(sel.sum()), np.int64), pose, batch=True)
        # upright faces
        faces, colours, centres = self._faces(dynamic, light_states)
        view = centres - cam
        keep = (np.einsum("fi,fi->f", faces.normals, view) < 0) & (np.linalg.norm(view[:, :2], axis=1) < self.far)
        idx = np.flatnonzero(keep)
        obj = faces.obj[idx]
        lo, hi = self._bounds(faces)
        closest = np.clip(cam, lo[obj], hi[obj])
        odist = np.linalg.norm(closest - cam, axis=1)
        order = idx[np.argsort(-odist, kind="stable")]
        fdist = np.linalg.norm(centres[order] - cam, axis=1)
        self._fill(img, idbuf, faces.verts[order], self.weather.fog(colours[order], fdist), faces.obj[order], pose)
        if rng is not None and self.weather.rain > 0:
            self._rain(img, rng)
        return (img, idbuf) if ids else img

    def _faces(self, dynamic: Faces | None, light_states: np.ndarray | None):
        town = self.town
        colours = self.face_colours.copy()
        if light_states is not None and len(town.lamp_faces):
            lit = np.arange(3)[None, :] == (2 - np.asarray(light_states))[:, None]  # RED=2 -> top lamp (0)
            colours[town.lamp_faces] = np.where(lit[..., None], LAMP_LIT[None], LAMP_OFF)
        if dynamic is None or len(dynamic) == 0:
            return town.faces, colours, self.face_centre
        faces = Faces(
            np.concatenate([town.faces.verts, dynamic.verts]),
            np.concatenate([town.faces.normals, dynamic.normals]),
            np.concatenate([town.faces.colours, dynamic.colours]),
            np.concatenate([town.faces.obj, dynamic.obj]),
        )
        colours = np.concatenate([colours, self.weather.shade(dynamic.colours, dynamic.normals)])
        return faces, colours, np.concatenate([self.face_centre, dynamic.verts.mean(axis=1)])

    def _bounds(self, faces: Faces) -> tuple[np.ndarray, np.ndarray]:
        n = int(faces.obj.max()) + 1 if len(faces) else 1
        lo = np.full((n, 3), np.inf)
        hi = np.full((n, 3), -np.inf)
        lo[: self.town.num_objects] = self.town.obj_min
        hi[: self.town.num_objects] = self.town.obj_max
        extra = faces.obj >= self.town.num_objects
        if extra.any():
            pts = faces.verts[extra]
            np.minimum.at(lo, faces.obj[extra], pts.min(axis=1))
            np.maximum.at(hi, faces.obj[extra], pts.max(axis=1))
        return lo, hi

    def _fill(self, img, idbuf, polys: np.ndarray, colours: np.ndarray, obj: np.ndarray, pose: np.ndarray,
              batch: bool = False) -> None:
        """Project quads (P, 4, 3) (world) through the camera and paint them in the given order.

        batch=True: the quads do not overlap, so all of one colour go to cv2.fillPoly in one call.
        """
        if len(polys) == 0:
            return
        pin = (world_to_camera(polys.reshape(-1, 3), pose) @ CARLA_TO_PINHOLE.T).reshape(polys.shape)
        x, y, z = pin[..., 0], pin[..., 1], pin[..., 2]
        out = (
            (z < self.near).all(1)
            | (x > z * self.tan_x).all(1)
            | (-x > z * self.tan_x).all(1)
            | (y > z * self.tan_y).all(1)
            | (-y > z * self.tan_y).all(1)
        )
        keep = np.flatnonzero(~out)
        if len(keep) == 0:
            return
        pin, colours, obj = pin[keep], colours[keep], obj[keep]
        whole = (pin[..., 2] >= self.near).all(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = pin[..., :2] / pin[..., 2:3] * self.K[0, 0] + self.K[:2, 2]
        pts = np.clip(uv * (1 << SHIFT), -1e8, 1e8).round().astype(np.int32)
        cols = colours.round().astype(np.int64)
        polys_px = [pts[k] if whole[k] else self._clipped(pin[k]) for k in range(len(pin))]
        if batch:
            groups: dict[tuple, list] = {}
            for k, poly in enumerate(polys_px):
                if poly is not None:
                    groups.setdefault((*cols[k].tolist(), int(obj[k])), []).append(poly)
            for (r, g, b, oid), group in groups.items():
                cv2.fillPoly(img, group, (r, g, b), lineType=cv2.LINE_8, shift=SHIFT)
                if idbuf is not None:
                    cv2.fillPoly(idbuf, group, oid, lineType=cv2.LINE_8, shift=SHIFT)
            return
        cols_l, ids = cols.tolist(), obj.tolist()
        for k, poly in enumerate(polys_px):
            if poly is None:
                continue
            cv2.fillPoly(img, [poly], cols_l[k], lineType=cv2.LINE_8, shift=SHIFT)
            if idbuf is not None:
                cv2.fillPoly(idbuf, [poly], ids[k], lineType=cv2.LINE_8, shift=SHIFT)

    def _clipped(self, poly: np.ndarray) -> np.ndarray | None:
        """Fixed-point pixel polygon of a pinhole-space polygon cut at the near plane (None if nothing is left)."""
        clipped = _clip_near(poly, self.near)
        if len(clipped) < 3:
            return None
        p = clipped[:, :2] / clipped[:, 2:3] * self.K[0, 0] + self.K[:2, 2]
        return np.clip(p * (1 << SHIFT), -1e8, 1e8).round().astype(np.int32)

    def _rain(self, img: np.ndarray, rng: np.random.Generator) -> None:
        h, w = img.shape[:2]
        n = int(self.weather.rain * w * h / 120)
        if n == 0:
            return
        x0 = rng.uniform(0, w, n)
        y0 = rng.uniform(0, h, n)
        length = rng.uniform(0.04, 0.1, n) * h
        seg = np.stack([x0, y0, x0 - 0.15 * length, y0 + length], axis=1).round().astype(np.int32)
        layer = img.copy()
        cv2.polylines(layer, list(seg.reshape(-1, 2, 2)), False, (205, 205, 215), 1)
        cv2.addWeighted(layer, 0.35, img, 0.65, 0.0, dst=img)
