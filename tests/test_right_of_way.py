"""Right of way inside junctions (synthetic/junctions.py) on hand-made scenes, and the expert among traffic.

Town01's junction node 5 at (90, 70) has four roads: to node 4 (west), 6 (east), 1 (y = 0) and 9 (y = 140).
CARLA's axes are left-handed: a car heading +x has +y on its right, so one coming from node 9 comes from its right.
"""

import numpy as np
import pytest

from gazeattn.driving.agents import ExpertAgent
from gazeattn.driving.runner import make_env, run_episode
from gazeattn.driving.suite import Suite
from gazeattn.synthetic.actors import COMMITTED, GREEN, GREEN_S, OFF, PERIOD, RED, Traffic
from gazeattn.synthetic.collisions import VEHICLE_HALF, Footprints, overlaps
from gazeattn.synthetic.config import CilSpec
from gazeattn.synthetic.episodes import town
from gazeattn.synthetic.infractions import Monitor
from gazeattn.synthetic.junctions import APPROACH, TIE, RightOfWay
from gazeattn.synthetic.route import STOP_BEFORE_NODE, Route, route_along
from gazeattn.synthetic.world import World

H = 0.05  # the world's physics step (s)
EAST, FROM_RIGHT, WEST_LEFT = [4, 5, 6, 7], [9, 5, 1], [6, 5, 9]  # straight on; straight across; a left turn


@pytest.fixture(scope="module")
def tw():
    return town("Town01", 0)


def lane(tw, nodes: list[int], to_stop: float) -> Route:
    """The route along nodes that starts to_stop metres before its first junction's stop point."""
    span = float(np.linalg.norm(tw.nodes[nodes[1]] - tw.nodes[nodes[0]]))
    return route_along(tw, nodes, span - STOP_BEFORE_NODE - to_stop)


def drive(tw, routes, speeds, seconds, states, rule=True):
    """Traffic on `routes` at constant cruise `speeds` (starting at them) for `seconds`; states(t) the lights.

    Rows (t, s (N,), v (N,), give_way (N,), the first two footprints overlap).
    """
    traffic = Traffic(tw, np.random.default_rng(0), 0, 0.0, np.zeros(2))
    n = len(routes)
    traffic.routes, traffic.s, traffic.colour = list(routes), np.zeros(n), np.zeros((n, 3))
    traffic.v, traffic.cruise = np.array(speeds, dtype=float), np.array(speeds, dtype=float)
    row, far, log = RightOfWay(tw), np.array([-1e4, -1e4]), []
    for k in range(round(seconds / H)):
        t = k * H
        give = row.update(t, traffic.routes, traffic.s, traffic.v, states(t)) if rule else np.full(n, np.inf)
        traffic.step(H, states(t), far, np.zeros((0, 2)), -1, give)
        pos, yaw = traffic.poses()
        hit = overlaps(pos[0], VEHICLE_HALF, yaw[0], Footprints(pos[1:2], np.array([VEHICLE_HALF]), yaw[1:2], [1]))
        log.append((t + H, traffic.s.copy(), traffic.v.copy(), give, bool(hit[0])))
    return log


def first(log, row: int, past: float) -> float:
    """When vehicle `row` first got past arc length `past`."""
    return next(t for t, s, *_ in log if s[row] > past)


def off(tw):
    return lambda t: np.full(len(tw.light_obj), OFF)


def test_unsignalled_the_first_to_arrive_goes_and_the_other_waits_until_the_junction_is_clear(tw):
    # A (3 m/s) starts 21 m before its stop point and arrives at 0.33 s; B (6 m/s, from A's right) starts 50 m
    # before and arrives at 5.0 s: A is first, though both would reach the crossing at about 10 s
    a, b = lane(tw, EAST, 21.0), lane(tw, FROM_RIGHT, 50.0)
    ja, jb = a.junctions[0], b.junctions[0]
    log = drive(tw, [a, b], [3.0, 6.0], 16.0, off(tw))
    assert not any(hit for *_, hit in log)
    assert min(v[0] for _, _, v, _, _ in log) == pytest.approx(3.0, abs=0.1)  # A never slows down
    waiting = [(t, s[1]) for t, s, v, give, _ in log if v[1] < 0.05]
    assert waiting and all(g[1] == jb.s_stop for _, s, _, g, _ in log if s[1] > jb.s_stop - 5.0 and s[0] < ja.s_exit)
    assert max(s for _, s in waiting) - jb.s_stop == pytest.approx(0.4, abs=0.3)  # B halts at its stop point
    a_clear, b_line = first(log, 0, ja.s_exit), first(log, 1, jb.s_stop + COMMITTED)
    assert a_clear == pytest.approx(10.95, abs=0.1) and b_line == pytest.approx(11.6, abs=0.2)  # then B goes
    # without the rule B drives into A in the middle of the junction
    assert any(hit for *_, hit in drive(tw, [a, b], [3.0, 6.0], 16.0, off(tw), rule=False))


