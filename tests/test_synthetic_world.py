"""The synthetic world's simulation: routes, lights, the expert driver and its commands."""

import numpy as np
import pytest

from gazeattn.synthetic.actors import GREEN, PERIOD, RED, YELLOW, LightSchedule
from gazeattn.synthetic.route import COMMAND_DISTANCE, STEP, STOP_BEFORE_NODE, plan_route
from gazeattn.synthetic.town import LANE, build_town, right_of
from gazeattn.synthetic.world import NONE_DISTANCE, World
from gazeattn.vocab import COMMAND_INDEX

FPS = 10.0


@pytest.fixture(scope="module")
def town():
    return build_town("Town01", seed=0)


def drive(world: World, frames: int, fps: float = FPS):
    out = []
    for _ in range(frames):
        out.append(world.observe(1.0 / fps))
        world.advance(1.0 / fps)
    return out


def test_right_of_follows_carla_yaw():
    # yaw 90 deg (a right turn from +x) points along +y: the right of +x is +y
    np.testing.assert_allclose(right_of(np.array([1.0, 0.0])), [0.0, 1.0])
    np.testing.assert_allclose(right_of(np.array([0.0, 1.0])), [-1.0, 0.0])


def test_route_is_a_lane_centre_polyline_with_turn_commands(town):
    route = plan_route(town, np.random.default_rng(1), 600.0)
    steps = np.linalg.norm(np.diff(route.points, axis=0), axis=1)
    assert steps.max() < STEP * 1.05 and steps.min() > STEP * 0.5  # resampled every STEP metres
    assert route.junctions, "a 600 m route crosses junctions"
    for j in route.junctions:
        node = town.nodes[j.node]
        # the stop point is STOP_BEFORE_NODE before the junction centre, on the right-hand lane
        i = route.index(j.s_stop)
        d = np.array([np.cos(route.heading[i]), np.sin(route.heading[i])])
        rel = node - route.points[i]
        assert float(rel @ d) == pytest.approx(STOP_BEFORE_NODE, abs=0.6)
        assert float(rel @ right_of(d)) == pytest.approx(-LANE, abs=0.05)  # node lies LANE to the left
        turn = np.degrees(route.heading[route.index(j.s_exit)] - route.heading[route.index(j.s_entry)])
        expected = {COMMAND_INDEX["left"]: -90.0, COMMAND_INDEX["right"]: 90.0, COMMAND_INDEX["straight"]: 0.0}
        assert turn == pytest.approx(expected[j.command], abs=3.0)


def test_lights_never_green_on_both_roads_and_hold_red(town):
    sched = LightSchedule(town, np.random.default_rng(0))
    for t in np.arange(0.0, PERIOD, 0.25):
        states = sched.states(t)
        for n in np.unique(town.light_node):
            ax = town.light_axis[town.light_node == n]
            st = states[town.light_node == n]
            assert not ((st[ax == 0] != RED).any() and (st[ax == 1] != RED).any()), (n, t)
    sched.hold_red(0, 5.0)
    assert sched.states(0.0)[0] == RED and sched.states(4.9)[0] == RED and sched.states(5.1)[0] == GREEN
    assert set(np.unique(sched.states(5.0 + 9.5))) <= {GREEN, YELLOW, RED}


def test_expert_stops_before_a_red_light(town):
    world = World(town, np.random.default_rng(3), 300.0, vehicles=0, pedestrians=0, lead_in=45.0, red_for=15.0)
    j = world.route.junctions[0]
    frames = drive(world, 145)  # 14.5 s: red all along
    s = np.array([f.s for f in frames])
    v = np.array([f.speed for f in frames])
    assert v.max() > 4.0  # it drove towards the light first
    assert (s <= j.s_stop + 0.3).all()  # never past the stop point while red
    assert s[-1] == pytest.approx(j.s_stop, abs=1.0)
    assert v[-20:].max() < 0.05  # and waits there
    assert all(f.traffic for f in frames[-20:]) and frames[-1].reason == "light"


def test_expert_goes_on_green_and_turns_without_leaving_its_lane(town):
    world = World(town, np.random.default_rng(3), 300.0, vehicles=0, pedestrians=0, lead_in=45.0, red_for=3.0)
    j = world.route.junctions[0]
    frames = drive(world, 200)
    assert frames[-1].s > j.s_exit + 10.0
    lat = np.array([f.lateral for f in frames if not f.in_junction])
    assert np.abs(lat).max() < 0.6  # pure pursuit keeps the lane centre (within 0.6 m after a turn)
    for f in frames:
        assert -1.0 <= f.clean.steer <= 1.0 and 0.0 <= f.clean.throttle <= 1.0 and 0.0 <= f.clean.brake <= 1.0
        assert f.clean.throttle == 0.0 or f.clean.brake == 0.0


