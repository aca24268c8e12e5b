"""The CARLA leaderboard agent without a server: leaderboard-shaped sensor readings in, CheckpointAgent's controls out.

The readings are what `leaderboard/envs/sensor_interface.py` delivers: {id: (frame, data)} with (H, W, 4) uint8
BGRA camera frames (here the synthetic world's renders), the speedometer's {'speed': m/s} and the GNSS's
[lat, lon, alt]; the global plan is [({'lat', 'lon', 'z'}, RoadOption)] as `set_global_plan` keeps it. The
leaderboard is not on the package registry: two stand-ins of its AutonomousAgent, one per constructor (1.0 and
2.x), load the agent file by its path as the evaluator does.
"""

from __future__ import annotations

import ast
import enum
import importlib
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from drive_helpers import CAMERA, agent_run, gaze_run, write_cache
from driving_helpers import write_cil_root

from gazeattn.carla import agent as carla_agent
from gazeattn.carla.driver import GazeDriver
from gazeattn.carla.preprocess import bgra_to_rgb, crop_resize
from gazeattn.carla.road_option import RouteCommands, command_of
from gazeattn.data.sidecars import write_mean_map
from gazeattn.driving.agents import ExpertAgent
from gazeattn.driving.attention import OnlineAttention
from gazeattn.driving.checkpoint_agent import CheckpointAgent
from gazeattn.errors import DataError, GazeattnError
from gazeattn.synthetic.env import DriveEnv
from gazeattn.synthetic.render import CameraRig, Renderer
from gazeattn.synthetic.weather import get_weather
from gazeattn.vocab import COMMAND_INDEX

ROOT = Path(__file__).resolve().parents[1]
AGENT_FILE = ROOT / "gazeattn" / "carla" / "agent.py"
INPUTS = ("raw", "hard", "soft", "baseline", "dual", "dual_raw")
STEPS = 6  # 10 Hz steps of the drive: 12 leaderboard ticks


class RoadOption(enum.IntEnum):
    """CARLA's agents.navigation.local_planner.RoadOption (the wheel ships no `agents` package)."""

    VOID = -1
    LEFT = 1
    RIGHT = 2
    STRAIGHT = 3
    LANEFOLLOW = 4
    CHANGELANELEFT = 5
    CHANGELANERIGHT = 6


def to_gps(x: float, y: float, lat_ref: float = 42.0, lon_ref: float = 2.0) -> dict:
    """A CARLA location (m) as the leaderboard's GPS: Mercator at the map's reference (its default 42, 2)."""
    r, k = 6378137.0, math.cos(math.radians(lat_ref))
    mx = k * math.radians(lon_ref) * r + x
    my = k * r * math.log(math.tan(math.radians(90.0 + lat_ref) / 2.0)) - y
    return {"lat": math.degrees(2.0 * math.atan(math.exp(my / (r * k)))) - 90.0,
            "lon": math.degrees(mx / (r * k)), "z": 0.0}


# a straight road east (CARLA x): a left turn's stretch at 100-115 m, a straight crossing at 300-320 m
PLAN = [(to_gps(x, 0.0), o) for x, o in ((0, RoadOption.LANEFOLLOW), (100, RoadOption.LEFT),
                                          (115, RoadOption.LANEFOLLOW), (300, RoadOption.STRAIGHT),
                                          (320, RoadOption.LANEFOLLOW), (500, RoadOption.LANEFOLLOW))]
POSITIONS = (0.0, 85.0, 110.0, 118.0, 285.0, 330.0)  # one per 10 Hz step
COMMANDS = ("follow", "left", "left", "follow", "straight", "follow")


