"""The CoRL2017 suite: start/goal pairs per task, conditions, episode plan, runner results, agents and scores."""

import json

import numpy as np
import pytest

from gazeattn.driving import (
    BlindAgent,
    Condition,
    ExpertAgent,
    Suite,
    driving_score,
    infraction_penalty,
    summarise,
)
from gazeattn.driving.runner import run_episodes
from gazeattn.errors import GazeattnError
from gazeattn.synthetic import CilSpec, SynthConfig
from gazeattn.synthetic.episodes import town
from gazeattn.synthetic.goals import GOAL_CLEARANCE, TASKS, curves, draw_route
from gazeattn.synthetic.infractions import INFRACTIONS
from gazeattn.synthetic.weather import TEST_WEATHERS, TRAIN_WEATHERS


@pytest.mark.parametrize("name", ["Town01", "Town02"])
def test_pairs_have_their_tasks_turns_and_a_goal_mid_road(name):
    tw = town(name, 0)
    for task, spec in TASKS.items():
        for k in range(8):
            route = draw_route(tw, task, k)
            n = len(curves(route))
            assert spec.turns[0] <= n <= spec.turns[1], (task, k, n)
            assert spec.length[0] <= route.length <= spec.length[1]
            assert np.linalg.norm(tw.nodes - route.points[-1], axis=1).min() >= GOAL_CLEARANCE
    same = draw_route(tw, "navigation", 3)
    np.testing.assert_array_equal(draw_route(tw, "navigation_dynamic", 3).points, same.points)  # CoRL2017 too
    np.testing.assert_array_equal(draw_route(town(name, 0), "navigation", 3).points, same.points)
    assert not np.array_equal(draw_route(tw, "navigation", 4).points[:5], same.points[:5])


def test_the_default_suite_is_corl2017s_four_tasks_by_four_conditions():
    suite = Suite(episodes=3)
    plan = suite.plan()
    assert len(plan) == 4 * 4 * 3
    cond = {c.name: c for c in suite.conditions}
    assert {c.town for c in suite.conditions} == {"Town01", "Town02"}
    assert set(cond["new_weather"].weathers) == set(TEST_WEATHERS) == {"WetCloudyNoon", "SoftRainSunset"}
    assert set(cond["training"].weathers) <= set(TRAIN_WEATHERS)
    assert not set(TEST_WEATHERS) & set(TRAIN_WEATHERS)
    for e in plan:
        assert (e.vehicles, e.pedestrians) == ({"Town01": (20, 50), "Town02": (15, 50)}[e.town]
                                               if e.task == "navigation_dynamic" else (0, 0))
        assert e.weather in cond[e.condition].weathers
    assert plan == Suite(episodes=3).plan()
    assert len({e.seed for e in plan}) == len(plan)
    assert len({e.key for e in plan}) == len(plan)


@pytest.mark.parametrize("kw, field", [
    ({"tasks": ["parking"]}, "tasks"),
    ({"episodes": 0}, "episodes"),
    ({"conditions": [Condition("x", "Town09", ["ClearNoon"])]}, "conditions.x.town"),
    ({"conditions": [Condition("x", "Town01", ["Snow"])]}, "conditions.x.weathers"),
    ({"population": {"Town01": (-1, 0)}}, "population.Town01"),
])  # fmt: skip
def test_bad_suites_are_one_line_naming_the_field(kw, field):
    with pytest.raises(GazeattnError, match=rf"^{field}: ") as err:
        Suite(**kw).plan()
    assert "\n" not in str(err.value)


def test_test_weathers_stay_out_of_synthetic_training_data():
    assert not set(TEST_WEATHERS) & set(CilSpec().weathers)
    with pytest.raises(GazeattnError, match="^cil.weathers: 'WetCloudyNoon' is a test weather"):
        SynthConfig(cil=CilSpec(weathers=["ClearNoon", "WetCloudyNoon"])).check()


