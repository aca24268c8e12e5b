"""Collisions and infractions of the synthetic world: footprint overlaps, contacts, lane shares, episode ends."""

import numpy as np
import pytest

from gazeattn.synthetic.actors import COMMITTED, GREEN, RED, YELLOW, red_light_stop
from gazeattn.synthetic.collisions import (
    EGO_MASS,
    Contacts,
    Footprints,
    overlaps,
    static_footprints,
)
from gazeattn.synthetic.episodes import cil_targets, town
from gazeattn.synthetic.expert import Controls
from gazeattn.synthetic.goals import draw_route
from gazeattn.synthetic.infractions import (
    BLOCKED_S,
    HALF_WIDTH,
    Monitor,
    lane_shares,
    red_lights_run,
    stop_line,
    timeout_s,
)
from gazeattn.synthetic.route import STOP_BEFORE_NODE, plan_route
from gazeattn.synthetic.town import KINDS, ROAD_HALF
from gazeattn.synthetic.world import World

EGO = (2.25, 0.95)


def one(x: float, y: float, half=(2.25, 0.95), yaw: float = 0.0) -> Footprints:
    return Footprints(np.array([[x, y]]), np.array([half]), np.array([yaw]), np.array([7]))


@pytest.fixture(scope="module")
def tw():
    return town("Town01", 0)


def test_axis_aligned_cars_overlap_when_closer_than_their_length():
    assert overlaps([0, 0], EGO, 0.0, one(4.4, 0.0))[0]  # 4.5 m long each: 0.1 m into each other
    assert not overlaps([0, 0], EGO, 0.0, one(4.6, 0.0))[0]
    assert overlaps([0, 0], EGO, 0.0, one(0.0, 1.8))[0]  # 1.9 m wide each
    assert not overlaps([0, 0], EGO, 0.0, one(0.0, 2.0))[0]
    assert not overlaps([0, 0], EGO, 0.0, one(4.5, 0.0))[0]  # touching is not overlapping


def test_a_rotated_square_meets_the_car_at_its_half_diagonal():
    # a 1 m square turned 45 degrees reaches 0.7071 m from its centre along the car's axes
    sq = dict(half=(0.5, 0.5), yaw=np.pi / 4)
    assert overlaps([0, 0], EGO, 0.0, one(2.9, 0.0, **sq))[0]  # 2.25 + 0.707 = 2.957
    assert not overlaps([0, 0], EGO, 0.0, one(3.0, 0.0, **sq))[0]
    assert overlaps([0, 0], EGO, 0.0, one(0.0, 1.6, **sq))[0]  # 0.95 + 0.707 = 1.657
    assert not overlaps([0, 0], EGO, 0.0, one(0.0, 1.7, **sq))[0]
    # the car turned 90 degrees: its length now lies along y
    assert overlaps([0, 0], EGO, np.pi / 2, one(0.0, 2.9, **sq))[0]
    assert not overlaps([0, 0], EGO, np.pi / 2, one(2.9, 0.0, **sq))[0]


def test_static_footprints_are_the_objects_at_car_height(tw):
    fp = static_footprints(tw)
    assert len(fp) == tw.num_objects - 1  # every object but the ground
    kind = np.array(KINDS)[tw.obj_kind[fp.ids]]
    size = np.sort(2 * fp.half, axis=1)
    np.testing.assert_allclose(size[kind == "tree"], [[0.35, 0.35]] * (kind == "tree").sum())  # trunk, no crown
    np.testing.assert_allclose(size[kind == "light"], [[0.2, 0.2]] * (kind == "light").sum())  # pole, no head
    np.testing.assert_allclose(size[kind == "sign"], [[0.1, 0.1]] * (kind == "sign").sum())  # post, no panel
    np.testing.assert_allclose(size[kind == "mailbox"], [[0.45, 0.5]] * (kind == "mailbox").sum())
    b = kind == "building"  # axis-aligned boxes: the footprint is their bounds
    ext = np.sort((tw.obj_max - tw.obj_min)[fp.ids[b], :2], axis=1)
    np.testing.assert_allclose(size[b], ext, atol=1e-9)
    np.testing.assert_allclose(fp.centre[b], ((tw.obj_max + tw.obj_min) / 2)[fp.ids[b], :2], atol=1e-9)


def _world(tw, vehicles=0, pedestrians=0, seed=0):
    return World(tw, np.random.default_rng(seed), 200.0, vehicles, pedestrians)


