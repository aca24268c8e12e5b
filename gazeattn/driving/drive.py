"""`gazeattn drive`: every agent through the CoRL2017 suite in the synthetic world, one JSON line per episode.

Agents: trained AgentTask run folders (globs allowed: `lightning_logs/demo/agents/*/seed*`), `expert` (the
world's autopilot, the upper bound) and `blind` (the per-command mean controls of the CoRL2017 root's SeqTrain,
the lower bound). Hard, soft and dual agents get their maps from the gaze run's model in the loop. The town
seed, the camera (sizes, fov, fps), its mount and the confounded world's cue patch (`confound`,
docs/confound.md) are the synth config's, so the agents drive the world they learnt from. Results go to `<out>/episodes.jsonl`, one line per episode, appended as each ends (one write per
line); a killed run continues with the episodes missing and ends with the same file, sorted (agent order, then
the suite's plan order) and rewritten atomically. All input is checked before anything is written.

`batch` episodes of an agent are driven side by side (`runner.run_batched`: a DriveVectorEnv of that many slots,
the agent and its gaze model run once per step on the slots' frames); each line is the one the episode gives
driven alone (`batch: 1`), so neither `batch` nor `workers` changes the file.
"""

from __future__ import annotations

import concurrent.futures as cf
import glob
import json
import multiprocessing
import os
import time
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import yaml

from gazeattn import ownership
from gazeattn.driving.agents import Agent, BlindAgent, ExpertAgent
from gazeattn.driving.runner import looks, make_env, make_vector_env, run_batched, run_episode
from gazeattn.driving.suite import Condition, EpisodeSpec, Suite, corl2017_conditions
from gazeattn.driving.video import EpisodeVideo
from gazeattn.errors import DataError, GazeattnError
from gazeattn.io import atomic_path
from gazeattn.synthetic.config import CilSpec, Mount
from gazeattn.synthetic.confound import Confound
from gazeattn.synthetic.env import DriveEnv
from gazeattn.workers import available_cores, die_with_parent

__all__ = ["drive", "EPISODES", "VIDEOS", "read_episodes"]

EPISODES = "episodes.jsonl"
VIDEOS = "videos"
BUILTIN = ("expert", "blind")
CAMERA_FIELDS = ("fps", "width", "height", "hires_width", "hires_height", "fov")
ENV_CACHE = 6  # environments kept per process (a cell's weathers fit)
BATCH = 8  # episodes side by side: 1.7x the episodes per CPU-second of one at a time, 4: 1.4x, 16 no more than 8
# (benchmarks/bench_drive.py, docs/driving.md); the demo drives 8 episodes per agent
CHUNK_ROUNDS = 4  # a worker's unit: this many batches of one agent's episodes (results come back per unit)


@dataclass
class World:
    """What every episode's environment is made with: the synth config's town seed, camera, mount and confound."""

    seed: int = 0
    camera: CilSpec | None = None
    mount: Mount | None = None
    confound: Confound | None = None
    end_on_collision: bool = False
    max_steps: int | None = None  # a smoke run's cap on each episode's steps


def read_synth(path: str | Path | None) -> World:
    """The town seed, CIL camera, mount and confound of a `gazeattn synth` config (defaults without one)."""
    if path is None:
        return World()
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "synth config not found")
    cfg = yaml.safe_load(path.read_text()) or {}
    cil = {k: v for k, v in (cfg.get("cil") or {}).items() if k in CAMERA_FIELDS}
    block = cfg.get("confound") or {}
    unknown = sorted(set(block) - {"cue", "strength"}) if isinstance(block, dict) else ["(not a mapping)"]
    if unknown:
        raise DataError(path, f"confound: unknown key(s) {', '.join(map(str, unknown))}; expected cue, strength")
    confound = Confound(**block)
    try:
        confound.check()
    except GazeattnError as e:
        raise DataError(path, str(e)) from None
    return World(int(cfg.get("seed", 0)), CilSpec(**cil), Mount(**(cfg.get("mount") or {})), confound)


def expand_agents(agents: list[str] | None) -> list[str]:
    """The agents as keys: expert, blind, and run folders (globs expanded, sorted); GazeattnError for none."""
    keys: list[str] = []
    for a in agents or []:
        if a in BUILTIN:
            found = [a]
        elif glob.has_magic(a):
            found = sorted(p for p in glob.glob(a) if Path(p, "config.yaml").is_file())
            if not found:
                raise GazeattnError(f"agents: {a!r} matches no run folder")
        elif Path(a).is_dir():
            found = [a]
        else:
            raise DataError(a, "no such run folder (agents are run folders, expert or blind)")
        keys += [k for k in found if k not in keys]
    if not keys:
        raise GazeattnError("agents: give at least one agent")
    return keys


