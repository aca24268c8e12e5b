"""A CARLA leaderboard agent of a trained gazeattn run, with the gaze model in the loop (docs/carla.md).

    python leaderboard/leaderboard_evaluator.py --agent gazeattn/carla/agent.py --agent-config agent.yaml ...

The leaderboard imports this file by its path, as a top-level module: everything here is imported absolutely
from the installed gazeattn. Both constructors work: leaderboard 1.0's `GazeAgent(path_to_conf_file)` (the base
class calls `setup` itself) and 2.x's `GazeAgent(host, port, debug=False)` followed by `setup(path)`. What it
does at each tick is `gazeattn.carla.driver.GazeDriver`'s; this class only turns its controls into a
`carla.VehicleControl`. Without `carla` or the leaderboard the module still imports; constructing the agent
raises one line saying what to install.
"""

from __future__ import annotations

from gazeattn.carla.driver import GazeDriver

try:
    import carla
except ImportError:
    carla = None
try:
    from leaderboard.autoagents.autonomous_agent import AutonomousAgent, Track
except ImportError:  # also where carla is missing: the leaderboard imports it
    AutonomousAgent, Track = object, None

__all__ = ["GazeAgent", "get_entry_point", "missing"]


def get_entry_point() -> str:
    """The agent class's name, as the leaderboard asks for it."""
    return "GazeAgent"


def missing() -> str | None:
    """One line saying what is not installed for the agent to run in CARLA, or None."""
    if carla is None:
        return "gazeattn.carla: the CARLA client is not installed: pip install -e .[carla] (Python 3.10-3.12)"
    if Track is None:
        return ("gazeattn.carla: the CARLA leaderboard is not importable: put checkouts of carla-simulator/leaderboard "
                "and scenario_runner on PYTHONPATH (docs/carla.md)")
    return None


class GazeAgent(AutonomousAgent):
    """The leaderboard's AutonomousAgent of an agent configuration file (`gazeattn.carla.driver`)."""

    def __init__(self, *args, **kwargs) -> None:
        problem = missing()
        if problem is not None:
            raise ImportError(problem)
        self.driver: GazeDriver | None = None
        super().__init__(*args, **kwargs)  # leaderboard 1.0 calls setup from here, 2.x after

    def setup(self, path_to_conf_file: str) -> None:
        """Load the run (and its gaze run) named by the configuration file; the SENSORS track."""
        self.track = Track.SENSORS
        self.driver = GazeDriver.from_conf(path_to_conf_file)

    def sensors(self) -> list[dict]:
        """The cameras of the run's training data, a GNSS and the speedometer."""
        return self.driver.sensors()

    def run_step(self, input_data: dict, timestamp: float):
        """The controls of one tick as a carla.VehicleControl."""
        steer, throttle, brake = (float(v) for v in self.driver.step(input_data, timestamp, self._global_plan))
        return carla.VehicleControl(throttle=throttle, steer=steer, brake=brake)

    def destroy(self) -> None:
        """Let the nets go."""
        self.driver = None