def test_contact_with_a_tree_is_one_collision_of_mass_times_speed(tw):
    world = _world(tw)
    fp = static_footprints(tw)
    tree = int(np.flatnonzero(tw.obj_kind[fp.ids] == KINDS.index("tree"))[0])
    contacts = Contacts(world)
    world.ego.pos, world.ego.yaw, world.ego.v = fp.centre[tree] + [2.0, 0.0], 0.0, 3.0  # trunk under the rear
    np.testing.assert_array_equal(contacts.update(world), [1, 0, 0])
    np.testing.assert_allclose(contacts.intensity, [EGO_MASS * 3.0, 0.0, 0.0])
    assert contacts.blocking
    world.t += 1.0  # still touching a second later: the same collision
    np.testing.assert_array_equal(contacts.update(world), [0, 0, 0])
    world.ego.pos = fp.centre[tree] + [6.0, 0.0]
    world.t += 1.0
    np.testing.assert_array_equal(contacts.update(world), [0, 0, 0])
    assert not contacts.blocking
    world.ego.pos, world.ego.v = fp.centre[tree] + [2.0, 0.0], 1.0
    world.t += 2.5  # 2.5 s after the last contact: a new collision
    np.testing.assert_array_equal(contacts.update(world), [1, 0, 0])
    np.testing.assert_allclose(contacts.intensity, [EGO_MASS * 4.0, 0.0, 0.0])


def test_contact_with_a_vehicle_uses_the_relative_speed(tw):
    world = _world(tw, vehicles=1)
    pos, yaw = world.traffic.poses()
    world.traffic.v[:] = 5.0
    ahead = np.array([np.cos(yaw[0]), np.sin(yaw[0])])
    world.ego.pos, world.ego.yaw, world.ego.v = pos[0] + 3.0 * ahead, yaw[0], 2.0
    contacts = Contacts(world)
    np.testing.assert_array_equal(contacts.update(world), [0, 0, 1])  # rear-ended at 5 - 2 = 3 m/s
    np.testing.assert_allclose(contacts.intensity, [0.0, 0.0, EGO_MASS * 3.0])


def test_contact_with_a_pedestrian_uses_the_relative_speed(tw):
    world = _world(tw, pedestrians=1)
    world.ego.pos, world.ego.v = world.peds.positions()[0] + [1.0, 0.0], 0.0  # a standing car
    contacts = Contacts(world)
    np.testing.assert_array_equal(contacts.update(world), [0, 1, 0])
    np.testing.assert_allclose(contacts.intensity, [0.0, EGO_MASS * world.peds.speed[0], 0.0])


def test_lane_shares_as_corl2017_columns_14_and_15():
    w = 2 * HALF_WIDTH
    assert lane_shares(0.0, False) == (0.0, 0.0)
    assert lane_shares(-1.0, False) == pytest.approx((0.0, 0.2 / w))  # 1 m right: 0.2 m over the kerb
    assert lane_shares(1.0, False) == pytest.approx((0.2 / w, 0.0))  # 1 m left: 0.2 m over the centre line
    assert lane_shares(3.5, False) == pytest.approx((1.0, 0.0))  # in the opposite lane
    assert lane_shares(5.0, False) == pytest.approx((1.0, 0.7 / w))  # over the far kerb
    assert lane_shares(-3.0, True) == (0.0, 0.0)  # intersections have no lanes


