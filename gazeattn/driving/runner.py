"""The episode runner: an agent drives suite episodes in DriveEnv; one JSON-serialisable dict per episode."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

import numpy as np

from gazeattn.driving.agents import Agent
from gazeattn.driving.suite import EpisodeSpec, Suite
from gazeattn.synthetic.config import CilSpec, Mount
from gazeattn.synthetic.env import DriveEnv
from gazeattn.synthetic.goals import curves

__all__ = ["make_env", "run_episode", "run_episodes", "run_suite"]


def make_env(spec: EpisodeSpec, town_seed: int = 0, camera: CilSpec | None = None,
             end_on_collision: bool = False, mount: Mount | None = None) -> DriveEnv:
    """The environment an episode is driven in (its town, weather, task and population; the camera and its mount)."""
    return DriveEnv(town=spec.town, weather=spec.weather, task=spec.task, town_seed=town_seed,
                    vehicles=spec.vehicles, pedestrians=spec.pedestrians, camera=camera, mount=mount,
                    end_on_collision=end_on_collision)


def run_episode(env: DriveEnv, spec: EpisodeSpec, agent: Agent,
                observe: Callable[[dict, dict, np.ndarray], None] | None = None, max_steps: int | None = None) -> dict:
    """Drive one episode to its end: the result (task, condition, start/goal, success, route completion %,
    distance m, duration s, turns completed, infractions by kind, end reason). observe(obs, info, action):
    called at every step with what the agent saw and did (e.g. an episode video). max_steps: end it after
    that many steps (end "max_steps", no success: for smoke runs of large models, not for results)."""
    obs, info = env.reset(seed=spec.seed, options={"pair": spec.pair})
    start, goal, route_length, timeout = info["start"], info["goal"], info["route_length"], info["timeout"]
    turns = curves(env.route(spec.pair))[:, 1]
    agent.reset()
    steps = 0
    while True:
        action = agent.act(obs, info)
        if observe is not None:
            observe(obs, info, action)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        if terminated or truncated:
            break
        if max_steps is not None and steps >= max_steps:
            info.update(env.end_info("max_steps"))
            break
    best_s = env.monitor.best_s
    return {
        "agent": agent.name, "task": spec.task, "condition": spec.condition, "town": spec.town,
        "weather": spec.weather, "pair": spec.pair, "seed": spec.seed,
        "start": [round(float(v), 3) for v in start], "goal": [round(float(v), 3) for v in goal],
        "route_length": round(float(route_length), 2), "timeout": round(float(timeout), 2),
        "success": bool(info["success"]), "end": info["end"],
        "route_completion": round(100.0 * float(info["progress"]), 2),
        "distance": round(float(info["distance"]), 2), "duration": round(float(info["duration"]), 2),
        "turns": len(turns), "turns_completed": int(np.sum(turns <= best_s)) if not info["success"] else len(turns),
        "infractions": {k: int(v) for k, v in info["totals"].items()},
    }  # fmt: skip


def run_episodes(specs: Iterable[EpisodeSpec], agent: Agent, town_seed: int = 0, camera: CilSpec | None = None,
                 end_on_collision: bool = False) -> Iterator[dict]:
    """Results of the episodes in order; one environment per (town, weather, task, population), reused."""
    envs: dict[tuple, DriveEnv] = {}
    for spec in specs:
        key = (spec.town, spec.weather, spec.task, spec.vehicles, spec.pedestrians)
        if key not in envs:
            envs[key] = make_env(spec, town_seed, camera, end_on_collision)
        yield run_episode(envs[key], spec, agent)


def run_suite(suite: Suite, agent: Agent, camera: CilSpec | None = None) -> Iterator[dict]:
    """Results of every episode of the suite (Suite.plan order)."""
    yield from run_episodes(suite.plan(), agent, suite.seed, camera, suite.end_on_collision)
