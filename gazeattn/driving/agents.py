"""Agents in the loop: each maps (observation, info) to CARLA's controls (steer, throttle, brake).

ExpertAgent: the world's autopilot (info['expert']), the upper bound. BlindAgent: per-command mean
controls, blind to the image and to speed, the lower bound (the means are Table II's blind_mean numbers:
`gazeattn.data.command_means.command_means`, computed once there).

Batched driving (`gazeattn.driving.runner.run_batched`) drives several episodes at once, one per slot: `reset(slot)`
as an episode starts in a slot, `act_batch` on the observations of the slots under way, one row each, each row
what `act` gives for that episode alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from gazeattn.errors import GazeattnError
from gazeattn.vocab import COMMAND_INDEX, COMMANDS

__all__ = ["Agent", "ExpertAgent", "BlindAgent"]


class Agent(Protocol):
    """What the runner drives with: a name, `reset` at each episode's start and `act` (one episode) or `act_batch`
    (obs {key: (B, ...)}, one info per row, the rows' slots) at every step; `looks = False` on an agent that
    ignores the frames (the camera then renders nothing for it: gazeattn.driving.runner.looks)."""

    name: str

    def reset(self, slot: int = 0) -> None: ...

    def act(self, obs: dict, info: dict) -> np.ndarray: ...

    def act_batch(self, obs: dict[str, np.ndarray], infos: Sequence[dict], slots: Sequence[int]) -> np.ndarray: ...


class ExpertAgent:
    """The expert's own controls for the current state (info['expert'])."""

    name = "expert"
    looks = False  # its controls come from the world's state: the camera need not render for it

    def reset(self, slot: int = 0) -> None:
        """Nothing to reset."""

    def act(self, obs: dict, info: dict) -> np.ndarray:
        """(3,) float32 steer, throttle, brake."""
        return np.asarray(info["expert"], dtype=np.float32)

    def act_batch(self, obs: dict[str, np.ndarray], infos: Sequence[dict], slots: Sequence[int]) -> np.ndarray:
        """(B, 3) float32 each row's expert controls."""
        return np.stack([self.act({}, info) for info in infos])


class BlindAgent:
    """The mean (steer, throttle, brake) of each command, whatever the image and speed.

    means: {command name: (steer, throttle, brake)}; commands left out drive as 'follow'.
    """

    name = "blind"
    looks = False  # the same controls whatever the frame: the camera need not render for it

    def __init__(self, means: dict[str, tuple[float, float, float]]):
        for name, ctl in means.items():
            if name not in COMMAND_INDEX:
                raise GazeattnError(f"means: unknown command {name!r}; choose from {', '.join(COMMANDS)}")
            if len(ctl) != 3:
                raise GazeattnError(f"means.{name}: expected (steer, throttle, brake), got {ctl}")
        if "follow" not in means:
            raise GazeattnError("means: give at least the 'follow' controls")
        self.table = np.array([means.get(c, means["follow"]) for c in COMMANDS], dtype=np.float32)  # (5, 3)

    @classmethod
    def from_table(cls, table: np.ndarray) -> BlindAgent:
        """The agent of a (5, >= 3) table of mean (steer, throttle, brake, ...) rows in COMMANDS order, such as
        `gazeattn.data.command_means.command_means(index)` of the training split."""
        table = np.asarray(table, dtype=np.float64)
        if table.ndim != 2 or table.shape[0] != len(COMMANDS) or table.shape[1] < 3:
            raise GazeattnError(f"means: expected a ({len(COMMANDS)}, >= 3) table in COMMANDS order, got {table.shape}")
        return cls({c: tuple(row[:3].tolist()) for c, row in zip(COMMANDS, table, strict=True)})

    def reset(self, slot: int = 0) -> None:
        """Nothing to reset."""

    def act(self, obs: dict, info: dict) -> np.ndarray:
        """(3,) float32 the current command's mean controls."""
        return self.table[int(obs["command"])].copy()

    def act_batch(self, obs: dict[str, np.ndarray], infos: Sequence[dict], slots: Sequence[int]) -> np.ndarray:
        """(B, 3) float32 each row's command's mean controls."""
        return self.table[np.asarray(obs["command"], dtype=np.int64).reshape(-1)]
