"""What the CARLA agent does at each leaderboard tick, without CARLA: sensor readings in, (steer, throttle, brake) out.

The leaderboard ticks at 20 Hz; the agents (and the gaze model's clips, with their optical flow) were trained on
frames 1/fps apart (10 Hz: the CoRL2017 data and the synthetic world). So the net steps at the training rate,
on the frame of every tick that is 1/fps of game time after the last one it stepped on (every other tick at
20 Hz), and the ticks in between repeat its last controls: the gaze clip sees consecutive frames 0.1 s apart,
as in training. Each step is `CheckpointAgent.act` on the observation the synthetic world gives it (`rgb`,
`rgb_hires`, speed m/s, command index), so the input path (speed / the run's speed_factor, masks, the gaze
model online) is the one the synthetic suite drives with.

Configuration (YAML; relative paths are relative to the file's folder):
    agent: lightning_logs/demo/agents/hard/seed1   # an AgentTask run folder (required)
    gaze: lightning_logs/demo/gaze/intention       # its gaze run: required for hard, soft and dual agents
    gaze_cache: data/demo/gaze_cache               # optional: the gaze cache of the gaze run's flow settings
    camera: synthetic                              # corl2017 or synthetic (default: from the run's data)
    synth: configs/demo/synth.yaml                 # the synthetic rig's sizes, fov, fps and mount
    crop: [115, 510]                               # corl2017: the rows kept before the resize to 200x88
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from gazeattn.carla.preprocess import CORL2017_CROP, RIGS, Rig, corl2017_rig, synthetic_rig
from gazeattn.carla.road_option import RouteCommands
from gazeattn.data.cil_hdf5 import open_h5, split_files
from gazeattn.data.driving_batch import ATTENTION_INPUTS
from gazeattn.driving.attention import OnlineAttention
from gazeattn.driving.checkpoint_agent import CheckpointAgent, loop_input
from gazeattn.driving.drive import read_synth
from gazeattn.driving.loading import RunConfig
from gazeattn.errors import DataError, GazeattnError

__all__ = ["GazeDriver", "FIELDS", "GPS", "SPEED", "read_conf", "training_camera"]

FIELDS = ("agent", "gaze", "gaze_cache", "camera", "synth", "crop")
GPS, SPEED = "gps", "speed"  # sensor ids of the GNSS and the speedometer
TOLERANCE = 1e-3  # s: a tick this close to the next step's time steps (game time is summed in float steps)


def read_conf(path: str | Path) -> dict:
    """The agent's configuration file, its paths made absolute; DataError naming the file and the field."""
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "agent configuration not found")
    try:
        conf = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        raise DataError(path, f"not readable YAML ({str(err).splitlines()[0]})") from None
    if not isinstance(conf, dict):
        raise DataError(path, f"expected a mapping of {', '.join(FIELDS)}")
    unknown = sorted(set(conf) - set(FIELDS))
    if unknown:
        raise DataError(path, f"{unknown[0]}: unknown field; expected {', '.join(FIELDS)}")
    if not conf.get("agent"):
        raise DataError(path, "agent: missing (the AgentTask run folder to drive)")
    for key in ("agent", "gaze", "gaze_cache", "synth"):
        if conf.get(key) is not None:
            conf[key] = path.parent / Path(str(conf[key])).expanduser()
    if conf.get("camera") is not None and conf["camera"] not in RIGS:
        raise DataError(path, f"camera: expected one of {', '.join(RIGS)}, got {conf['camera']!r}")
    crop = conf.get("crop", CORL2017_CROP)
    if not (isinstance(crop, list | tuple) and len(crop) == 2 and all(isinstance(c, int) for c in crop)
            and 0 <= crop[0] < crop[1] <= 600):
        raise DataError(path, f"crop: expected [top, bottom] rows of the 600-row frame, got {crop!r}")
    conf["crop"] = tuple(crop)
    return conf


def training_camera(cfg: RunConfig) -> tuple[str, tuple[int, int] | None, Path] | None:
    """(rig name, rgb_hires (H, W) or None, the file read) of a run's training data: synthetic where its first
    training file holds `rgb_hires` (the released CoRL2017 files have none); None where the data is not here."""
    root = cfg.resolve(cfg.data_args.get("root"))
    folder = root / str(cfg.data_args.get("train_split", "SeqTrain")) if root is not None else None
    if folder is None or not folder.is_dir():
        return None
    first = split_files(folder)[0]
    with open_h5(first) as f:
        hires = f.get("rgb_hires")
        shape = tuple(int(n) for n in hires.shape[1:3]) if hires is not None else None
    return ("synthetic" if shape else "corl2017"), shape, first