TINY = CilSpec(width=40, height=20, hires_width=40, hires_height=20)  # the camera is not what is tested here


@pytest.fixture(scope="module")
def driven():
    suite = Suite(tasks=["straight", "one_turn"], conditions=[Condition("new_town", "Town02", ["ClearNoon"])],
                  episodes=1)
    plan = suite.plan()
    return plan, list(run_episodes(plan, ExpertAgent(), camera=TINY))


def test_the_expert_completes_its_episodes_and_results_are_json(driven):
    plan, results = driven
    for spec, r in zip(plan, results, strict=True):
        assert json.loads(json.dumps(r)) == r
        assert (r["task"], r["condition"], r["pair"], r["seed"]) == (spec.task, spec.condition, spec.pair, spec.seed)
        assert r["success"] and r["end"] == "goal" and r["route_completion"] == 100.0
        assert r["end_command"] == "none"  # the route's end: no command left to follow
        assert r["turns_completed"] == r["turns"] == (0 if spec.task == "straight" else 1)
        assert set(r["infractions"]) == set(INFRACTIONS)
        assert r["distance"] == pytest.approx(r["route_length"], abs=3.0)
        assert 0 < r["duration"] < r["timeout"]
    assert list(run_episodes(plan[:1], ExpertAgent(), camera=TINY)) == results[:1]  # same episode, same result


def test_a_blind_agent_completes_no_turn(driven):
    plan, _ = driven
    agent = BlindAgent({"follow": (0.0, 0.5, 0.0), "left": (-0.3, 0.3, 0.2)})
    np.testing.assert_allclose(agent.table[3], agent.table[0])  # straight not given: drives as follow
    table = np.array([[0.0, 0.5, 0.0, 7.0], [-0.3, 0.3, 0.2, 5.0], [0.3, 0.3, 0.2, 5.0], [0, 0.2, 0.5, 2.0],
                      [0, 0, 0.4, 1.0]])  # (5, 4): steer, throttle, brake, speed per command
    np.testing.assert_array_equal(BlindAgent.from_table(table).table, table[:, :3].astype(np.float32))
    turns = list(run_episodes([e for e in plan if e.task == "one_turn"], agent, camera=TINY))
    assert turns and all(not r["success"] and r["turns_completed"] == 0 for r in turns)
    assert {r["end_command"] for r in turns} <= {"left", "right"}  # each ended at its turn, off the route
    with pytest.raises(GazeattnError, match="^means: unknown command"):
        BlindAgent({"follow": (0, 0, 0), "reverse": (0, 0, 0)})
    with pytest.raises(GazeattnError, match="^means: expected a"):
        BlindAgent.from_table(table[:4])


def test_scores_are_the_leaderboards_and_corl2017s():
    assert infraction_penalty({"collision_vehicle": 1, "red_light": 2}) == pytest.approx(0.6 * 0.7**2)
    assert infraction_penalty({"opposite_lane": 3}) == 1.0
    inf = dict.fromkeys(INFRACTIONS, 0)
    a = {"task": "t", "condition": "c", "success": True, "route_completion": 100.0, "distance": 300.0,
         "infractions": {**inf, "collision_pedestrian": 1}}
    b = {"task": "t", "condition": "c", "success": False, "route_completion": 40.0, "distance": 200.0,
         "infractions": {**inf, "collision_pedestrian": 1, "sidewalk": 2}}
    assert driving_score(a) == pytest.approx(0.5) and driving_score(b) == pytest.approx(0.2)
    row = summarise([a, b])[("t", "c")]
    assert row["success_rate"] == 50.0 and row["route_completion"] == 70.0
    assert row["driving_score"] == pytest.approx(0.35) and row["km"] == pytest.approx(0.5)
    assert row["km_per_collision_pedestrian"] == pytest.approx(0.25) and row["km_per_sidewalk"] == pytest.approx(0.25)
    assert row["km_per_red_light"] == float("inf")
