"""Batched driving: gazeattn/Drive-v0's vector env, and N episodes side by side giving each its lines alone.

Identity, bit for bit: the vector env's slots are their DriveEnvs alone; the nets give each row of a batch what
a batch of one gives (`gazeattn.models.batch_invariant`); run_batched's results are run_episode's, episode by episode,
with episodes ending at different steps and slots taking the next episode.
"""

from __future__ import annotations

import re

import gymnasium
import numpy as np
import pytest
import torch
from drive_helpers import CAMERA, agent_run, gaze_run, write_cache

import gazeattn.synthetic  # noqa: F401  (registers gazeattn/Drive-v0 and its vector entry point)
from gazeattn.data.sidecars import write_mean_map
from gazeattn.driving.attention import OnlineAttention
from gazeattn.driving.checkpoint_agent import CheckpointAgent
from gazeattn.driving.runner import make_env, make_vector_env, run_batched, run_episode, slot_info
from gazeattn.driving.suite import EpisodeSpec
from gazeattn.driving.video import EpisodeVideo
from gazeattn.errors import GazeattnError
from gazeattn.synthetic.env import DriveEnv
from gazeattn.synthetic.vector_env import DriveVectorEnv

SMALL = {"camera": CAMERA, "task": "straight", "town": "Town02"}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One torch thread, as `gazeattn drive` runs (faster for these tiny nets on a loaded 2-core machine)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("batch_runs")
    root = tmp / "cil"
    g = np.zeros((88, 200), np.float32)
    g[30:60, 50:150] = 1.0
    write_mean_map(root / "attention", g / g.sum())
    gaze = gaze_run(tmp / "gaze", write_cache(tmp / "cache"))
    return {"gaze": gaze, **{k: agent_run(tmp / k, k, root, dual=k.startswith("dual"))
                             for k in ("raw", "hard", "soft", "baseline", "dual", "dual_raw")}}


def test_make_vec_gives_the_vector_env_whose_slots_are_their_envs_alone():
    venv = gymnasium.make_vec("gazeattn/Drive-v0", num_envs=3, **SMALL)
    assert isinstance(venv, DriveVectorEnv) and venv.spec.id == "gazeattn/Drive-v0"
    assert venv.observation_space["rgb"].shape == (3, 88, 200, 3) and venv.action_space.shape == (3, 3)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.DISABLED
    options = {"pair": [0, 2, 1], "weather": ["ClearNoon", "WetNoon", "ClearNoon"], "town": "Town02"}
    obs, infos = venv.reset(seed=[5, 6, 7], options=options)
    alone = [DriveEnv(**{**SMALL, "weather": w}) for w in options["weather"]]
    last = [env.reset(seed=s, options={"pair": p}) for env, s, p in zip(alone, [5, 6, 7], options["pair"], strict=True)]
    for _ in range(4):
        for i, (o, info) in enumerate(last):
            for key in o:
                np.testing.assert_array_equal(obs[key][i], o[key])
            assert slot_info(infos, i) == info
        actions = np.stack([np.asarray(info["expert"], np.float32) for _, info in last])
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        steps = [env.step(a) for env, a in zip(alone, actions, strict=True)]
        assert rewards.tolist() == [r for _, r, _, _, _ in steps] and not terminated.any() and not truncated.any()
        last = [(o, info) for o, _, _, _, info in steps]
    assert isinstance(gymnasium.make_vec("gazeattn/Drive-v0", num_envs=2, vectorization_mode="sync", **SMALL),
                      gymnasium.vector.SyncVectorEnv)


def test_a_slot_reset_alone_and_an_ended_slot_left_as_it_is():
    venv = DriveVectorEnv(2, **SMALL)
    obs, _ = venv.reset(seed=3, options={"pair": 0})
    venv.stop([1])  # slot 1 ends here: it is not stepped again
    still = {k: v[1].copy() for k, v in obs.items()}
    obs, rewards, terminated, truncated, infos = venv.step(np.array([[0.0, 1.0, 0.0]] * 2, np.float32))
    assert venv.running.tolist() == [True, False] and infos["_t"].tolist() == [True, False]
    assert rewards[1] == 0 and not terminated[1] and not truncated[1]
    for k in still:
        np.testing.assert_array_equal(obs[k][1], still[k])
    obs, infos = venv.reset(seed=[None, 4], options={"reset_mask": np.array([False, True]), "pair": 1})
    assert venv.running.tolist() == [True, True] and infos["_pair"].tolist() == [False, True]
    assert infos["t"][1] == 0.0 and venv.envs[0].world.t > 0  # slot 0 drives on