def test_command_changes_before_each_junction_and_is_none_at_the_end(town):
    world = World(town, np.random.default_rng(5), 260.0, vehicles=0, pedestrians=0)
    frames = drive(world, 900)
    assert world.ego.at_end and frames[-1].speed < 0.05
    s = np.array([f.s for f in frames])
    cmd = np.array([f.command for f in frames])
    for j in world.route.junctions:
        before = (s > j.s_command - 6.0) & (s < j.s_command - 0.5)
        during = (s >= j.s_command + 0.5) & (s <= j.s_entry)
        assert during.any() and (cmd[during] == j.command).all()
        assert (cmd[before] == COMMAND_INDEX["follow"]).all()
        assert j.s_entry - j.s_command == COMMAND_DISTANCE
    end = s > world.route.length - NONE_DISTANCE + 0.5
    assert end.any() and (cmd[end] == COMMAND_INDEX["none"]).all()


def test_expert_stops_behind_a_stopped_vehicle(town):
    world = World(town, np.random.default_rng(3), 300.0, vehicles=0, pedestrians=0, lead_in=45.0, red_for=15.0)
    drive(world, 145)  # the ego waits at the red light
    leader_s = world.ego.s
    follower = World(town, np.random.default_rng(3), 300.0, vehicles=0, pedestrians=0, lead_in=45.0, red_for=15.0)
    follower.traffic.routes = [world.route]  # a parked car where the first ego stopped
    follower.traffic.s = np.array([leader_s])
    follower.traffic.v = np.zeros(1)
    follower.traffic.cruise = np.zeros(1)
    follower.traffic.colour = np.zeros((1, 3))
    frames = drive(follower, 145)
    assert frames[-1].speed < 0.05 and frames[-1].reason == "vehicle"
    assert leader_s - frames[-1].s == pytest.approx(7.5, abs=1.0)  # VEHICLE_GAP centre to centre


def test_expert_stops_for_a_pedestrian_on_its_lane(town):
    world = World(town, np.random.default_rng(3), 300.0, vehicles=0, pedestrians=1)
    target = world.route.point(30.0)
    peds = world.peds  # one person standing on the ego's lane, 30 m ahead
    peds.start, peds.u, peds.t = target[None].copy(), np.array([[1.0, 0.0]]), np.zeros(1)
    peds.lat, peds.speed, peds.crossing = np.zeros(1), np.zeros(1), np.array([True])
    peds.length = np.array([1e9])
    frames = drive(world, 120)
    np.testing.assert_allclose(peds.positions()[0], target)
    assert frames[-1].speed < 0.05 and frames[-1].reason == "pedestrian"
    assert 30.0 - frames[-1].s == pytest.approx(5.5, abs=1.0)  # PEDESTRIAN_GAP before the person


def test_steering_noise_changes_executed_controls_only(town):
    world = World(town, np.random.default_rng(2), 400.0, vehicles=0, pedestrians=0, noise_rate=0.5)
    frames = drive(world, 300)
    noisy = np.array([f.noise for f in frames])
    assert 0.05 < noisy.mean() < 0.8
    diff = np.array([f.executed.steer - f.clean.steer for f in frames])
    assert (np.abs(diff[noisy]) > 0).mean() > 0.8 and (diff[~noisy] == 0).all()
    # the clean controls steer back: 2.5 s after a perturbation ends the lane error has shrunk
    lat = np.abs([f.lateral for f in frames])
    ends = np.flatnonzero(noisy[:-1] & ~noisy[1:]) + 1
    checked = 0
    for e in ends:
        if e + 25 < len(frames) and not noisy[e : e + 26].any() and lat[e] > 0.2:
            assert lat[e + 25] < 0.5 * lat[e]
            checked += 1
    assert checked >= 2


def test_same_seed_same_drive(town):
    a = drive(World(town, np.random.default_rng(9), 300.0, 5, 10, noise_rate=0.2), 120)
    b = drive(World(town, np.random.default_rng(9), 300.0, 5, 10, noise_rate=0.2), 120)
    assert [(f.pos.tolist(), f.speed, f.command, f.clean.steer) for f in a] == [
        (f.pos.tolist(), f.speed, f.command, f.clean.steer) for f in b
    ]