def test_unsignalled_simultaneous_arrival_gives_priority_to_the_right(tw):
    a, b = lane(tw, EAST, 25.0), lane(tw, FROM_RIGHT, 25.0)  # both 25 m out at 8 m/s: they arrive together
    log = drive(tw, [a, b], [8.0, 8.0], 12.0, off(tw))
    assert not any(hit for *_, hit in log)
    ja, jb = a.junctions[0], b.junctions[0]
    assert first(log, 1, jb.s_stop + COMMITTED) == pytest.approx(3.2, abs=0.1)  # B, on A's right, drives on
    assert min(v[1] for t, _, v, _, _ in log if t < 4.0) > 7.9
    assert min(v[0] for _, _, v, _, _ in log) < 0.05  # A stops at its line ...
    assert first(log, 0, ja.s_stop + COMMITTED) > first(log, 1, jb.s_exit)  # ... until B has left
    assert any(hit for *_, hit in drive(tw, [a, b], [8.0, 8.0], 12.0, off(tw), rule=False))
    # the same scene, the same decisions (no randomness in the rule)
    again = drive(tw, [a, b], [8.0, 8.0], 12.0, off(tw))
    assert all(np.array_equal(x[1], y[1]) for x, y in zip(log, again, strict=True))


def test_simultaneous_opposite_arrivals_the_left_turn_waits_for_the_oncoming_car(tw):
    a, c = lane(tw, EAST, 25.0), lane(tw, WEST_LEFT, 25.0)
    log = drive(tw, [a, c], [8.0, 8.0], 12.0, off(tw))
    assert not any(hit for *_, hit in log)
    assert min(v[0] for _, _, v, _, _ in log) > 7.9  # the straight-on car never slows down
    assert first(log, 1, c.junctions[0].s_stop + COMMITTED) > first(log, 0, a.junctions[0].s_exit)
    assert any(hit for *_, hit in drive(tw, [a, c], [8.0, 8.0], 12.0, off(tw), rule=False))


def test_a_signalled_junction_the_light_rules_not_the_arrival(tw):
    # B arrives first (10 m out) but its light is red until 6 s; A arrives 2.5 s later on green and goes
    a, b = lane(tw, EAST, 40.0), lane(tw, FROM_RIGHT, 10.0)
    ja, jb = a.junctions[0], b.junctions[0]

    def states(t):
        out = np.full(len(tw.light_obj), RED)
        out[ja.light if t < 6.0 else jb.light] = GREEN
        return out

    log = drive(tw, [a, b], [8.0, 6.0], 14.0, states)
    assert not any(hit for *_, hit in log)
    assert min(v[0] for _, _, v, _, _ in log) > 7.9  # A crosses at full speed: B's earlier arrival claims nothing
    assert all(np.isinf(g[0]) for *_, g, _ in log)
    assert [t for t, s, v, _, _ in log if v[1] < 0.05][0] < 3.0  # B waits at its red
    # A is still inside when the lights change at 6 s: B, on green now, gives way until A has left
    a_clear = first(log, 0, ja.s_exit)
    assert a_clear == pytest.approx(6.65, abs=0.1)
    assert all(g[1] == jb.s_stop for t, *_, g, _ in log if 6.0 < t < a_clear)
    assert first(log, 1, jb.s_stop + COMMITTED) > a_clear


def test_an_arrival_within_tie_seconds_is_simultaneous(tw):
    row = RightOfWay(tw)
    a, b = lane(tw, EAST, APPROACH - 0.1), lane(tw, FROM_RIGHT, APPROACH + 1.0)
    states = np.full(len(tw.light_obj), OFF)
    s, v = np.zeros(2), np.array([8.0, 8.0])
    assert row.update(0.0, [a, b], s, v, states).tolist() == [np.inf, np.inf]  # A has arrived, alone
    assert row.queues[5] == [0]
    s[1] = 1.5  # B arrives TIE - 0.1 s later, from A's right: it goes first
    give = row.update(TIE - 0.1, [a, b], s, v, states)
    assert row.queues[5] == [1, 0] and give[0] == a.junctions[0].s_stop and np.isinf(give[1])
    late = RightOfWay(tw)
    late.update(0.0, [a, b], np.zeros(2), v, states)
    give = late.update(TIE + 0.1, [a, b], s, v, states)  # later than TIE: A keeps its turn
    assert late.queues[5] == [0, 1] and np.isinf(give[0]) and give[1] == b.junctions[0].s_stop