def build_agents(keys: list[str], gaze: str | None, gaze_cache: str | None,
                 corl2017: str | None, speed_factor: float = 25.0) -> dict[str, Agent]:
    """{key: agent} (models loaded and checked: another model class, an attention agent without a gaze run); the
    gaze run is loaded only where an agent looks through it (a drive of raw agents needs none to exist)."""
    from gazeattn.data.driving_batch import ATTENTION_INPUTS
    from gazeattn.driving.attention import OnlineAttention
    from gazeattn.driving.checkpoint_agent import CheckpointAgent, loop_input
    from gazeattn.driving.loading import RunConfig

    checkpoints = [key for key in keys if key not in ("expert", "blind")]
    needs_gaze = any(loop_input(RunConfig(key)) in ATTENTION_INPUTS for key in checkpoints)
    online = OnlineAttention.from_run(gaze, gaze_cache) if gaze is not None and needs_gaze else None
    runs = {key: CheckpointAgent.from_run(key, online) for key in checkpoints}
    agents: dict[str, Agent] = {}
    for key in keys:
        if key == "expert":
            agents[key] = ExpertAgent()
        elif key == "blind":
            if corl2017 is None:
                raise GazeattnError("corl2017: the blind agent needs the CoRL2017 root (its SeqTrain's means)")
            from gazeattn.data.cil_hdf5 import index_split
            from gazeattn.data.command_means import command_means
            from gazeattn.runs import run_val_files

            # fit on the frames the agents trained on: SeqTrain less the files they held out for validation
            held_out = {run_val_files(run) for run in runs}
            if len(held_out) > 1:
                raise GazeattnError(f"agents: their runs hold out different val_files ({sorted(held_out)}): "
                                    "the blind agent's SeqTrain would match none of them")
            index = index_split(Path(corl2017) / "SeqTrain", speed_factor, hold_out=next(iter(held_out), 0))
            agents[key] = BlindAgent.from_table(command_means(index))
        else:
            agents[key] = runs[key]
    return agents


def pick_conditions(conditions: list[str | Condition] | None) -> list[Condition]:
    """CoRL2017's conditions by name, or given ones (None: all four)."""
    known = {c.name: c for c in corl2017_conditions()}
    if conditions is None:
        return list(known.values())
    out = []
    for c in conditions:
        if isinstance(c, Condition):
            out.append(c)
        elif isinstance(c, dict):
            out.append(Condition(**c))
        elif c in known:
            out.append(known[c])
        else:
            raise GazeattnError(f"conditions: unknown condition {c!r}; choose from {', '.join(known)} or give "
                                "{name, town, weathers}")
    return out


# --- the episodes file ---------------------------------------------------------------------------------------

def read_episodes(path: str | Path) -> list[dict]:
    """The episode lines of an episodes.jsonl (a last line cut short by a kill is left out)."""
    path = Path(path)
    if not path.is_file():
        return []
    lines = path.read_bytes().split(b"\n")
    out = []
    for n, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except ValueError:
            if n == len(lines) - 1:  # no newline after it: the write of the last line was cut
                break
            raise DataError(path, f"line {n + 1} is not JSON") from None
    return out


def _key(line: dict) -> tuple[str, str]:
    return str(line["run"]), f"{line['task']}/{line['condition']}/{int(line['pair']):03d}"