@pytest.mark.parametrize("bad, message", [
    (lambda v: v.reset(options={"pair": [0, 1, 2]}), "pair: expected one value or 2"),
    (lambda v: v.reset(options={"reset_mask": np.array([1, 0])}), "reset_mask: expected a (2,) bool array"),
    (lambda v: v.step(np.zeros((3, 3))), "actions: expected (2, 3) controls"),
    (lambda v: DriveVectorEnv(0), "num_envs: must be >= 1"),
])  # fmt: skip
def test_bad_input_is_one_line_naming_the_field(bad, message):
    with pytest.raises(GazeattnError, match="^" + re.escape(message)):
        bad(DriveVectorEnv(2, **SMALL))


@pytest.mark.parametrize("input", ["raw", "hard", "soft", "baseline", "dual", "dual_raw"])
def test_each_row_of_a_batch_is_its_observation_alone(runs, input):
    """Four episodes (slots) of mixed commands, three steps: act_batch's rows are act's alone, bit for bit."""
    rng = np.random.default_rng(0)
    n, steps, slots = 4, 3, [3, 0, 2, 1]
    frames = [[{"rgb": rng.integers(0, 256, (88, 200, 3), dtype=np.uint8),
                "rgb_hires": rng.integers(0, 256, (CAMERA.hires_height, CAMERA.hires_width, 3), dtype=np.uint8),
                "speed": rng.uniform(0, 10, 1).astype(np.float32), "command": int(c)}
               for c in rng.permutation([0, 0, 1, 2, 4])[:n]] for _ in range(steps)]
    agent = CheckpointAgent.from_run(runs[input], OnlineAttention.from_run(runs["gaze"]))
    alone, maps = [], []
    for j in range(n):  # each episode driven alone, one after the other
        agent.reset()
        alone.append([agent.act(step[j], {}) for step in frames])
        maps.append(agent.last_attention.get(0))
    for s in slots:
        agent.reset(s)
    for t, step in enumerate(frames):
        got = agent.act_batch({k: np.stack([f[k] for f in step]) for k in step[0]}, [{}] * n, slots)
        for j in range(n):
            np.testing.assert_array_equal(got[j], alone[j][t])
    assert len({tuple(a) for a in got}) == n  # four different controls: the rows are the episodes' own
    for j, slot in enumerate(slots):
        if input in ("hard", "soft", "dual"):
            np.testing.assert_array_equal(agent.last_attention[slot], maps[j])


def test_batched_episodes_are_the_episodes_driven_alone(runs):
    """Four episodes, two slots, the hard agent with the gaze model in the loop: results and videos equal; a slot
    whose episode ends early takes the next one while the other drives on."""
    plan = [EpisodeSpec("straight", "new_town", "Town02", "ClearNoon", 0, 11, 0, 0),
            EpisodeSpec("one_turn", "new_town", "Town02", "WetNoon", 1, 12, 0, 0),
            EpisodeSpec("straight", "training", "Town01", "ClearNoon", 2, 13, 0, 0),
            EpisodeSpec("straight", "new_town", "Town02", "WetNoon", 4, 15, 0, 0)]
    agent = CheckpointAgent.from_run(runs["hard"], OnlineAttention.from_run(runs["gaze"]))
    for head in agent.model.control.heads:  # drifting right at speed: episode 1 leaves the route early
        head[-1].bias.data += torch.tensor([0.45, 1.0, -0.5, 0.0])
    cap, filmed = 30, (1, 2)
    alone, videos = [], {}
    for k, spec in enumerate(plan):
        videos[k] = EpisodeVideo(agent, 10.0) if k in filmed else None
        alone.append(run_episode(make_env(spec, camera=CAMERA), spec, agent, videos[k], max_steps=cap))
    assert [(r["end"], r["duration"]) for r in alone] == [("max_steps", 3.0), ("route_deviation", 2.5),
                                                          ("max_steps", 3.0), ("max_steps", 3.0)]
    recorded: dict[int, EpisodeVideo] = {}

    def observe(k, slot):
        if k in filmed:
            recorded[k] = EpisodeVideo(agent, 10.0, slot)
            return recorded[k]
        return None

    order = list(run_batched(make_vector_env(2, plan[0], camera=CAMERA), plan, agent, observe, max_steps=cap))
    assert [k for k, _ in order] == [1, 0, 2, 3]  # 1 ends first, 2 takes its slot, 3 the slot of 0
    assert [r for _, r in sorted(order, key=lambda kr: kr[0])] == alone
    for k in filmed:
        assert len(recorded[k].frames) == len(videos[k].frames) == round(10 * alone[k]["duration"])
        for a, b in zip(recorded[k].frames, videos[k].frames, strict=True):
            np.testing.assert_array_equal(a, b)
