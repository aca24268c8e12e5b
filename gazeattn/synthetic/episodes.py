"""Episodes of the synthetic world, rendered: gaze recordings (25 fps, with the observer) and CIL expert streams."""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gazeattn.synthetic.collisions import Contacts
from gazeattn.synthetic.config import CilSpec, Mount, Population, RecordingSpec
from gazeattn.synthetic.confound import Confound, CueSource, avoid_mask
from gazeattn.synthetic.infractions import lane_shares
from gazeattn.synthetic.observer import Glance, Observer
from gazeattn.synthetic.render import Renderer, camera_pose
from gazeattn.synthetic.route import STOP_BEFORE_NODE, plan_route
from gazeattn.synthetic.town import Town, build_town
from gazeattn.synthetic.weather import Weather, get_weather
from gazeattn.synthetic.world import Frame, World
from gazeattn.synthetic.writers import CIL_COLUMNS, recording_row
from gazeattn.vocab import COMMAND_TO_CIL_CODE, COMMANDS, LABELS

__all__ = ["rng_for", "town", "RecordedFrame", "record_episode", "cil_targets", "cil_stream", "CilCamera"]

# share of recordings that begin waiting at a red light when a call does not say (`gazeattn synth` spreads
# RecordingSpec.red_start evenly over each set): with short demo episodes this gives a share of 'traffic'
# frames near the paper's (32.7%); the rest begin 15-60 m before an intersection
RED_START = 0.3


def rng_for(seed: int, key: str) -> np.random.Generator:
    """The generator of one unit of work: independent of every other unit and of the order they run in."""
    return np.random.default_rng([seed, zlib.crc32(key.encode())])


@lru_cache(maxsize=4)
def town(name: str, seed: int) -> Town:
    """The town layout `name` for a seed (cached: every episode in a town shares it)."""
    return build_town(name, seed)


def _world(tw: Town, rng: np.random.Generator, pop: Population, route_m: float, noise_rate: float,
           horizon_s: float, lead_in: float | None = None, red_for: float | None = None,
           tally: dict[int, int] | None = None) -> World:
    """An episode's World; with a tally its route is planned balancing the junction commands (see plan_route)."""
    n_veh = int(rng.integers(pop.vehicles[0], pop.vehicles[1] + 1))
    n_ped = int(rng.integers(pop.pedestrians[0], pop.pedestrians[1] + 1))
    route = plan_route(tw, rng, route_m, tally=tally) if tally is not None else None
    return World(tw, rng, route_m, n_veh, n_ped, noise_rate=noise_rate, horizon_s=horizon_s, lead_in=lead_in,
                 red_for=red_for, route=route)


@dataclass
class RecordedFrame:
    """One frame of a gaze recording: the image, the ego frame, its gaze and the camera pose."""

    image: np.ndarray  # (H, W, 3) uint8
    frame: Frame
    glance: Glance
    location: np.ndarray  # (3,) camera location
    rotation: np.ndarray  # (3,) pitch, yaw, roll degrees
    ids: np.ndarray | None  # (H, W) int32 object ids when asked for


def record_episode(name: str, town_name: str, weather: str, spec: RecordingSpec, mount: Mount, pop: Population,
                   seed: int, ids: bool = False, red_start: bool | None = None,
                   confound: Confound | None = None) -> Iterator[RecordedFrame]:
    """Frames of one gaze recording: a human-like drive (the expert, no noise) watched by the Observer.

    ids=True also returns each frame's object-id buffer (what the observer used to see what is visible).
    red_start: begin waiting at a red light (None: with probability RED_START). confound: the cue patch drawn
    on every frame (the expert's controls of the frame before), which the observer never looks at.
    """
    confound = confound or Confound()
    rng = rng_for(seed, f"recording/{name}")
    tw = town(town_name, seed)
    duration = spec.frames / spec.fps
    # the drive outlasts the recording: no destination, as the paper's subjects had none
    draw = rng.random()  # drawn either way: the rest of the episode's randomness does not depend on red_start
    if (draw < RED_START) if red_start is None else red_start:  # the recording begins waiting at a red light
        lead_in, red_for = STOP_BEFORE_NODE + 1.0, float(rng.uniform(3.0, 14.0))
    else:
        lead_in, red_for = float(rng.uniform(15.0, 60.0)), None
    world = _world(tw, rng, pop, route_m=12.0 * duration + 100.0, noise_rate=0.0, horizon_s=duration + 10.0,
                   lead_in=lead_in, red_for=red_for)
    rig = mount.rig(spec.width, spec.height, spec.fov)
    renderer = Renderer(tw, get_weather(weather), rig)
    avoid = avoid_mask(spec.height, spec.width) if confound.active else None
    observer = Observer(rng_for(seed, f"gaze/{name}"), spec.fps, avoid)
    rain = rng_for(seed, f"rain/{name}")
    cues = CueSource(confound, rng_for(seed, f"cue/{name}"))
    dt = 1.0 / spec.fps
    for _ in range(spec.frames):
        frame = world.observe(dt)
        loc, rot = camera_pose(rig, frame.pos, frame.yaw)
        pose = renderer.pose(frame.pos, frame.yaw)
        image, idbuf = renderer.render(pose, world.dynamic_faces(renderer.far), world.light_states(), rng=rain,
                                       ids=True)
        glance = observer.look(world, frame, pose, renderer.K, idbuf)
        image = cues.draw(image, cues.next())
        cues.act(frame.clean.steer, frame.clean.brake)
        yield RecordedFrame(image, frame, glance, loc, rot, idbuf if ids else None)
        world.advance(dt)