def _append(path: Path, line: dict) -> None:
    """One line, one write: a kill leaves either the whole line or a cut last line (dropped on restart)."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, (json.dumps(line) + "\n").encode())
    finally:
        os.close(fd)


# --- driving, in this process or in workers --------------------------------------------------------------------

_STATE: dict = {}  # this process's agents, world and environments (each worker builds its own)


def _set_threads(torch_threads: int, cv_threads: int) -> tuple[int, int]:
    """Set torch's and OpenCV's thread counts; the counts before."""
    import cv2
    import torch

    before = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(torch_threads)
    cv2.setNumThreads(cv_threads)
    return before


@contextmanager
def _one_thread() -> Iterator[None]:
    """torch and OpenCV on one thread, as in each worker (restored after): the nets in the loop are small, and
    their threads' waits cost much on a loaded machine (a hard agent's step with 2 threads took 28x its 1-thread
    time on a 2-core AMD EPYC while another job kept both cores busy)."""
    before = _set_threads(1, 1)
    try:
        yield
    finally:
        _set_threads(*before)


def _worker(parent: int, keys: list[str], gaze: str | None, gaze_cache: str | None, corl2017: str | None,
            world: World) -> None:
    """A worker process: dies with the drive, one thread, its own agents (built as the parent checked them)."""
    die_with_parent(parent)  # no worker drives on after a kill
    _set_threads(1, 1)
    _STATE.clear()
    _STATE.update(agents=build_agents(keys, gaze, gaze_cache, corl2017), world=world)


def _env(spec: EpisodeSpec, images: bool = True) -> DriveEnv:
    envs: OrderedDict = _STATE.setdefault("envs", OrderedDict())
    key = (spec.town, spec.weather, spec.task, spec.vehicles, spec.pedestrians, images)
    if key in envs:
        envs.move_to_end(key)
    else:
        w: World = _STATE["world"]
        envs[key] = make_env(spec, w.seed, w.camera, w.end_on_collision, w.mount, images, w.confound)
        while len(envs) > ENV_CACHE:
            envs.popitem(last=False)
    return envs[key]


def _line(key: str, agent: Agent, result: dict) -> dict:
    return {"agent": agent.name, "agent_seed": getattr(agent, "seed", None), "run": key, **result}


def _drive(key: str, spec: EpisodeSpec, video: str | None) -> dict:
    """One episode of agent `key`, alone: its line; with `video`, the episode's MP4 written there."""
    agent = _STATE["agents"][key]
    env = _env(spec, images=looks(agent) or video is not None)  # an agent that does not look renders for its video
    recorder = EpisodeVideo(agent, env.cam.fps) if video else None
    result = run_episode(env, spec, agent, recorder, _STATE["world"].max_steps)
    if recorder is not None:
        recorder.write(video)
    return _line(key, agent, result)


def _drive_batched(key: str, units: list[tuple[EpisodeSpec, str | None]], batch: int) -> Iterator[dict]:
    """Episodes of agent `key`, `batch` side by side: their lines as each ends (the videos written as they end)."""
    agent, w = _STATE["agents"][key], _STATE["world"]
    n = min(batch, len(units))
    images = looks(agent) or any(video is not None for _, video in units)  # one that does not look: for its video
    venvs: dict = _STATE.setdefault("venvs", {})
    if (n, images) not in venvs:
        venvs[n, images] = make_vector_env(n, units[0][0], w.seed, w.camera, w.end_on_collision, w.mount, images,
                                           w.confound)
    venv = venvs[n, images]
    recorders: dict[int, EpisodeVideo] = {}

    def observe(k: int, slot: int) -> EpisodeVideo | None:
        if units[k][1] is None:
            return None
        recorders[k] = EpisodeVideo(agent, venv.envs[slot].cam.fps, slot)
        return recorders[k]

    for k, result in run_batched(venv, [spec for spec, _ in units], agent, observe, w.max_steps):
        if k in recorders:
            recorders.pop(k).write(units[k][1])
        yield _line(key, agent, result)


def _drive_unit(key: str, units: list[tuple[EpisodeSpec, str | None]], batch: int) -> list[dict]:
    """A worker's unit: episodes of agent `key`, alone (batch 1) or `batch` side by side; their lines."""
    if batch == 1:
        return [_drive(key, spec, video) for spec, video in units]
    return list(_drive_batched(key, units, batch))


def _video_name(agent: Agent) -> str:
    seed = getattr(agent, "seed", None)
    return f"{agent.name}.mp4" if seed is None else f"{agent.name}_seed{seed}.mp4"


