"""The roof-camera renderer: projection through gazeattn.geometry, near-plane clipping, painter's order, lamps."""

import numpy as np
import pytest

from gazeattn.geometry import project
from gazeattn.synthetic.actors import GREEN, RED
from gazeattn.synthetic.mesh import box_faces, concat_faces
from gazeattn.synthetic.render import CameraRig, Renderer
from gazeattn.synthetic.route import plan_route
from gazeattn.synthetic.town import build_town
from gazeattn.synthetic.weather import WEATHERS, get_weather
from gazeattn.synthetic.world import World

RIG = CameraRig(160, 80, 90.0, mount_x=0.0, mount_z=1.7, pitch=0.0)


@pytest.fixture(scope="module")
def town():
    return build_town("Town01", seed=0)


@pytest.fixture(scope="module")
def lane(town):
    """A point in the middle of a long straight road and the heading along it."""
    a, c = town.edges[0]
    route = plan_route(town, np.random.default_rng(0), 30.0, start=(a, c), start_offset=30.0)
    return route.points[0], float(route.heading[0])


def _ahead(pos, yaw, fwd, right=0.0):
    d = np.array([np.cos(yaw), np.sin(yaw)])
    return pos + fwd * d + right * np.array([-d[1], d[0]])


def test_near_box_hides_far_box_and_centres_project_onto_their_ids(town, lane):
    pos, yaw = lane
    r = Renderer(town, get_weather("ClearNoon"), RIG)
    pose = r.pose(pos, yaw)
    near_id, far_id = town.num_objects + 1, town.num_objects + 2
    near_c, far_c = _ahead(pos, yaw, 8.0), _ahead(pos, yaw, 16.0)
    faces = concat_faces([
        box_faces([[*far_c, 0.0]], [[2.0, 3.0, 3.0]], np.degrees(yaw), [[200, 0, 0]], far_id),
        box_faces([[*near_c, 0.0]], [[1.0, 1.0, 1.2]], np.degrees(yaw), [[0, 0, 200]], near_id),
    ])  # fmt: skip
    img, ids = r.render(pose, faces, ids=True)
    assert img.shape == (80, 160, 3) and img.dtype == np.uint8 and ids.shape == (80, 160)
    uv, ok = project(np.array([[*near_c, 0.6], [*far_c, 2.6]]), pose, r.K, 160, 80)
    assert ok.all()
    (u0, v0), (u1, v1) = uv.astype(int)
    assert ids[v0, u0] == near_id  # drawn after (in front of) the far box although it lies inside its outline
    assert ids[v1, u1] == far_id  # above the near box only the far one shows
    # hand-computed: the near box's top edge (1.2 m at 8 m, camera at 1.7 m) lies f * 0.5 / 8 px below centre
    f = r.K[0, 0]
    col = ids[:, u0]
    top = np.flatnonzero(col == near_id).min()
    assert top == pytest.approx(40 + f * 0.5 / 8.0, abs=1.0)
    # the drawn colour is the box's (shaded) blue
    assert img[v0, u0, 2] > 2 * img[v0, u0, 0]


def test_box_reaching_behind_the_camera_is_clipped_not_garbled(town, lane):
    pos, yaw = lane
    r = Renderer(town, get_weather("CloudyNoon"), RIG)
    pose = r.pose(pos, yaw)
    oid = town.num_objects + 5
    c = _ahead(pos, yaw, 2.0, right=1.5)  # 8 m long: from 2 m behind to 6 m ahead, its left side 1 m right of us
    faces = box_faces([[*c, 0.0]], [[8.0, 1.0, 3.0]], np.degrees(yaw), [[0, 200, 0]], oid)
    _, ids = r.render(pose, faces, ids=True)
    covered = ids == oid
    assert covered[:, :80].sum() == 0  # nothing on the left half
    assert covered[40, -1] and covered[:, -1].mean() > 0.8  # the wall fills the right edge top to bottom
    # its near-plane cut: the left side (1 m right of the camera) reaches the edge of a 90 deg view
    xs = np.flatnonzero(covered[40])
    assert xs.min() == pytest.approx(80 + r.K[0, 0] * 1.0 / 6.0, abs=2.0)  # its far end, 6 m ahead


def test_road_below_the_horizon_and_sky_above(town, lane):
    pos, yaw = lane
    r = Renderer(town, get_weather("ClearNoon"), RIG)
    img, ids = r.render(r.pose(pos, yaw), ids=True)
    sky, road = img[2, 80].astype(int), img[70, 80].astype(int)
    assert sky[2] > sky[0] + 40  # blue sky
    assert abs(road[0] - road[2]) < 25 and road.mean() < 110  # grey asphalt
    assert ids[70, 80] == 0


def test_lamp_colour_is_visible_from_the_waiting_car(town):
    rig = CameraRig(256, 112, 90.0)
    for red_for, lit in ((10.0, "red"), (None, "green")):
        world = World(town, np.random.default_rng(4), 200.0, 0, 0, lead_in=8.7, red_for=red_for)
        j = world.route.junctions[0]
        states = world.light_states()
        if red_for is None:
            world.lights.hold_red(j.light, 0.01)  # turns green right away
            states = world.lights.states(0.5)
        assert states[j.light] == (RED if lit == "red" else GREEN)
        r = Renderer(town, get_weather("ClearNoon"), rig)
        pose = r.pose(world.ego.pos, world.ego.yaw)
        img = r.render(pose, light_states=states)
        rows = town.lamp_faces[j.light]
        centre = town.faces.verts[rows[0 if lit == "red" else 2]].mean(axis=0)
        uv, ok = project(centre[None], pose, r.K, 256, 112)
        assert ok[0]
        u, v = uv[0].astype(int)
        px = img[v, u].astype(int)
        if lit == "red":
            assert px[0] > 180 and px[1] < 100
        else:
            assert px[1] > 180 and px[0] < 120


def test_weathers_change_light_and_rain_adds_streaks(town, lane):
    pos, yaw = lane
    means = {}
    for name in WEATHERS:
        r = Renderer(town, get_weather(name), RIG)
        means[name] = r.render(r.pose(pos, yaw), rng=np.random.default_rng(0)).reshape(-1, 3).mean(0)
    assert means["ClearNoon"].mean() > means["HardRainNoon"].mean() + 10
    red_blue = {k: v[0] - v[2] for k, v in means.items()}
    assert red_blue["ClearSunset"] > red_blue["ClearNoon"] + 20
    r = Renderer(town, get_weather("HardRainNoon"), RIG)
    a = r.render(r.pose(pos, yaw), rng=np.random.default_rng(1))
    b = r.render(r.pose(pos, yaw), rng=np.random.default_rng(2))
    c = r.render(r.pose(pos, yaw), rng=np.random.default_rng(1))
    assert (a != b).any() and (a == c).all()  # streaks vary per frame, deterministically
    with pytest.raises(ValueError, match="weather: unknown preset 'Foggy'"):
        get_weather("Foggy")