def make_rig(conf: dict, cfg: RunConfig, where: Path) -> Rig:
    """The rig of the run's training data: the configured camera, checked against the data where it is here."""
    seen = training_camera(cfg)
    name = conf.get("camera") or (seen[0] if seen else None)
    if name is None:
        raise DataError(where, f"camera: not given, and the run's training data ({cfg.data_args.get('root')}) is "
                               f"not here to tell; give camera: corl2017 or synthetic")
    if name == "corl2017":
        return corl2017_rig(conf["crop"])
    world = read_synth(conf.get("synth"))
    rig = synthetic_rig(world.camera, world.mount)
    hires = rig.cameras[1]
    if seen and seen[1] and seen[1] != (hires.height, hires.width):
        raise DataError(where, f"synth: the rig's rgb_hires is {hires.width}x{hires.height}, the training data's "
                               f"{seen[1][1]}x{seen[1][0]} ({seen[2]}); give the synth config the data was made with")
    return rig


class GazeDriver:
    """A trained agent (with its gaze model) stepping at its training rate on leaderboard sensor readings."""

    def __init__(self, agent: CheckpointAgent, rig: Rig) -> None:
        self.agent, self.rig, self.period = agent, rig, 1.0 / float(rig.fps)
        self.reset()

    @classmethod
    def from_conf(cls, path: str | Path) -> GazeDriver:
        """The driver of an agent configuration file (see the module docstring)."""
        path = Path(path)
        conf = read_conf(path)
        cfg = RunConfig(conf["agent"])
        input = loop_input(cfg)  # raw for a net whose gaze is train-only: no gaze model in the loop
        gaze = None
        if input in ATTENTION_INPUTS:
            if conf.get("gaze") is None:
                raise DataError(path, f"gaze: the {input!r} agent {conf['agent']} needs its gaze run")
            gaze = OnlineAttention.from_run(conf["gaze"], conf.get("gaze_cache"))
        return cls(CheckpointAgent.from_run(conf["agent"], gaze), make_rig(conf, cfg, path))

    def sensors(self) -> list[dict]:
        """The leaderboard sensors: the rig's cameras, a GNSS at the vehicle's centre, the speedometer."""
        return [*(c.spec() for c in self.rig.cameras),
                {"type": "sensor.other.gnss", "id": GPS, "x": 0.0, "y": 0.0, "z": 0.0, "roll": 0.0, "pitch": 0.0,
                 "yaw": 0.0},
                {"type": "sensor.speedometer", "id": SPEED, "reading_frequency": 20}]

    def reset(self) -> None:
        """A new route: the gaze clip, the route's commands and the held controls start again."""
        self.agent.reset()
        self.route: RouteCommands | None = None
        self.control: np.ndarray | None = None
        self.stepped_at: float | None = None
        self.speed = 0.0

    def step(self, input_data: dict, timestamp: float, plan: list | None) -> np.ndarray:
        """(3,) float32 steer, throttle, brake for one tick: the net's on a step tick, else its last ones again.
        input_data: {sensor id: (frame, data)} as the leaderboard's sensor interface delivers it; plan: the
        agent's `_global_plan`."""
        t = float(timestamp)
        if self.stepped_at is not None and t < self.stepped_at:
            self.reset()  # game time ran back: another route
        if self.control is None or t >= self.stepped_at + self.period - TOLERANCE:
            self.control = self.agent.act(self.observation(input_data, plan), {})
            self.stepped_at = t
        return self.control.copy()

    def observation(self, input_data: dict, plan: list | None) -> dict:
        """The synthetic world's observation of one tick's readings: rgb, rgb_hires, speed (1,) m/s, command."""
        obs = self.rig.frames({c.id: reading(input_data, c.id) for c in self.rig.cameras})
        speed = reading(input_data, SPEED)
        if not isinstance(speed, dict) or "speed" not in speed:
            raise GazeattnError(f"input_data[{SPEED!r}]: expected the speedometer's {{'speed': m/s}}, got {speed!r}")
        if speed["speed"] is not None:  # None: the leaderboard's reader missed the vehicle this tick
            self.speed = float(speed["speed"])
        gps = np.asarray(reading(input_data, GPS), dtype=np.float64)
        if gps.shape != (3,):
            raise GazeattnError(f"input_data[{GPS!r}]: expected the GNSS's [lat, lon, alt], got shape {gps.shape}")
        if self.route is None:
            self.route = RouteCommands(plan or [])
        return {**obs, "speed": np.array([self.speed], dtype=np.float32),
                "command": self.route.command(gps[0], gps[1])}


def reading(input_data: dict, sensor: str) -> object:
    """The data of one sensor's (frame, data) reading; GazeattnError naming the sensor when missing."""
    try:
        _, data = input_data[sensor]
    except (KeyError, TypeError, ValueError):
        raise GazeattnError(f"input_data[{sensor!r}]: missing; expected the leaderboard's (frame, data)") from None
    return data
