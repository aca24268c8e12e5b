import numpy as np
import pytest

from gazeattn.geometry import carla_transform, intrinsics, project, unproject, world_to_camera

W, H, FOV = 400, 300, 90.0


def test_intrinsics_hand_computed():
    K = intrinsics(W, H, FOV)
    # tan(45 deg) = 1 -> f = W / 2
    np.testing.assert_allclose(K, [[200, 0, 200], [0, 200, 150], [0, 0, 1]])
    assert intrinsics(100, 50, 60.0)[0, 0] == pytest.approx(100 / (2 * np.tan(np.pi / 6)))


def test_point_ahead_lands_at_centre_and_right_offset():
    K = intrinsics(W, H, FOV)
    pose = carla_transform([0, 0, 0], [0, 0, 0])
    uv, valid = project(np.array([[10.0, 0, 0], [10.0, 1.0, 0]]), pose, K, W, H)
    np.testing.assert_allclose(uv[0], [W / 2, H / 2])
    np.testing.assert_allclose(uv[1], [W / 2 + K[0, 0] / 10, H / 2])
    assert valid.all()


def test_yaw_90_looks_along_plus_y():
    pose = carla_transform([1.0, 2.0, 3.0], [0, 90, 0])
    np.testing.assert_allclose(pose[:3, 0], [0, 1, 0], atol=1e-12)  # forward axis
    np.testing.assert_allclose(pose[:3, 1], [-1, 0, 0], atol=1e-12)  # right axis
    K = intrinsics(W, H, FOV)
    uv, valid = project(np.array([[1.0, 12.0, 3.0]]), pose, K, W, H)
    np.testing.assert_allclose(uv[0], [W / 2, H / 2], atol=1e-9)
    assert valid[0]


def test_pitch_up_and_roll_signs():
    K = intrinsics(W, H, FOV)
    # positive pitch looks up: a point straight ahead now appears below the centre
    uv, _ = project(np.array([[10.0, 0, 0]]), carla_transform([0, 0, 0], [10, 0, 0]), K, W, H)
    assert uv[0, 1] > H / 2 and uv[0, 0] == pytest.approx(W / 2)
    np.testing.assert_allclose(uv[0, 1], H / 2 + K[1, 1] * np.tan(np.radians(10)))
    # positive roll tilts the right axis down: a point to the right and level appears above the centre
    uv, _ = project(np.array([[10.0, 2.0, 0]]), carla_transform([0, 0, 0], [0, 0, 20]), K, W, H)
    assert uv[0, 0] > W / 2 and uv[0, 1] < H / 2


def test_behind_outside_and_nan_are_invalid():
    K = intrinsics(W, H, FOV)
    pose = carla_transform([0, 0, 0], [0, 0, 0])
    pts = np.array([[-5.0, 0, 0], [1.0, 50.0, 0], [np.nan, np.nan, np.nan], [5.0, 0, 0]])
    _, valid = project(pts, pose, K, W, H)
    assert valid.tolist() == [False, False, False, True]
    _, valid = project(pts[3:], np.full((1, 4, 4), np.nan), K, W, H)  # NaN pose
    assert not valid.any()


def test_round_trip_with_unproject_and_per_point_poses():
    rng = np.random.default_rng(0)
    n = 50
    poses = carla_transform(rng.normal(0, 20, (n, 3)), rng.uniform(-30, 30, (n, 3)) * [0.3, 6, 0.3])
    K = intrinsics(W, H, FOV)
    uv = rng.uniform([0, 0], [W, H], (n, 2))
    depth = rng.uniform(1, 80, n)
    world = unproject(uv, depth, poses, K)
    uv2, valid = project(world, poses, K, W, H)
    np.testing.assert_allclose(uv2, uv, atol=1e-7)
    assert valid.all()
    np.testing.assert_allclose(world_to_camera(world, poses)[:, 0], depth, atol=1e-9)


def test_broadcasts_and_is_rigid():
    T = carla_transform(np.zeros((7, 3)), np.random.default_rng(1).uniform(-180, 180, (7, 3)))
    assert T.shape == (7, 4, 4)
    R = T[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (7, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0)


@pytest.mark.parametrize("args, name", [((0, 10, 90), "width"), ((10, -1, 90), "height"),
                                        ((10, 10, 180), "fov_deg"), ((10, 10, 0), "fov_deg")])
def test_bad_intrinsics(args, name):
    with pytest.raises(ValueError, match=name):
        intrinsics(*args)


def test_bad_shapes():
    K = intrinsics(W, H, FOV)
    with pytest.raises(ValueError, match="points_world"):
        project(np.zeros((3, 2)), np.eye(4), K, W, H)
    with pytest.raises(ValueError, match="cam_to_world"):
        project(np.zeros((3, 3)), np.eye(3), K, W, H)
    with pytest.raises(ValueError, match="rotation"):
        carla_transform([0, 0, 0], [0, 0])

