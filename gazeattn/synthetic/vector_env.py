"""`gazeattn/Drive-v0` as a gymnasium vector environment: N episodes stepped together (batched driving).

`gymnasium.make_vec("gazeattn/Drive-v0", num_envs=N, **kwargs)` gives a `DriveVectorEnv` (the id's vector entry
point; `vectorization_mode="sync"` gives gymnasium's SyncVectorEnv of N DriveEnvs instead). kwargs are
DriveEnv's. Each of the N slots drives its own DriveEnv; observations come batched as gymnasium batches a
Dict space ({rgb: (N, 88, 200, 3), rgb_hires, speed: (N, 1), command: (N,)}), infos as gymnasium's vector
infos ({key: (N,) values, "_key": (N,) mask of the slots that have it}), actions as (N, 3).

reset(seed, options): seed an int (slot i gets seed + i, gymnasium's rule) or one seed per slot; options
{"reset_mask": (N,) bool} resets only those slots (all without one). Any other option is DriveEnv's ("pair") or
names the slot's environment ("town", "weather", "task", "vehicles", "pedestrians"), either one value for every
slot or a list of N, one per slot: a slot's episode then runs in an environment of that configuration (made
the first time, then kept), so the slots of one batch may drive different towns, weathers and tasks, as a
suite's episodes do. A slot's episode is the one DriveEnv gives for the same seed and options.

No autoreset (`AutoresetMode.DISABLED`): an episode that ends stays ended until its slot is reset. step()
leaves the slots with no episode under way (ended, or never reset) as they are: their last observation,
reward 0, not terminated, not truncated, no info. `running` says which slots have an episode under way;
`stop(slots)` ends episodes early (a step limit).
"""

from __future__ import annotations

from collections import OrderedDict
from copy import deepcopy
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.env import DriveEnv

__all__ = ["DriveVectorEnv", "ENV_OPTIONS"]

ENV_OPTIONS = ("town", "weather", "task", "vehicles", "pedestrians")  # reset options that pick a slot's environment
IDLE_ENVS = 6  # environments of other configurations kept for later episodes (a suite cell's weathers fit)


class DriveVectorEnv(VectorEnv):
    """`num_envs` DriveEnvs of `kwargs` (DriveEnv's), stepped together (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.DISABLED}

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        if num_envs < 1:
            raise GazeattnError(f"num_envs: must be >= 1, got {num_envs}")
        self.num_envs, self.kwargs = int(num_envs), dict(kwargs)
        first = DriveEnv(**self.kwargs)
        self.envs: list[DriveEnv] = [first] + [DriveEnv(**self.kwargs) for _ in range(self.num_envs - 1)]
        self._config = [self._key({})] * self.num_envs
        self._idle: OrderedDict[tuple, list[DriveEnv]] = OrderedDict()
        self.metadata = {**self.metadata, "render_fps": first.metadata["render_fps"]}
        self.render_mode = first.render_mode
        self.single_observation_space, self.single_action_space = first.observation_space, first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs: list[dict | None] = [None] * self.num_envs
        self._observations = create_empty_array(self.single_observation_space, n=self.num_envs, fn=np.zeros)
        self.running = np.zeros(self.num_envs, dtype=np.bool_)

    def _key(self, env_options: dict) -> tuple:
        return tuple(env_options.get(k, self.kwargs.get(k)) for k in ENV_OPTIONS)

    def _slot_env(self, i: int, env_options: dict) -> DriveEnv:
        """Slot i's environment for these options: its own if it has that configuration, else a kept or new one."""
        key = self._key(env_options)
        if key != self._config[i]:
            self._idle.setdefault(self._config[i], []).append(self.envs[i])
            self._idle.move_to_end(self._config[i])
            kept = self._idle.get(key)
            self.envs[i] = kept.pop() if kept else DriveEnv(**{**self.kwargs, **env_options})
            if kept is not None and not kept:
                del self._idle[key]
            self._config[i] = key
            while sum(len(v) for v in self._idle.values()) > IDLE_ENVS:
                oldest = next(iter(self._idle))
                self._idle[oldest].pop(0)
                if not self._idle[oldest]:
                    del self._idle[oldest]
        return self.envs[i]

    def _per_slot(self, name: str, value: Any) -> list:
        """An option's value for each slot: a list / tuple / array of num_envs values, or one value for all."""
        if isinstance(value, (list, tuple, np.ndarray)):
            if len(value) != self.num_envs:
                raise GazeattnError(f"{name}: expected one value or {self.num_envs} (one per slot), got {len(value)}")
            return list(value)
        return [value] * self.num_envs

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Start episodes in the slots of options["reset_mask"] (all without one): (observations, infos)."""
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(self.num_envs, dtype=np.bool_) if mask is None else np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise GazeattnError(f"reset_mask: expected a ({self.num_envs},) bool array, got {mask.dtype} {mask.shape}")
        if isinstance(seed, int):
            super().reset(seed=seed)
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = self._per_slot("seed", seed)
        per_slot = {k: self._per_slot(k, v) for k, v in options.items()}
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            slot = {k: v[i] for k, v in per_slot.items()}
            env = self._slot_env(i, {k: slot.pop(k) for k in ENV_OPTIONS if k in slot})
            self._obs[i], info = env.reset(seed=seeds[i], options=slot)
            self.running[i] = True
            infos = self._add_info(infos, info, i)
        return self._batched(), infos

    def step(self, actions):
        """Apply (N, 3) controls to the slots under way: (observations, rewards, terminations, truncations, infos)."""
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 3):
            raise GazeattnError(f"actions: expected ({self.num_envs}, 3) controls, got {actions.shape}")
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminated = np.zeros(self.num_envs, dtype=np.bool_)
        truncated = np.zeros(self.num_envs, dtype=np.bool_)
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(self.running):
            self._obs[i], rewards[i], terminated[i], truncated[i], info = self.envs[i].step(actions[i])
            infos = self._add_info(infos, info, i)
        self.running &= ~(terminated | truncated)
        return self._batched(), rewards, terminated, truncated, infos

    def stop(self, slots) -> None:
        """End the episodes of these slots here (e.g. at a step limit): they are not stepped again until reset."""
        self.running[list(slots)] = False

    def _batched(self):
        """The slots' last observations, batched (a slot never reset: zeros)."""
        obs = [o if o is not None else self._observations_row(i) for i, o in enumerate(self._obs)]
        self._observations = concatenate(self.single_observation_space, obs, self._observations)
        return deepcopy(self._observations)

    def _observations_row(self, i: int) -> dict:
        return {k: v[i] for k, v in self._observations.items()}

    def render(self) -> tuple:
        """Each slot's last rgb_hires frame (render_mode 'rgb_array'; None for the others)."""
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        """Close the slots' and the kept environments."""
        for env in self.envs + [e for kept in self._idle.values() for e in kept]:
            env.close()