def test_cil_targets_write_collision_intensities_in_columns_11_to_13(tw):
    frame = _world(tw).observe(0.1)
    row = cil_targets(frame, 0.0, np.array([10.0, 20.0, 30.0]))
    np.testing.assert_array_equal(row[11:14], [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(cil_targets(frame, 0.0)[11:14], [0.0, 0.0, 0.0])


def test_timeout_and_stop_line():
    assert timeout_s(100.0) == pytest.approx(100.0 / (10 / 3.6) + 10.0)  # 46 s
    assert stop_line(10.0) == pytest.approx(10.0 + STOP_BEFORE_NODE - ROAD_HALF - 0.9)  # 3.3 m past the halt


def test_red_light_run_when_the_front_crosses_the_stop_line_at_red(tw):
    route = plan_route(tw, np.random.default_rng(1), 600.0)
    j = route.junctions[0]
    line = stop_line(j.s_stop)
    states = np.full(len(tw.light_obj), GREEN)
    assert red_lights_run(route, line - 0.3, line + 0.3, states) == 0
    states[j.light] = RED
    assert red_lights_run(route, line - 0.3, line + 0.3, states) == 1
    assert red_lights_run(route, line - 0.6, line - 0.3, states) == 0  # not there yet
    assert red_lights_run(route, line, line + 0.5, states) == 0  # crossed before


def test_a_vehicle_stops_for_red_until_its_front_is_at_the_stop_line_and_keeps_to_a_yellow_stop(tw):
    route = plan_route(tw, np.random.default_rng(1), 600.0)
    j = route.junctions[0]
    states = np.full(len(tw.light_obj), RED)
    assert stop_line(j.s_stop) - EGO[0] == pytest.approx(j.s_stop + COMMITTED)  # the front at the line
    # overshooting its stop point by 0.8 m (the old rule let it go from 0.5 m: the expert ran 51 reds in 160
    # episodes), it still stops; with its front over the line it goes on
    assert red_light_stop(route, j.s_stop + 0.8, 1.5, states) == j.s_stop
    assert red_light_stop(route, j.s_stop + 1.1, 1.5, states) == np.inf
    states[:] = YELLOW
    # braking for a yellow, behind its plan: 0.95 m before the stop point at 3.5 m/s (3.5^2 / 12 = 1.02 m to
    # stop at 6 m/s^2; 1.95 m to the line): it keeps stopping (the old rule, to the stop point at 4 m/s^2, went)
    assert red_light_stop(route, j.s_stop - 0.95, 3.51, states) == j.s_stop
    assert red_light_stop(route, j.s_stop - 4.5, 8.3, states) == np.inf  # 5.55 m to the line, 5.74 to stop: it goes
    assert red_light_stop(route, j.s_stop - 7.0, 8.3, states) == j.s_stop
    states[:] = GREEN
    assert red_light_stop(route, j.s_stop - 1.0, 8.3, states) == np.inf


@pytest.mark.parametrize("town_name", ["Town01", "Town02"])
def test_the_expert_runs_no_red_light(town_name):
    from gazeattn.driving.agents import ExpertAgent
    from gazeattn.driving.runner import run_episodes
    from gazeattn.driving.suite import Condition, Suite

    suite = Suite(tasks=["navigation"], conditions=[Condition("c", town_name, ["ClearNoon"])], episodes=4, seed=0)
    results = list(run_episodes(suite.plan(), ExpertAgent(), 0))
    assert all(r["success"] for r in results)
    assert sum(r["infractions"]["red_light"] for r in results) == 0, results
    assert sum(r["distance"] for r in results) > 800  # metres past junctions, lights of every phase


def test_monitor_counts_a_forced_red_light_and_ends_at_a_route_deviation(tw):
    world = World(tw, np.random.default_rng(3), 0.0, 0, 0, route=draw_route(tw, "navigation", 0))
    j = world.route.junctions[0]
    world.lights.hold_red(j.light, 60.0)
    mon = Monitor(world, timeout=1e3)
    end = None
    for _ in range(400):
        frame = world.observe(0.1)
        world.advance(0.1, Controls(frame.clean.steer, 0.6, 0.0))  # the expert's steering, never braking
        end = mon.update(world.observe(0.1)).end
        if world.ego.s > j.s_exit or end:
            break
    assert mon.totals["red_light"] == 1 and end is None
    for _ in range(100):  # full right lock: off the route
        world.advance(0.1, Controls(1.0, 0.6, 0.0))
        end = mon.update(world.observe(0.1)).end
        if end:
            break
    assert end == "route_deviation"


@pytest.mark.parametrize("length, reason", [(100.0, "timeout"), (220.0, "blocked")])
def test_monitor_ends_a_standing_car_by_timeout_or_blocked(tw, length, reason):
    route = draw_route(tw, "navigation", 1)
    route = route.cut(length)
    world = World(tw, np.random.default_rng(0), 0.0, 0, 0, route=route)
    mon = Monitor(world, timeout=timeout_s(route.length))
    steps = 0
    while True:
        world.advance(0.5, Controls(0.0, 0.0, 1.0))
        steps += 1
        step = mon.update(world.observe(0.5))
        if step.end:
            break
    expected = min(timeout_s(route.length), BLOCKED_S)
    assert step.end == reason and world.t == pytest.approx(expected, abs=0.5)
    assert step.progress == 0.0 and mon.distance == 0.0