def recording_rows(frames: Iterator[RecordedFrame], fps: float) -> Iterator[tuple[np.ndarray, list[str]]]:
    """(image, gaze.csv row) pairs of recorded frames."""
    for k, rf in enumerate(frames):
        f = rf.frame
        label = LABELS[1] if f.traffic else LABELS[0]
        yield rf.image, recording_row(k, fps, rf.glance.point, rf.location, rf.rotation, COMMANDS[f.command], label,
                                      f.speed)


def cil_targets(frame: Frame, t_ms: float, collisions: np.ndarray | None = None) -> np.ndarray:
    """(28,) CoRL2017 targets row of an expert frame at game time t_ms (see docs/formats.md).

    collisions: (3,) the episode's accumulated collision intensities so far (other, pedestrian, vehicle).
    """
    row = np.zeros(CIL_COLUMNS, dtype=np.float64)
    c, e = frame.clean, frame.executed
    row[0:3] = c.steer, c.throttle, c.brake
    row[5:8] = e.steer, e.throttle, e.brake
    row[8:10] = frame.pos
    row[10] = frame.speed * 3.6
    if collisions is not None:
        row[11:14] = collisions
    row[14:16] = lane_shares(frame.lateral, frame.in_junction)  # over the centre line / over a kerb
    row[16:18] = frame.acc
    row[19] = row[20] = t_ms
    row[21:23] = np.cos(frame.yaw), np.sin(frame.yaw)
    row[24] = COMMAND_TO_CIL_CODE.get(frame.command, 0.0)
    row[25] = float(frame.noise)
    return row


class CilCamera:
    """The CoRL2017 roof camera of a CilSpec: `rgb` and the gaze model's `rgb_hires`, from one pose."""

    def __init__(self, tw: Town, spec: CilSpec, mount: Mount, weather: Weather):
        self.lo = Renderer(tw, weather, mount.rig(spec.width, spec.height, spec.fov))
        self.hi = Renderer(tw, weather, mount.rig(spec.hires_width, spec.hires_height, spec.fov))

    def render(self, world: World, frame: Frame, rain: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """rgb (H, W, 3) and rgb_hires (Hh, Wh, 3) uint8 of the world at `frame` (rain streaks drawn from rain)."""
        pose = self.lo.pose(frame.pos, frame.yaw)
        dyn, states = world.dynamic_faces(self.lo.far), world.light_states()
        return self.lo.render(pose, dyn, states, rng=rain), self.hi.render(pose, dyn, states, rng=rain)


def cil_stream(key: str, town_name: str, spec: CilSpec, mount: Mount, pop: Population, seed: int,
               frames: int, confound: Confound | None = None) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """`frames` consecutive CIL frames (rgb, rgb_hires, targets row): expert episodes driven to their end.

    confound: the cue patch drawn on rgb and rgb_hires: under cue previous, the expert's clean controls of the
    episode's frame before (targets columns 0 and 2 of the row before; an episode's first frame: no action).
    """
    confound = confound or Confound()
    cues = CueSource(confound, rng_for(seed, f"cil-cue/{key}"))
    rng = rng_for(seed, f"cil/{key}")
    tw = town(town_name, seed)
    dt = 1.0 / spec.fps
    done = 0
    tally: dict[int, int] | None = {} if spec.balance_turns else None  # the stream's junction commands so far
    while done < frames:
        weather = get_weather(spec.weathers[int(rng.integers(len(spec.weathers)))])
        route_m = float(rng.uniform(*spec.route_m))
        max_frames = int(route_m / 1.5 * spec.fps)  # an expert slower than 1.5 m/s on average is stuck
        world = _world(tw, rng, pop, route_m, spec.noise_rate, horizon_s=max_frames / spec.fps + 10.0, tally=tally)
        camera, contacts = CilCamera(tw, spec, mount, weather), Contacts(world)
        rain = rng_for(seed, f"cil-rain/{key}/{done}")
        cues.reset()
        for k in range(max_frames):
            frame = world.observe(dt)
            contacts.update(world)
            img, img_hi = camera.render(world, frame, rain)
            cue = cues.next()
            img, img_hi = cues.draw(img, cue), cues.draw(img_hi, cue)
            cues.act(frame.clean.steer, frame.clean.brake)
            yield img, img_hi, cil_targets(frame, 1000.0 * k * dt, contacts.intensity)
            done += 1
            if done >= frames or (world.ego.at_end and frame.speed < 0.05):
                break
            world.advance(dt)