def bgra(rgb: np.ndarray) -> np.ndarray:
    """An RGB frame as CARLA's camera delivers it: (H, W, 4) uint8 BGRA."""
    return np.concatenate([rgb[..., ::-1], np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=-1)


@pytest.fixture(scope="module")
def drive():
    """Six expert steps in the synthetic world: its observations and, from the same poses, 800x600 fov 100
    renders of the CoRL2017 camera."""
    env = DriveEnv(town="Town02", weather="ClearNoon", task="one_turn", camera=CAMERA)
    corl = Renderer(env.tw, get_weather("ClearNoon"), CameraRig(800, 600, 100.0, 2.0, 1.4, -15.0))
    obs, info = env.reset(seed=3, options={"pair": 3})
    expert, seen = ExpertAgent(), []
    for _ in range(STEPS):
        ego = env.world.ego
        big = corl.render(corl.pose(ego.pos, ego.yaw), env.world.dynamic_faces(corl.far), env.world.light_states())
        seen.append({**{k: np.copy(v) for k, v in obs.items()}, "corl": big})
        obs, _, _, _, info = env.step(expert.act(obs, info))
    assert seen[-1]["speed"][0] > 0
    return seen


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Agents trained on synthetic-world data (rgb_hires 64x32) and on released-like data (no rgb_hires)."""
    tmp = tmp_path_factory.mktemp("carla")
    cache = write_cache(tmp / "cache")
    synth = write_cil_root(tmp / "synth", train_files=1, val_files=1, hires=(CAMERA.hires_height, CAMERA.hires_width))
    released = write_cil_root(tmp / "released", train_files=1, val_files=1)
    g = np.zeros((88, 200), np.float32)
    g[30:60, 50:150] = 1.0
    write_mean_map(synth / "attention", g / g.sum())
    (tmp / "synth.yaml").write_text(yaml.safe_dump({"seed": 0, "mount": {"x": 1.0, "z": 1.7, "pitch": -3.0},
                                                    "cil": {"width": 200, "height": 88, "fov": 90, "fps": 10,
                                                            "hires_width": CAMERA.hires_width,
                                                            "hires_height": CAMERA.hires_height}}))
    out = {"tmp": tmp, "cache": cache, "gaze": gaze_run(tmp / "gaze", cache),
           "released": agent_run(tmp / "released_hard", "hard", released)}
    for k in INPUTS:
        out[k] = agent_run(tmp / k, k, synth, dual=k.startswith("dual"))
    return out


def conf(tmp: Path, name: str, **fields) -> Path:
    """An agent configuration file."""
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump({k: str(v) if isinstance(v, Path) else v for k, v in fields.items()}))
    return path


def ticks(drive, camera: str, noise_seed: int = 0):
    """The leaderboard's 20 Hz ticks of the drive: (input_data, timestamp) pairs, the 10 Hz step's frame, speed
    and position on even ticks, noise frames and another speed on the odd ones (which the agent must not see)."""
    rng, t = np.random.default_rng(noise_seed), 0.0
    for k, o in enumerate(drive):
        for odd in (False, True):
            if camera == "corl2017":
                frames = {"rgb": bgra(o["corl"])}
            else:
                frames = {"rgb": bgra(o["rgb"]), "rgb_hires": bgra(o["rgb_hires"])}
            if odd:
                frames = {i: rng.integers(0, 256, f.shape, dtype=np.uint8) for i, f in frames.items()}
            gps = to_gps(POSITIONS[k] + (0.5 if odd else 0.0), 0.0)
            data = {i: (2 * k + odd, f) for i, f in frames.items()}
            data["speed"] = (2 * k + odd, {"speed": float(o["speed"][0]) + (3.0 if odd else 0.0)})
            data["gps"] = (2 * k + odd, np.array([gps["lat"], gps["lon"], 0.0], dtype=np.float64))
            yield data, t
            t += 0.05  # the leaderboard's fixed_delta_seconds


def reference(run: Path, gaze: Path, drive, camera: str) -> list[np.ndarray]:
    """CheckpointAgent's controls on the drive's 10 Hz frames and the plan's commands at its positions."""
    agent = CheckpointAgent.from_run(run, OnlineAttention.from_run(gaze))
    agent.reset()
    out = []
    for o, command in zip(drive, COMMANDS, strict=True):
        rgb = crop_resize(o["corl"]) if camera == "corl2017" else o["rgb"]
        hires = rgb if camera == "corl2017" else o["rgb_hires"]
        obs = {"rgb": rgb, "rgb_hires": hires, "speed": np.array([o["speed"][0]], np.float32),
               "command": COMMAND_INDEX[command]}
        out.append(agent.act(obs, {}))
    return out


@pytest.mark.parametrize("input", INPUTS)
def test_the_agents_controls_are_checkpoint_agents(runs, drive, input):
    path = conf(runs["tmp"], input, agent=runs[input], gaze=runs["gaze"], synth=runs["tmp"] / "synth.yaml")
    driver = GazeDriver.from_conf(path)
    assert driver.rig.name == "synthetic"  # told by the run's data: its files hold rgb_hires
    expected = reference(runs[input], runs["gaze"], drive, "synthetic")
    got = [driver.step(data, t, PLAN) for data, t in ticks(drive, "synthetic")]
    for k, control in enumerate(expected):  # the net on every other tick, its controls held on the next
        np.testing.assert_array_equal(got[2 * k], control)
        np.testing.assert_array_equal(got[2 * k + 1], control)
    assert len({c.tobytes() for c in expected}) > 1
    driver.step(*next(ticks(drive, "synthetic")), PLAN)  # game time ran back: a new route, a new clip
    np.testing.assert_array_equal(driver.control, expected[0])


def test_the_corl2017_camera_for_the_released_data(runs, drive):
    path = conf(runs["tmp"], "released", agent=runs["released"], gaze=runs["gaze"])
    driver = GazeDriver.from_conf(path)
    assert driver.rig.name == "corl2017"  # its data has no rgb_hires
    assert driver.sensors() == [
        {"type": "sensor.camera.rgb", "id": "rgb", "x": 2.0, "y": 0.0, "z": 1.4, "roll": 0.0, "pitch": -15.0,
         "yaw": 0.0, "width": 800, "height": 600, "fov": 100.0},
        {"type": "sensor.other.gnss", "id": "gps", "x": 0.0, "y": 0.0, "z": 0.0, "roll": 0.0, "pitch": 0.0, "yaw": 0.0},
        {"type": "sensor.speedometer", "id": "speed", "reading_frequency": 20}]
    expected = reference(runs["released"], runs["gaze"], drive, "corl2017")
    got = [driver.step(data, t, PLAN) for data, t in ticks(drive, "corl2017")]
    np.testing.assert_array_equal(np.stack(got[::2]), np.stack(expected))


def test_the_synthetic_rig_asks_for_the_synth_configs_cameras(runs):
    driver = GazeDriver.from_conf(conf(runs["tmp"], "rig", agent=runs["raw"], synth=runs["tmp"] / "synth.yaml"))
    cameras = [s for s in driver.sensors() if s["type"] == "sensor.camera.rgb"]
    assert [(c["id"], c["width"], c["height"], c["fov"], c["x"], c["z"], c["pitch"]) for c in cameras] == [
        ("rgb", 200, 88, 90.0, 1.0, 1.7, -3.0), ("rgb_hires", 64, 32, 90.0, 1.0, 1.7, -3.0)]
    specs = driver.sensors()  # the leaderboard's checks: unique ids, mounts within 3 m, one GNSS and speedometer
    assert len({s["id"] for s in specs}) == len(specs)
    assert all(math.dist((0, 0, 0), (s["x"], s["y"], s["z"])) <= 3.0 for s in specs if "x" in s)
    assert driver.rig.fps == 10.0 and driver.period == pytest.approx(0.1)


def test_road_options_map_to_the_cil_branches():
    expected = {"LEFT": "left", "RIGHT": "right", "STRAIGHT": "straight", "LANEFOLLOW": "follow",
                "CHANGELANELEFT": "follow", "CHANGELANERIGHT": "follow", "VOID": "follow"}
    plain = enum.Enum("RoadOption", {o.name: o.value for o in RoadOption})  # CARLA 0.9.10's is a plain Enum
    for option in RoadOption:
        want = COMMAND_INDEX[expected[option.name]]
        assert command_of(option) == command_of(plain[option.name]) == command_of(option.name) == want
        assert command_of(int(option)) == want
    assert [command_of(v) for v in (1, 2, 3, 4, 5, 6, -1)] == [1, 2, 3, 0, 0, 0, 0]
    with pytest.raises(GazeattnError, match=r"^RoadOption: expected one of VOID, LEFT"):
        command_of(7)
    with pytest.raises(GazeattnError, match=r"^RoadOption: .* got 'UTURN'"):
        command_of("UTURN")


def test_the_routes_commands_hold_from_20_m_before_a_turn_to_its_end():
    route = RouteCommands(PLAN)
    np.testing.assert_allclose(route.s, [0, 100, 115, 300, 320, 500], atol=0.05)  # metres from the GPS
    at = {x: route.command(**{k: v for k, v in to_gps(x, 0.0).items() if k != "z"})
          for x in (0, 79, 81, 100, 114, 116, 279, 281, 319, 321, 499, 600)}
    assert at == {0: 0, 79: 0, 81: 1, 100: 1, 114: 1, 116: 0, 279: 0, 281: 3, 319: 3, 321: 0, 499: 0, 600: 0}
    # a route that comes back past its start: the place is found ahead, not at the start's turn
    loop = [(to_gps(x, y), o) for x, y, o in ((0, 0, RoadOption.RIGHT), (10, 0, RoadOption.LANEFOLLOW),
                                              (200, 0, RoadOption.LANEFOLLOW), (200, 5, RoadOption.LANEFOLLOW),
                                              (5, 5, RoadOption.LANEFOLLOW))]
    route = RouteCommands(loop)
    path = [(0, 0), (100, 0), (199, 2), (100, 5), (6, 2.4)]  # the last nearer the start's turn than its road
    assert [route.command(to_gps(x, y)["lat"], to_gps(x, y)["lon"]) for x, y in path] == [2, 0, 0, 0, 0]
    with pytest.raises(GazeattnError, match=r"^global plan: empty"):
        RouteCommands([])


def test_bgra_frames_become_the_training_frames():
    pixel = np.array([[[30, 20, 10, 255], [0, 0, 255, 255]]], np.uint8)  # BGRA: rgb (10, 20, 30) and red
    np.testing.assert_array_equal(bgra_to_rgb(pixel), [[[10, 20, 30], [255, 0, 0]]])
    # 800x600: rows 0:115 and 510:600 are cut off (red); the kept 395 rows are black above row 313, 200 below
    frame = np.zeros((600, 800, 3), np.uint8)
    frame[:115] = frame[510:] = (255, 0, 0)
    frame[313:510] = 200
    out = crop_resize(bgra_to_rgb(bgra(frame)))
    assert out.shape == (88, 200, 3) and out.dtype == np.uint8
    assert (out[:, :, 1] == out[:, :, 0]).all()  # no red came in from the cut rows
    assert (out[:43] == 0).all() and (out[45:] == 200).all()  # 198/395 of 88 rows: the edge at row 44
    flat = np.full((600, 800, 3), (10, 20, 30), np.uint8)
    np.testing.assert_array_equal(crop_resize(flat), np.full((88, 200, 3), (10, 20, 30), np.uint8))
    with pytest.raises(GazeattnError, match=r"^input_data\['rgb'\]: expected a 200x88 frame"):
        bgra_to_rgb(np.zeros((88, 201, 4), np.uint8), "input_data['rgb']", (88, 200))
    with pytest.raises(GazeattnError, match=r"^frame: expected a BGRA camera frame \(H, W, 4\) uint8, got uint8 \(88, 200, 3\)"):
        bgra_to_rgb(np.zeros((88, 200, 3), np.uint8))


def test_bad_configurations_are_one_line_naming_file_and_field(runs):
    tmp = runs["tmp"]
    cases = [
        (conf(tmp, "typo", agent=runs["raw"], gazee=runs["gaze"]), r"typo.yaml: gazee: unknown field"),
        (conf(tmp, "noagent", gaze=runs["gaze"]), r"noagent.yaml: agent: missing"),
        (conf(tmp, "nogaze", agent=runs["hard"]), r"nogaze.yaml: gaze: the 'hard' agent .* needs its gaze run"),
        (conf(tmp, "cam", agent=runs["raw"], camera="fisheye"), r"cam.yaml: camera: expected one of corl2017, synthetic"),
        (conf(tmp, "crop", agent=runs["raw"], crop=[500, 100]), r"crop.yaml: crop: expected \[top, bottom\]"),
        (conf(tmp, "hires", agent=runs["raw"]), r"hires.yaml: synth: the rig's rgb_hires is 256x112, the training data's 64x32"),
        (tmp / "absent.yaml", r"absent.yaml: agent configuration not found"),
    ]
    for path, message in cases:
        with pytest.raises(DataError, match=message):
            GazeDriver.from_conf(path)
    driver = GazeDriver.from_conf(conf(tmp, "ok", agent=runs["raw"], synth=tmp / "synth.yaml"))
    data, t = next(ticks([{"rgb": np.zeros((88, 200, 3), np.uint8), "rgb_hires": np.zeros((32, 64, 3), np.uint8),
                           "speed": np.zeros(1, np.float32)}], "synthetic"))
    with pytest.raises(GazeattnError, match=r"^input_data\['gps'\]: missing"):
        driver.step({k: v for k, v in data.items() if k != "gps"}, t, PLAN)
    with pytest.raises(GazeattnError, match=r"^input_data\['rgb_hires'\]: expected a 64x32 frame"):
        driver.step({**data, "rgb_hires": (0, np.zeros((32, 65, 4), np.uint8))}, t, PLAN)
    with pytest.raises(GazeattnError, match=r"^global plan: empty"):
        driver.step(data, t, None)


def leaderboard(version: str) -> dict[str, types.ModuleType]:
    """Stand-ins of the leaderboard's modules, with AutonomousAgent's constructor of 1.0 or of 2.x."""
    track = enum.Enum("Track", {"SENSORS": "SENSORS", "MAP": "MAP"})

    class AutonomousAgent:
        def _start(self) -> None:
            self.track, self._global_plan, self._global_plan_world_coord = track.SENSORS, None, None

        def set_global_plan(self, global_plan_gps, global_plan_world_coord):
            self._global_plan, self._global_plan_world_coord = global_plan_gps, global_plan_world_coord

    if version == "1.0":
        def init(self, path_to_conf_file):
            self._start()
            self.setup(path_to_conf_file)
    else:
        def init(self, carla_host, carla_port, debug=False):
            self._start()
    AutonomousAgent.__init__ = init
    names = ("leaderboard", "leaderboard.autoagents", "leaderboard.autoagents.autonomous_agent")
    modules = {n: types.ModuleType(n) for n in names}
    modules[names[-1]].AutonomousAgent, modules[names[-1]].Track = AutonomousAgent, track
    return modules


@pytest.mark.parametrize("version", ["1.0", "2.x"])
def test_the_leaderboard_loads_and_drives_the_agent(runs, drive, version, monkeypatch, request):
    carla = pytest.importorskip("carla", reason="the carla wheel is not installed (pip install -e .[carla])")
    for name, module in leaderboard(version).items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.syspath_prepend(str(AGENT_FILE.parent))  # leaderboard_evaluator: the agent file's folder, then
    sys.modules.pop("agent", None)  # import_module of its name
    request.addfinalizer(lambda: sys.modules.pop("agent", None))
    module = importlib.import_module(AGENT_FILE.stem)
    cls = getattr(module, module.get_entry_point())
    path = conf(runs["tmp"], f"lb{version}", agent=runs["hard"], gaze=runs["gaze"], synth=runs["tmp"] / "synth.yaml")
    if version == "1.0":
        agent = cls(str(path))
        agent.set_global_plan(PLAN, [])
    else:
        agent = cls("localhost", 2000, False)
        agent.set_global_plan(PLAN, [])
        agent.setup(str(path))
    assert agent.track.name == "SENSORS"
    assert [s["id"] for s in agent.sensors()] == ["rgb", "rgb_hires", "gps", "speed"]
    expected = reference(runs["hard"], runs["gaze"], drive, "synthetic")
    controls = [agent.run_step(data, t) for data, t in ticks(drive, "synthetic")]
    assert all(type(c) is carla.VehicleControl for c in controls)
    got = np.array([[c.steer, c.throttle, c.brake] for c in controls], np.float32)
    np.testing.assert_array_equal(got[::2], np.stack(expected))
    np.testing.assert_array_equal(got[1::2], np.stack(expected))
    assert not any(c.hand_brake or c.reverse for c in controls)
    agent.destroy()


def test_without_carla_or_the_leaderboard_the_module_imports_and_says_what_to_install(monkeypatch):
    monkeypatch.setattr(carla_agent, "carla", None)
    with pytest.raises(ImportError, match=r"^gazeattn.carla: the CARLA client is not installed: pip install -e \.\[carla\]"):
        carla_agent.GazeAgent("agent.yaml")
    monkeypatch.setattr(carla_agent, "carla", types.ModuleType("carla"))
    monkeypatch.setattr(carla_agent, "Track", None)
    with pytest.raises(ImportError, match=r"^gazeattn.carla: the CARLA leaderboard is not importable: put checkouts"):
        carla_agent.GazeAgent("localhost", 2000)
    assert carla_agent.get_entry_point() == "GazeAgent"


def test_only_the_agent_file_imports_carla_and_the_leaderboard():
    found = []
    for path in sorted((ROOT / "gazeattn").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 else [])
            found += [(path.relative_to(ROOT).as_posix(), n.split(".")[0]) for n in names
                      if n.split(".")[0] in ("carla", "leaderboard", "srunner", "agents")]
    assert sorted(set(found)) == [("gazeattn/carla/agent.py", "carla"), ("gazeattn/carla/agent.py", "leaderboard")]
