"""`gazeattn/Drive-v0`: the synthetic world as a gymnasium environment, seen by the CoRL2017 camera.

The same World, CilCamera (renderers), vehicle model and expert as `gazeattn synth`'s CIL writer. An episode
drives start/goal pair `options["pair"]` of a CoRL2017 task (default: drawn from the reset seed); the reset
seed also draws the lights, traffic and pedestrians, so one seed gives one episode. Actions are CARLA's
controls held for 1/fps s (0.1 s). Static objects stop the car: a step that would drive the ego into one
leaves it where it was, at rest (the collision is counted). In a confounded world (`confound`, docs/confound.md)
the frames carry the cue patch: under cue previous the action given to the last `step` (reset: no action),
under cue random a cue state drawn each frame from a generator of its own, seeded by the reset seed.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.config import CilSpec, Mount
from gazeattn.synthetic.confound import NEUTRAL, Confound, CueSource
from gazeattn.synthetic.episodes import CilCamera
from gazeattn.synthetic.episodes import town as cached_town
from gazeattn.synthetic.expert import Controls
from gazeattn.synthetic.goals import POPULATION, TASKS, check_names, draw_route
from gazeattn.synthetic.infractions import INFRACTIONS, Monitor, Step, timeout_s
from gazeattn.synthetic.route import Route
from gazeattn.synthetic.weather import get_weather
from gazeattn.synthetic.world import Frame, World
from gazeattn.vocab import COMMANDS

__all__ = ["DriveEnv", "ENV_ID", "MAX_SPEED"]

ENV_ID = "gazeattn/Drive-v0"
MAX_SPEED = 40.0  # m/s, the top of the speed observation's range
TERMINAL = ("goal", "collision", "route_deviation")  # the other ends (blocked, timeout) truncate


class DriveEnv(gym.Env):
    """Drive pair after pair of `task` in `town` under `weather` (see the module docstring).

    vehicles, pedestrians: other road users (None: CoRL2017's for the task and town). camera: the CIL spec
    whose rgb / rgb_hires sizes, fov and fps the camera has. town_seed: the town layout's seed (the synth
    config's `seed`: 0 for the data the agents learn from). end_on_collision: NoCrash's rule. images: False for
    an agent that does not look (the expert, the image-blind agent): the camera renders nothing (rendering is
    ~95% of an expert's episode) and the observation's frames are black, new arrays each step as gymnasium
    asks; the world is the same. confound: the cue patch on rgb and rgb_hires (None: none; the synth config's
    `confound` for the world its data came from). `cue`: the cue state the last observation shows.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, town: str = "Town01", weather: str = "ClearNoon", task: str = "navigation",
                 town_seed: int = 0, pairs: int = 25, vehicles: int | None = None, pedestrians: int | None = None,
                 camera: CilSpec | None = None, mount: Mount | None = None, end_on_collision: bool = False,
                 render_mode: str | None = None, images: bool = True, confound: Confound | None = None):
        check_names(town, weather, task)
        if pairs < 1:
            raise GazeattnError(f"pairs: must be >= 1, got {pairs}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise GazeattnError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.town_name, self.weather, self.task, self.town_seed, self.pairs = town, weather, task, town_seed, pairs
        n_veh, n_ped = POPULATION[town] if TASKS[task].dynamic else (0, 0)
        self.vehicles = n_veh if vehicles is None else vehicles
        self.pedestrians = n_ped if pedestrians is None else pedestrians
        if self.vehicles < 0 or self.pedestrians < 0:
            raise GazeattnError(f"vehicles, pedestrians: must be >= 0, got {self.vehicles}, {self.pedestrians}")
        self.cam = camera or CilSpec()
        self.dt = 1.0 / self.cam.fps
        self.end_on_collision = end_on_collision
        self.render_mode = render_mode
        self.images = images
        self.confound = confound or Confound()
        self.confound.check()
        self.cues = CueSource(self.confound)
        self.cue = NEUTRAL
        self.metadata = {**self.metadata, "render_fps": self.cam.fps}
        self.tw = cached_town(town, town_seed)
        self.camera = CilCamera(self.tw, self.cam, mount or Mount(), get_weather(weather))
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (self.cam.height, self.cam.width, 3), np.uint8),
            "rgb_hires": spaces.Box(0, 255, (self.cam.hires_height, self.cam.hires_width, 3), np.uint8),
            "speed": spaces.Box(0.0, MAX_SPEED, (1,), np.float32),
            "command": spaces.Discrete(len(COMMANDS)),
        })  # fmt: skip
        self.action_space = spaces.Box(np.array([-1.0, 0.0, 0.0], np.float32), np.array([1.0, 1.0, 1.0], np.float32))
        self._routes: dict[int, Route] = {}
        self.world: World | None = None
        self.monitor: Monitor | None = None
        self._obs: dict[str, Any] | None = None

    def route(self, pair: int) -> Route:
        """The route of start/goal pair `pair` of this task and town."""
        if pair not in self._routes:
            self._routes[pair] = draw_route(self.tw, self.task, pair, self.town_seed)
        return self._routes[pair]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: (observation, info); options {"pair": k} picks the start/goal pair."""
        super().reset(seed=seed)
        options = options or {}
        pair = int(options["pair"]) if "pair" in options else int(self.np_random.integers(self.pairs))
        route = self.route(pair)
        world_seed, rain_seed = (int(x) for x in self.np_random.integers(0, 2**63, size=2))
        self.timeout = timeout_s(route.length)
        self.world = World(self.tw, np.random.default_rng(world_seed), route.length, self.vehicles,
                           self.pedestrians, noise_rate=0.0, horizon_s=self.timeout + 10.0, route=route)
        self.rain = np.random.default_rng(rain_seed)
        # the random arm's cue: a stream of its own, one seed with the episode's (no draw taken from np_random)
        self.cues = CueSource(self.confound, np.random.default_rng([world_seed, rain_seed]))
        self.monitor = Monitor(self.world, self.timeout, self.end_on_collision)
        self.pair = pair
        frame = self.world.observe(self.dt)
        start = Step(dict.fromkeys(INFRACTIONS, 0), None, float(np.linalg.norm(frame.pos - route.points[-1])), 0.0)
        info = self._info(frame, start)
        info.update(pair=pair, start=(*route.points[0].tolist(), float(np.degrees(route.heading[0]))),
                    goal=tuple(route.points[-1].tolist()), route_length=route.length, timeout=self.timeout)
        return self._observe(frame), info

    def step(self, action):
        """Apply (steer, throttle, brake) for dt seconds: (observation, reward, terminated, truncated, info).

        reward: metres of new route progress (the env is for evaluation; agents here are not trained on it).
        """
        if self.world is None:
            raise RuntimeError("DriveEnv.step before reset")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(3), self.action_space.low, self.action_space.high)
        ego, best = self.world.ego, self.monitor.best_s
        before = (ego.pos.copy(), ego.yaw, ego.s)
        self.world.advance(self.dt, Controls(float(a[0]), float(a[1]), float(a[2])))
        self.cues.act(float(a[0]), float(a[2]))
        frame = self.world.observe(self.dt)
        step = self.monitor.update(frame)
        if self.monitor.contacts.blocking:  # a static object stops the car where it was
            ego.pos, ego.yaw, ego.s = before
            ego.v, ego.acc = 0.0, np.zeros(2)
            self.monitor.moved_to(ego.pos)
            frame = self.world.observe(self.dt)
        info = self._info(frame, step)
        if step.end is not None:
            info.update(self.end_info(step.end))
        reward = float(self.monitor.best_s - best)
        return self._observe(frame), reward, step.end in TERMINAL, step.end not in (None, *TERMINAL), info

    def render(self):
        """The last rgb_hires frame (render_mode 'rgb_array')."""
        if self.render_mode == "rgb_array" and self._obs is not None:
            return self._obs["rgb_hires"].copy()
        return None

    def _observe(self, frame: Frame) -> dict[str, Any]:
        self.cue = self.cues.next()  # drawn with or without images: the random arm's stream is the same
        if self.images:
            rgb, rgb_hires = self.camera.render(self.world, frame, self.rain)
            rgb, rgb_hires = self.cues.draw(rgb, self.cue), self.cues.draw(rgb_hires, self.cue)
        else:
            rgb, rgb_hires = (np.zeros(self.observation_space[k].shape, np.uint8) for k in ("rgb", "rgb_hires"))
        self._obs = {"rgb": rgb, "rgb_hires": rgb_hires,
                     "speed": np.array([min(frame.speed, MAX_SPEED)], dtype=np.float32), "command": int(frame.command)}
        return self._obs

    def end_info(self, end: str) -> dict[str, Any]:
        """What `info` carries at an episode's end: success (the goal reached), the end reason, the infraction
        totals, the distance driven (m) and the duration (s)."""
        return {"success": end == "goal", "end": end, "totals": dict(self.monitor.totals),
                "distance": self.monitor.distance, "duration": self.world.t}

    def _info(self, frame: Frame, step: Step) -> dict[str, Any]:
        c = frame.clean
        return {"expert": (c.steer, c.throttle, c.brake), "progress": step.progress,
                "distance_to_goal": step.distance_to_goal, "infractions": step.infractions, "t": frame.t,
                "command": int(frame.command)}  # the route's high-level command here (gazeattn.vocab.COMMANDS)
