"""The episode runner: an agent drives suite episodes in DriveEnv, one at a time (`run_episode`) or N side by side
in a DriveVectorEnv (`run_batched`: the agent acts once per step on the N observations); one JSON-serialisable
dict per episode, the same for an episode whichever way it is driven."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from gazeattn.driving.agents import Agent
from gazeattn.driving.suite import EpisodeSpec, Suite
from gazeattn.synthetic.config import CilSpec, Mount
from gazeattn.synthetic.confound import Confound
from gazeattn.synthetic.env import DriveEnv
from gazeattn.synthetic.goals import curves
from gazeattn.synthetic.vector_env import ENV_OPTIONS, DriveVectorEnv
from gazeattn.vocab import COMMANDS

__all__ = ["looks", "make_env", "make_vector_env", "run_episode", "run_batched", "run_episodes", "run_suite", "slot_info"]

Observer = Callable[[dict, dict, np.ndarray], None]


def _env_options(spec: EpisodeSpec) -> dict[str, Any]:
    return {"town": spec.town, "weather": spec.weather, "task": spec.task, "vehicles": spec.vehicles,
            "pedestrians": spec.pedestrians}


def looks(agent: Agent) -> bool:
    """Whether an agent uses the camera's frames (the expert and the image-blind agent do not: `looks = False`)."""
    return getattr(agent, "looks", True)


def make_env(spec: EpisodeSpec, town_seed: int = 0, camera: CilSpec | None = None,
             end_on_collision: bool = False, mount: Mount | None = None, images: bool = True,
             confound: Confound | None = None) -> DriveEnv:
    """The environment an episode is driven in (its town, weather, task and population; the camera and its mount;
    images=False: nothing rendered, for an agent that does not look; confound: the world's cue patch)."""
    return DriveEnv(**_env_options(spec), town_seed=town_seed, camera=camera, mount=mount,
                    end_on_collision=end_on_collision, images=images, confound=confound)


def make_vector_env(num_envs: int, spec: EpisodeSpec, town_seed: int = 0, camera: CilSpec | None = None,
                    end_on_collision: bool = False, mount: Mount | None = None,
                    images: bool = True, confound: Confound | None = None) -> DriveVectorEnv:
    """`num_envs` slots of `make_env`'s environments, made first for `spec`'s town, weather, task and population."""
    return DriveVectorEnv(num_envs, **_env_options(spec), town_seed=town_seed, camera=camera, mount=mount,
                          end_on_collision=end_on_collision, images=images, confound=confound)


def _result(name: str, spec: EpisodeSpec, first: dict, last: dict, env: DriveEnv) -> dict:
    """An episode's line from its reset info (`first`), its last step's info and its environment."""
    turns = curves(env.route(spec.pair))[:, 1]
    best_s = env.monitor.best_s
    start, goal = first["start"], first["goal"]
    return {
        "agent": name, "task": spec.task, "condition": spec.condition, "town": spec.town,
        "weather": spec.weather, "pair": spec.pair, "seed": spec.seed,
        "start": [round(float(v), 3) for v in start], "goal": [round(float(v), 3) for v in goal],
        "route_length": round(float(first["route_length"]), 2), "timeout": round(float(first["timeout"]), 2),
        "success": bool(last["success"]), "end": str(last["end"]),
        # the command being followed when the episode ended (at a failure: where on the route it failed)
        "end_command": COMMANDS[int(last["command"])] if "command" in last else None,
        "route_completion": round(100.0 * float(last["progress"]), 2),
        "distance": round(float(last["distance"]), 2), "duration": round(float(last["duration"]), 2),
        "turns": len(turns), "turns_completed": int(np.sum(turns <= best_s)) if not last["success"] else len(turns),
        "infractions": {k: int(v) for k, v in last["totals"].items()},
    }  # fmt: skip


def run_episode(env: DriveEnv, spec: EpisodeSpec, agent: Agent, observe: Observer | None = None,
                max_steps: int | None = None) -> dict:
    """Drive one episode to its end: the result (task, condition, start/goal, success, route completion %,
    distance m, duration s, turns completed, infractions by kind, end reason). observe(obs, info, action):
    called at every step with what the agent saw and did (e.g. an episode video). max_steps: end it after
    that many steps (end "max_steps", no success: for smoke runs of large models, not for results)."""
    obs, info = env.reset(seed=spec.seed, options={"pair": spec.pair})
    first = info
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
    return _result(agent.name, spec, first, info, env)


