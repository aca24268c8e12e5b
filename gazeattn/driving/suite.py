"""The CoRL2017 suite on the synthetic world: tasks x conditions, each cell `episodes` start/goal pairs.

Conditions: the training town (Town01) under training weathers, under new weathers, the new town (Town02)
under training weathers and under new weathers. Training weathers are CoRL2017's (ClearNoon, WetNoon,
HardRainNoon, ClearSunset: all among the data's), new weathers CARLA's test ones (WetCloudyNoon,
SoftRainSunset), which no training split may use. Episode k of a cell drives pair k of its task and town
under weather k mod len(weathers); its seed (lights, traffic, pedestrians) is a function of the suite
seed, the cell and k.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.episodes import rng_for
from gazeattn.synthetic.goals import POPULATION, TASKS
from gazeattn.synthetic.town import LAYOUTS
from gazeattn.synthetic.weather import TEST_WEATHERS, WEATHERS

__all__ = ["Condition", "Suite", "EpisodeSpec", "corl2017_conditions", "CORL2017_TRAIN_WEATHERS"]

CORL2017_TRAIN_WEATHERS = ("ClearNoon", "WetNoon", "HardRainNoon", "ClearSunset")  # CARLA weathers 1, 3, 6, 8


@dataclass
class Condition:
    """A condition of the suite: its town and the weathers its episodes cycle through."""

    name: str
    town: str
    weathers: list[str]


def corl2017_conditions() -> list[Condition]:
    """CoRL2017's four conditions: training / new town, each under training and new weathers."""
    train, test = list(CORL2017_TRAIN_WEATHERS), list(TEST_WEATHERS)
    return [Condition("training", "Town01", train), Condition("new_weather", "Town01", test),
            Condition("new_town", "Town02", train), Condition("new_town_weather", "Town02", test)]


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of the suite: what DriveEnv is made with and what it is reset with."""

    task: str
    condition: str
    town: str
    weather: str
    pair: int
    seed: int
    vehicles: int
    pedestrians: int

    @property
    def key(self) -> str:
        """A unique name within the suite: task/condition/pair."""
        return f"{self.task}/{self.condition}/{self.pair:03d}"


@dataclass
class Suite:
    """Tasks x conditions, `episodes` per cell. seed: the towns' and pairs' seed (the synth config's) and the
    root of the episode seeds. population: navigation_dynamic's (vehicles, pedestrians) per town."""

    tasks: list[str] = field(default_factory=lambda: list(TASKS))
    conditions: list[Condition] = field(default_factory=corl2017_conditions)
    episodes: int = 25
    seed: int = 0
    population: dict[str, tuple[int, int]] = field(default_factory=lambda: dict(POPULATION))
    end_on_collision: bool = False

    def check(self) -> None:
        """GazeattnError naming the field of the first bad value."""
        if self.episodes < 1:
            raise GazeattnError(f"episodes: must be >= 1 per task and condition, got {self.episodes}")
        if not self.tasks:
            raise GazeattnError("tasks: give at least one task")
        for t in self.tasks:
            if t not in TASKS:
                raise GazeattnError(f"tasks: unknown task {t!r}; choose from {', '.join(TASKS)}")
        if not self.conditions:
            raise GazeattnError("conditions: give at least one condition")
        names = [c.name for c in self.conditions]
        if len(set(names)) != len(names):
            raise GazeattnError(f"conditions: names must be unique, got {names}")
        for c in self.conditions:
            if c.town not in LAYOUTS:
                raise GazeattnError(f"conditions.{c.name}.town: unknown town {c.town!r}; choose from {', '.join(LAYOUTS)}")
            if not c.weathers:
                raise GazeattnError(f"conditions.{c.name}.weathers: give at least one weather")
            for w in c.weathers:
                if w not in WEATHERS:
                    raise GazeattnError(f"conditions.{c.name}.weathers: unknown weather {w!r}; "
                                        f"choose from {', '.join(WEATHERS)}")
        for town, (n_veh, n_ped) in self.population.items():
            if town not in LAYOUTS:
                raise GazeattnError(f"population: unknown town {town!r}; choose from {', '.join(LAYOUTS)}")
            if n_veh < 0 or n_ped < 0:
                raise GazeattnError(f"population.{town}: expected (vehicles, pedestrians) >= 0, got {(n_veh, n_ped)}")

    def plan(self) -> list[EpisodeSpec]:
        """Every episode of the suite, cell by cell (task-major, then condition, then pair)."""
        self.check()
        out = []
        for task in self.tasks:
            for c in self.conditions:
                n_veh, n_ped = self.population.get(c.town, POPULATION.get(c.town, (0, 0)))
                if not TASKS[task].dynamic:
                    n_veh, n_ped = 0, 0
                for k in range(self.episodes):
                    seed = int(rng_for(self.seed, f"drive/{task}/{c.name}/{k}").integers(2**31))
                    out.append(EpisodeSpec(task, c.name, c.town, c.weathers[k % len(c.weathers)], k, seed, n_veh,
                                           n_ped))
        return out