def drive(
    agents: list[str] | None = None,
    out: str = "lightning_logs/drive",
    gaze: str | None = None,
    gaze_cache: str | None = None,
    corl2017: str | None = None,
    synth: str | None = None,
    tasks: list[str] | None = None,
    conditions: list[str | Condition] | None = None,
    episodes: int = 25,
    seed: int | None = None,
    end_on_collision: bool = False,
    population: dict[str, tuple[int, int]] | None = None,
    max_steps: int | None = None,
    workers: int = 1,
    batch: int = BATCH,
    videos: bool = False,
) -> dict:
    """Drive each agent through the suite; one JSON line per episode in `<out>/episodes.jsonl` (docs/driving.md).

    Args:
        agents: run folders of trained agents (globs allowed), `expert`, `blind`.
        out: the folder of episodes.jsonl (and videos/).
        gaze: the gaze run (intention-branched) whose model gives the hard, soft and dual agents their maps.
        gaze_cache: the gaze cache of its flow settings (default: the gaze run's own, from its config.yaml).
        corl2017: the CoRL2017 root whose SeqTrain gives the blind agent's per-command means.
        synth: the synth config of the agents' data: its seed is the town seed, its cil camera and mount the car's,
            its confound the frames' cue patch.
        tasks: of straight, one_turn, navigation, navigation_dynamic (default: all four).
        conditions: CoRL2017's by name (training, new_weather, new_town, new_town_weather; default all), or
            {name, town, weathers}.
        episodes: per task and condition (CoRL2017: 25).
        seed: the town seed, when not the synth config's.
        end_on_collision: end an episode at its first collision (NoCrash's rule).
        population: navigation_dynamic's (vehicles, pedestrians) per town (default CoRL2017's: Town01 (20, 50),
            Town02 (15, 50); NoCrash's dense traffic: configs/paper/drive_nocrash.yaml).
        max_steps: end every episode after this many steps, unfinished (a smoke run of large models, e.g. the
            paper pipeline's test on a CPU; not for results).
        workers: episodes driven in parallel processes (results do not depend on it).
        batch: episodes of an agent driven side by side in each process, its nets run once per step on their
            frames (results do not depend on it; 1: one at a time).
        videos: write an MP4 of each agent's first episode to `<out>/videos/`.
    """
    world = read_synth(synth)
    if seed is not None:
        world.seed = seed
    world.end_on_collision = end_on_collision
    if max_steps is not None and max_steps < 1:
        raise GazeattnError(f"max_steps: must be >= 1, got {max_steps}")
    world.max_steps = max_steps
    suite = Suite(tasks=list(tasks) if tasks is not None else Suite().tasks, conditions=pick_conditions(conditions),
                  episodes=episodes, seed=world.seed, end_on_collision=end_on_collision,
                  **({"population": {t: tuple(p) for t, p in population.items()}} if population is not None else {}))
    plan = suite.plan()  # checks the suite: nothing is written for a bad one
    if workers < 1:
        raise GazeattnError(f"workers: must be >= 1, got {workers}")
    if batch < 1:
        raise GazeattnError(f"batch: must be >= 1, got {batch}")
    keys = expand_agents(agents)
    built = build_agents(keys, gaze, gaze_cache, corl2017)
    _STATE.clear()
    _STATE.update(agents=built, world=world)

    out_dir = Path(out)
    path = out_dir / EPISODES
    have = read_episodes(path)
    if path.is_file():
        with atomic_path(path) as tmp:  # drop a cut last line before appending
            tmp.write_text("".join(json.dumps(line) + "\n" for line in have))
    done = {_key(line) for line in have}
    todo: list[tuple[str, EpisodeSpec, str | None]] = []
    for key in keys:
        video = str(out_dir / VIDEOS / _video_name(built[key])) if videos else None
        for k, spec in enumerate(plan):
            wanted = video if k == 0 and video and not Path(video).is_file() else None
            if (key, spec.key) not in done or wanted:
                todo.append((key, spec, wanted))
    ownership.claim(out_dir, "gazeattn drive")  # after every check: refused input writes nothing
    start = time.perf_counter()
    driven = 0

    def finish(line: dict) -> None:
        nonlocal driven
        if _key(line) not in done:
            _append(path, line)
            done.add(_key(line))
            driven += 1

    by_agent = {key: [(spec, video) for k, spec, video in todo if k == key] for key in keys}
    n = min(workers, available_cores(), max(len(todo), 1))
    if n == 1:
        with _one_thread():
            for key, units in by_agent.items():
                if units:
                    for line in (_drive(key, *u) for u in units) if batch == 1 else _drive_batched(key, units, batch):
                        finish(line)
    else:
        chunk = batch * CHUNK_ROUNDS if batch > 1 else 1
        work = [(key, units[j:j + chunk], batch) for key, units in by_agent.items()
                for j in range(0, len(units), chunk)]
        # spawned, not forked: a fork of a process whose torch / OpenCV thread pools have run can deadlock
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_worker,
                                    initargs=(os.getpid(), keys, gaze, gaze_cache, corl2017, world)) as pool:
            for fut in cf.as_completed([pool.submit(_drive_unit, *unit) for unit in work]):
                for line in fut.result():
                    finish(line)

    order = {(key, spec.key): (a, k) for a, key in enumerate(keys) for k, spec in enumerate(plan)}
    lines = read_episodes(path)
    lines.sort(key=lambda ln: (order.get(_key(ln), (len(keys), 0)), _key(ln)))
    with atomic_path(path) as tmp:
        tmp.write_text("".join(json.dumps(line) + "\n" for line in lines))
    seconds = time.perf_counter() - start
    summary = {"out": str(path), "agents": len(keys), "episodes": len(lines), "driven": driven,
               "seconds": round(seconds, 2)}
    print(f"drive: {driven} episodes driven in {seconds:.1f} s ({len(lines)} in {path}, {len(keys)} agents x "
          f"{len(plan)} episodes; {batch} side by side in {n} process{'es' if n > 1 else ''})")
    return summary