def slot_info(infos: dict, i: int) -> dict:
    """Slot i's info in a vector env's infos (gymnasium's {key: (N,) values, "_key": (N,) mask}), as its env gave it."""
    return {k: slot_info(v, i) if isinstance(v, dict) else v[i]
            for k, v in infos.items() if not k.startswith("_") and infos[f"_{k}"][i]}


def run_batched(venv: DriveVectorEnv, specs: Sequence[EpisodeSpec], agent: Agent,
                observe: Callable[[int, int], Observer | None] | None = None,
                max_steps: int | None = None) -> Iterator[tuple[int, dict]]:
    """Drive `specs` in the slots of `venv`, each slot taking the next episode as its last ends; yields (k, the
    result of specs[k]) as each episode ends. Every step the agent acts once (`act_batch`) on the slots under
    way; each result is `run_episode`'s for that episode alone (tests/test_drive_batch.py). observe(k, slot): an
    observer of episode k in that slot, or None, asked as the episode starts. max_steps as in `run_episode`."""
    n = venv.num_envs
    todo = iter(enumerate(specs))
    episode: list[tuple[int, EpisodeSpec] | None] = [None] * n
    first: list[dict] = [{}] * n
    info: list[dict] = [{}] * n
    observers: list[Observer | None] = [None] * n
    steps = [0] * n

    def start(slots: list[int]):
        """The next episodes in these free slots (as many as are left): venv.reset of those slots."""
        mask = np.zeros(n, dtype=np.bool_)
        seeds: list[int | None] = [None] * n
        options: dict[str, list] = {k: [None] * n for k in ("pair", *ENV_OPTIONS)}
        for i in slots:
            nxt = next(todo, None)
            if nxt is None:
                break
            episode[i], mask[i], seeds[i], steps[i] = nxt, True, nxt[1].seed, 0
            for k, v in {"pair": nxt[1].pair, **_env_options(nxt[1])}.items():
                options[k][i] = v
        if not mask.any():
            return None
        obs, infos = venv.reset(seed=seeds, options={"reset_mask": mask, **options})
        for i in np.flatnonzero(mask):
            first[i] = info[i] = slot_info(infos, i)
            agent.reset(int(i))
            observers[i] = observe(episode[i][0], int(i)) if observe is not None else None
        return obs

    obs = start(list(range(n)))
    while obs is not None:
        active = [i for i in range(n) if episode[i] is not None]
        if not active:
            return
        rows = {k: v[active] for k, v in obs.items()}
        acts = agent.act_batch(rows, [info[i] for i in active], active)
        for j, i in enumerate(active):
            if observers[i] is not None:
                observers[i]({k: v[j] for k, v in rows.items()}, info[i], acts[j])
        actions = np.zeros((n, *acts.shape[1:]), dtype=acts.dtype)
        actions[active] = acts
        obs, _, terminated, truncated, infos = venv.step(actions)
        ended = []
        for i in active:
            info[i] = slot_info(infos, i)
            steps[i] += 1
            if not (terminated[i] or truncated[i]):
                if max_steps is None or steps[i] < max_steps:
                    continue
                info[i].update(venv.envs[i].end_info("max_steps"))
                venv.stop([i])
            k, spec = episode[i]
            episode[i], observers[i] = None, None
            ended.append(i)
            yield k, _result(agent.name, spec, first[i], info[i], venv.envs[i])
        if ended:
            obs = start(ended) or obs  # none left to start: the slots under way drive on


def run_episodes(specs: Iterable[EpisodeSpec], agent: Agent, town_seed: int = 0, camera: CilSpec | None = None,
                 end_on_collision: bool = False) -> Iterator[dict]:
    """Results of the episodes in order; one environment per (town, weather, task, population), reused."""
    envs: dict[tuple, DriveEnv] = {}
    for spec in specs:
        key = (spec.town, spec.weather, spec.task, spec.vehicles, spec.pedestrians)
        if key not in envs:
            envs[key] = make_env(spec, town_seed, camera, end_on_collision, images=looks(agent))
        yield run_episode(envs[key], spec, agent)


def run_suite(suite: Suite, agent: Agent, camera: CilSpec | None = None) -> Iterator[dict]:
    """Results of every episode of the suite (Suite.plan order)."""
    yield from run_episodes(suite.plan(), agent, suite.seed, camera, suite.end_on_collision)
