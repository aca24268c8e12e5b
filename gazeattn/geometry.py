"""The project's one camera model: CARLA transforms, pinhole intrinsics, forward projection.

Conventions (CARLA / Unreal Engine): world and camera-local axes are x forward, y right, z up
(left-handed); rotations are (pitch, yaw, roll) in degrees. A pose is the camera-to-world matrix
(CARLA's ``Transform.get_matrix()``); the paper's extrinsic M_ext is its inverse. Camera-local
coordinates go to pinhole axes (x right, y down, z forward) as (y, -z, x).
"""

from __future__ import annotations

import numpy as np

__all__ = ["intrinsics", "carla_transform", "world_to_camera", "project", "unproject", "CARLA_TO_PINHOLE"]

# rows map camera-local (x fwd, y right, z up) to pinhole (x right, y down, z fwd)
CARLA_TO_PINHOLE = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def intrinsics(width: int, height: int, fov_deg: float) -> np.ndarray:
    """(3, 3) pinhole matrix M_int: f = W / (2 tan(fov / 2)), principal point (W/2, H/2)."""
    if not (isinstance(width, (int, np.integer)) and width > 0):
        raise ValueError(f"width: expected a positive int, got {width!r}")
    if not (isinstance(height, (int, np.integer)) and height > 0):
        raise ValueError(f"height: expected a positive int, got {height!r}")
    if not (0.0 < float(fov_deg) < 180.0):
        raise ValueError(f"fov_deg: expected a value in (0, 180), got {fov_deg!r}")
    f = width / (2.0 * np.tan(np.radians(fov_deg) / 2.0))
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def carla_transform(location, rotation) -> np.ndarray:
    """Local-to-world (..., 4, 4) of CARLA transforms; location (..., 3) metres, rotation (..., 3) = (pitch, yaw, roll) deg."""
    loc = np.asarray(location, dtype=np.float64)
    rot = np.asarray(rotation, dtype=np.float64)
    if loc.shape[-1:] != (3,):
        raise ValueError(f"location: expected shape (..., 3), got {loc.shape}")
    if rot.shape[-1:] != (3,):
        raise ValueError(f"rotation: expected shape (..., 3) of (pitch, yaw, roll), got {rot.shape}")
    loc, rot = np.broadcast_arrays(loc, rot)
    p, y, r = np.radians(rot[..., 0]), np.radians(rot[..., 1]), np.radians(rot[..., 2])
    cp, sp, cy, sy, cr, sr = np.cos(p), np.sin(p), np.cos(y), np.sin(y), np.cos(r), np.sin(r)
    m = np.zeros(loc.shape[:-1] + (4, 4))
    m[..., 0, 0] = cp * cy
    m[..., 0, 1] = cy * sp * sr - sy * cr
    m[..., 0, 2] = -cy * sp * cr - sy * sr
    m[..., 1, 0] = sy * cp
    m[..., 1, 1] = sy * sp * sr + cy * cr
    m[..., 1, 2] = -sy * sp * cr + cy * sr
    m[..., 2, 0] = sp
    m[..., 2, 1] = -cp * sr
    m[..., 2, 2] = cp * cr
    m[..., :3, 3] = loc
    m[..., 3, 3] = 1.0
    return m


def _check_pose(cam_to_world: np.ndarray, n: int | None = None) -> np.ndarray:
    pose = np.asarray(cam_to_world, dtype=np.float64)
    if pose.shape[-2:] != (4, 4) or pose.ndim not in (2, 3):
        raise ValueError(f"cam_to_world: expected shape (4, 4) or (N, 4, 4), got {pose.shape}")
    if n is not None and pose.ndim == 3 and pose.shape[0] != n:
        raise ValueError(f"cam_to_world: expected {n} poses to match the points, got {pose.shape[0]}")
    return pose


def world_to_camera(points_world: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """Points (N, 3) in world coordinates to camera-local (N, 3) (x fwd, y right, z up) via M_ext = pose^-1."""
    pts = np.asarray(points_world, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_world: expected shape (N, 3), got {pts.shape}")
    pose = _check_pose(cam_to_world, len(pts))
    # the inverse of a rigid transform: R^T (p - t); NaN poses simply give NaN points
    rot, t = pose[..., :3, :3], pose[..., :3, 3]
    d = pts - t
    if pose.ndim == 2:
        return d @ rot
    return np.einsum("nij,ni->nj", rot, d)


def project(points_world, cam_to_world, K, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Forward projection (paper Eq. 1): world points (N, 3) -> pixel coordinates uv (N, 2) and valid (N,) bool.

    valid: finite, in front of the camera, inside [0, W) x [0, H). NaN points (tracker loss) are just invalid.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected shape (3, 3), got {K.shape}")
    cam = world_to_camera(points_world, cam_to_world) @ CARLA_TO_PINHOLE.T
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        hom = cam @ K.T
        uv = hom[:, :2] / hom[:, 2:3]
        valid = (
            np.isfinite(uv).all(axis=1)
            & (z > 1e-6)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < width)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < height)
        )
    return uv, valid


def unproject(uv, depth, cam_to_world, K) -> np.ndarray:
    """Inverse of `project`: pixels (N, 2) at forward distance depth (N,) metres -> world points (N, 3)."""
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv: expected shape (N, 2), got {uv.shape}")
    depth = np.broadcast_to(np.asarray(depth, dtype=np.float64), (len(uv),))
    K = np.asarray(K, dtype=np.float64)
    pose = _check_pose(cam_to_world, len(uv))
    hom = np.concatenate([uv, np.ones((len(uv), 1))], axis=1) @ np.linalg.inv(K).T
    pin = hom * depth[:, None]
    local = pin @ CARLA_TO_PINHOLE  # pinhole -> camera-local (inverse of an orthogonal matrix)
    rot, t = pose[..., :3, :3], pose[..., :3, 3]
    if pose.ndim == 2:
        return local @ rot.T + t
    return np.einsum("nij,nj->ni", rot, local) + t