def test_the_expert_gives_way_to_a_vehicle_already_inside_the_junction(tw):
    def scene(rule: bool):
        ego_route = lane(tw, EAST, 10.0)
        world = World(tw, np.random.default_rng(0), 0.0, 0, 0, route=ego_route)
        j = ego_route.junctions[0]
        world.lights.offset[j.node] = (-tw.light_axis[j.light] * PERIOD / 2) % PERIOD  # the ego's green from t 0
        other = lane(tw, FROM_RIGHT, 10.0)  # 2 m past its stop point, crossing at 1.5 m/s on its red
        jo = other.junctions[0]
        world.traffic.routes, world.traffic.s, world.traffic.colour = [other], np.array([jo.s_stop + 2.0]), np.zeros((1, 3))
        world.traffic.v, world.traffic.cruise = np.full(1, 1.5), np.full(1, 1.5)
        world.ego.v = 8.0
        if not rule:
            world.right_of_way.update = lambda t, routes, s, v, states: np.full(len(routes), np.inf)
        monitor, frames, cleared = Monitor(world, 1e3), [], None
        for _ in range(200):
            frames.append(world.observe(0.1))
            world.advance(0.1, frames[-1].clean)
            monitor.update(world.observe(0.1))
            if cleared is None and world.traffic.s[0] > jo.s_exit:
                cleared = world.t
        return j, frames, monitor, cleared

    j, frames, monitor, cleared = scene(rule=True)
    assert monitor.totals["collision_vehicle"] == 0
    halted = [f for f in frames if f.speed < 0.05 and f.t < cleared]
    assert halted and all(f.reason == "vehicle" for f in halted if f.t < GREEN_S)  # then its light turns
    assert max(f.s for f in halted) - j.s_stop == pytest.approx(0.5, abs=0.3)  # at its stop point
    assert next(f.t for f in frames if f.s > j.s_stop + COMMITTED) > cleared  # it enters once the other has left
    assert frames[-1].s > j.s_exit
    assert scene(rule=False)[2].totals["collision_vehicle"] == 1  # without the rule it drives into it


def test_the_expert_stops_for_a_pedestrian_on_the_far_lane_walking_into_its_own(tw):
    # the suite's two pedestrian collisions before the rule: a person crossing the far lane reached the ego's lane
    # when the ego, at 8 m/s, was 3 m away; the way still to cross is now taken, so the ego stops before it (with
    # only where the person stands taken, this scene is a collision)
    world = World(tw, np.random.default_rng(0), 0.0, 0, 1, route=lane(tw, EAST, 45.0))
    world.ego.v = 8.0
    x = world.ego.pos[0] + 22.0
    peds = world.peds  # on edge 4 -> 5 (along +x), 22 m ahead, on the far lane 0.4 m from its kerb, walking across at 1.5 m/s
    peds.start, peds.u, peds.t, peds.length = tw.nodes[[4]].copy(), np.array([[1.0, 0.0]]), np.array([x]), np.array([90.0])
    peds.lat, peds.side, peds.speed, peds.crossing = np.array([-3.1]), np.array([-1.0]), np.array([1.5]), np.array([True])
    monitor = Monitor(world, 1e3)
    frames = []
    for _ in range(80):
        frames.append(world.observe(0.1))
        world.advance(0.1, frames[-1].clean)
        monitor.update(world.observe(0.1))
    assert monitor.totals["collision_pedestrian"] == 0
    assert min(f.speed for f in frames) < 0.05 and frames[-1].pos[0] > x + 5.0  # it waited, then drove on
    assert x - max(f.pos[0] for f in frames if f.speed < 0.05) == pytest.approx(5.5, abs=1.0)  # PEDESTRIAN_GAP


# navigation_dynamic episodes of the suite (10 per cell) in which the expert collided before the rule (at
# 5b93c57): with a vehicle at 6.5 s, with a pedestrian at 9.8 s; each driven a little past that time
SAMPLE = {"new_town_weather/007": 80, "new_town_weather/002": 110}


def test_the_expert_among_traffic_collides_with_nothing():
    plan = {e.key: e for e in Suite(tasks=["navigation_dynamic"], episodes=10).plan()}
    tiny = CilSpec(width=40, height=20, hires_width=40, hires_height=20)
    for key, steps in SAMPLE.items():
        spec = plan[f"navigation_dynamic/{key}"]
        r = run_episode(make_env(spec, camera=tiny), spec, ExpertAgent(), max_steps=steps)
        assert r["end"] == "max_steps" and r["distance"] > 30.0, (key, r)
        assert {k: n for k, n in r["infractions"].items() if n} == {}, (key, r["infractions"])
