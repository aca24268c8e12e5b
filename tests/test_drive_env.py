"""gazeattn/Drive-v0: gymnasium API, the writer's camera and expert, same seed same episode, bad input."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gazeattn.synthetic  # noqa: F401  (registers gazeattn/Drive-v0)
from gazeattn.errors import GazeattnError
from gazeattn.synthetic.collisions import EGO_HALF, static_footprints
from gazeattn.synthetic.config import CilSpec, Mount
from gazeattn.synthetic.episodes import CilCamera, town
from gazeattn.synthetic.expert import Controls
from gazeattn.synthetic.town import KINDS
from gazeattn.synthetic.weather import get_weather
from gazeattn.synthetic.world import World
from gazeattn.vocab import COMMANDS


def make(**kw):
    return gymnasium.make("gazeattn/Drive-v0", **{"town": "Town02", "task": "straight", **kw})


def test_spaces_are_the_corl2017_camera_and_carla_controls():
    env = make()
    obs_space, act = env.observation_space, env.action_space
    assert obs_space["rgb"].shape == (88, 200, 3) and obs_space["rgb"].dtype == np.uint8
    assert obs_space["rgb_hires"].shape == (112, 256, 3)
    assert obs_space["command"].n == len(COMMANDS)
    np.testing.assert_array_equal(act.low, [-1, 0, 0])
    np.testing.assert_array_equal(act.high, [1, 1, 1])
    obs, info = env.reset(seed=0)
    assert obs_space.contains(obs)
    assert set(info) >= {"expert", "progress", "distance_to_goal", "infractions", "start", "goal", "timeout"}
    assert info["progress"] == 0.0 and sum(info["infractions"].values()) == 0


def test_make_imports_the_package_itself_with_a_module_prefix():
    # gymnasium 1.x has no entry-point plugins any more; "module:id" imports the registering module
    env = gymnasium.make("gazeattn.synthetic:gazeattn/Drive-v0", town="Town02", task="straight")
    assert env.spec.id == "gazeattn/Drive-v0"


def test_check_env_passes():
    check_env(make(task="navigation_dynamic", vehicles=2, pedestrians=3).unwrapped)


def test_observations_are_the_cil_writers_render():
    env = make(weather="ClearNoon").unwrapped
    obs, info = env.reset(seed=4)
    frame = env.world.observe(env.dt)
    cam = CilCamera(town("Town02", 0), CilSpec(), Mount(), get_weather("ClearNoon"))
    rgb, hires = cam.render(env.world, frame, np.random.default_rng(0))  # no rain: the generator is unused
    np.testing.assert_array_equal(obs["rgb"], rgb)
    np.testing.assert_array_equal(obs["rgb_hires"], hires)
    assert info["expert"] == (frame.clean.steer, frame.clean.throttle, frame.clean.brake)
    assert obs["speed"][0] == 0.0 and obs["command"] == frame.command


def test_same_seed_same_episode_and_another_seed_another():
    env = make(task="navigation_dynamic", vehicles=4, pedestrians=10, weather="SoftRainSunset")

    def episode(seed, steps=15):
        obs, info = env.reset(seed=seed, options={"pair": 1})
        out = [(obs, info)]
        for _ in range(steps):
            obs, r, term, trunc, info = env.step(np.asarray(info["expert"], np.float32))
            out.append((obs, info))
        return out

    a, b, c = episode(7), episode(7), episode(8)
    for (oa, ia), (ob, ib) in zip(a, b, strict=True):
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
        assert ia == ib
    assert a[0][1]["start"] == c[0][1]["start"]  # the same pair ...
    assert not np.array_equal(a[-1][0]["rgb"], c[-1][0]["rgb"])  # ... among other traffic and rain


def test_agent_controls_are_held_for_the_whole_step():
    tw = town("Town02", 0)
    world = World(tw, np.random.default_rng(0), 100.0, 0, 0)
    world.observe(0.1)
    world.advance(0.1, Controls(0.0, 1.0, 0.0))
    # two 0.05 s physics steps at full throttle from rest: a = 4 (then 4 - 0.04 v - 0.1)
    v1 = 4.0 * 0.05
    assert world.ego.v == pytest.approx(v1 + (4.0 - 0.04 * v1 - 0.1) * 0.05)


def test_without_images_the_world_is_the_same_and_the_frames_black():
    """images=False (an agent that does not look): the same steps, infos and speeds; black frames."""
    runs = []
    for images in (True, False):
        env = make(task="navigation_dynamic", images=images)
        obs, info = env.reset(seed=3, options={"pair": 1})
        steps = [(obs["speed"].tolist(), obs["command"], info["expert"])]
        for _ in range(40):
            obs, reward, term, trunc, info = env.step(np.asarray(info["expert"], np.float32))
            steps.append((obs["speed"].tolist(), obs["command"], info["expert"], reward, info["infractions"]))
        runs.append((steps, obs))
    (seen, lit), (blind, dark) = runs
    assert seen == blind and lit["rgb"].max() > 0
    assert dark["rgb"].shape == lit["rgb"].shape and dark["rgb"].max() == dark["rgb_hires"].max() == 0
    check_env(make(images=False).unwrapped, skip_render_check=True)


def test_the_expert_reaches_the_goal_and_the_episode_ends_with_success():
    env = make(images=False)  # the expert does not look
    obs, info = env.reset(seed=1, options={"pair": 0})
    timeout, steps = info["timeout"], 0
    while True:
        obs, reward, term, trunc, info = env.step(np.asarray(info["expert"], np.float32))
        steps += 1
        if term or trunc:
            break
    assert term and not trunc and info["success"] and info["end"] == "goal"
    assert info["distance_to_goal"] <= 2.0 and info["progress"] == 1.0
    assert info["duration"] == pytest.approx(steps * 0.1) and info["duration"] < timeout
    assert info["distance"] == pytest.approx(env.unwrapped.route(0).length, abs=3.0)


def test_a_static_object_stops_the_car_where_it_was():
    env = make().unwrapped
    env.reset(seed=0)
    fp = static_footprints(env.tw)
    ego = env.world.ego
    along_x = np.abs(np.sin(fp.yaw)) < 1e-9
    k = int(np.flatnonzero((env.tw.obj_kind[fp.ids] == KINDS.index("building")) & along_x)[0])
    face = fp.centre[k] - [fp.half[k, 0] + EGO_HALF[0] + 0.2, 0.0]  # 0.2 m short of a building's west wall
    ego.pos, ego.yaw, ego.v = face.copy(), 0.0, 5.0
    obs, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0], np.float32))
    assert info["infractions"]["collision_other"] == 1
    assert obs["speed"][0] == 0.0
    np.testing.assert_array_equal(env.world.ego.pos, face)


@pytest.mark.parametrize("kw, field", [({"task": "parking"}, "task"), ({"town": "Town09"}, "town"),
                                       ({"weather": "Snow"}, "weather"), ({"pairs": 0}, "pairs")])
def test_bad_input_is_one_line_naming_the_field(kw, field):
    with pytest.raises(GazeattnError, match=rf"^{field}: ") as err:
        make(**kw)
    assert "\n" not in str(err.value)
