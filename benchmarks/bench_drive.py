"""Speed of gazeattn/Drive-v0 (one core): env steps/s, agent steps/s, batched driving's episodes per CPU-second.

Environment steps/s with the CoRL2017 camera rendering every step, and agent steps/s: a 1/8-width CIL in the
loop, and the same with the demo gaze model in the loop.

An env step simulates 0.1 s (world, traffic, infractions) and renders `rgb` at 200x88 and `rgb_hires` at
256x112 (the demo's CIL camera). CPU time is shared and noisy, so each figure is also printed as a ratio
against the plain reference run in the same process: the same renderer calls (both cameras) on the same
frames, without the simulation. The ratio is the share of an env step that is the renderer's own work.

Agent steps: `CheckpointAgent.act` then the env step, the env driven by the expert's controls (the agent's are
computed and dropped), so the env does the same work as the bare run, measured beside it: its ratio to the bare
env step is what the agent costs. `raw`: a 1/8-width CIL (the demo's agents). `hard`: the same CIL with the demo
gaze model in the loop (IntentionBranched of the demo's sizes: 4 frames, 32 / 64 px, width 1/8; the clip, its
Farneback flow at 64 px with the demo cache's settings, the map, the hard mask). Random weights unless
`--gaze RUN` names a trained gaze run; the precision `gazeattn drive` uses here (bf16 autocast where native).

Batched driving: episodes per CPU-second of `gazeattn drive`'s two ways, in one run: one at a time
(`run_episode`, batch 1) and `--batch` episodes side by side (`run_batched`: one DriveVectorEnv, the agent and its
gaze model once per step on the slots' frames). The episodes: straight and one_turn in CoRL2017's four conditions,
`--episodes` per cell (the demo's drive has 1), driven to their natural end by the expert's controls while the
agent computes its own (dropped), so every way does the same env work and the same agent work. Each way is
measured `--rounds` times in turn (the best of each), and each ratio is against one at a time of the same run.
`torch default kernels` is one at a time as it ran before batched driving (no
`gazeattn.models.batch_invariant`): the price of the identity guarantee alone.

`python benchmarks/bench_drive.py [--gaze lightning_logs/demo/gaze/intention] [--batch 4 8 16] [--episodes 2] [--rounds 2]`
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
import torch

from gazeattn.driving.agents import ExpertAgent
from gazeattn.driving.attention import OnlineAttention, OnlineClips
from gazeattn.driving.checkpoint_agent import CheckpointAgent
from gazeattn.driving.runner import make_env, make_vector_env, run_batched, run_episode
from gazeattn.driving.suite import Suite
from gazeattn.models.cil import CIL
from gazeattn.models.dreyeve import IntentionBranched
from gazeattn.synthetic.env import DriveEnv
from gazeattn.tasks.predict_attention import AttentionPredictor

STEPS = 200
DEMO_GAZE = {"frames": 4, "coarse_size": 32, "full_size": 64, "crop_size": 32, "width": 0.125, "prior": True}
DEMO_FARNEBACK = {"pyr_scale": 0.5, "levels": 2, "winsize": 9, "iterations": 3, "poly_n": 5, "poly_sigma": 1.1,
                  "flags": 0}  # configs/demo/prepare.yaml


def drive(env: DriveEnv, seed: int, steps: int, record: bool = False, agent=None) -> tuple[float, list]:
    """Steps per second of the expert driving `steps` steps (restarting at episode ends); the frames if record;
    with `agent`, each step also runs the agent on the observation (its controls dropped)."""
    obs, info = env.reset(seed=seed, options={"pair": 0})
    if agent is not None:
        agent.reset()
    frames = []
    start = time.perf_counter()
    for k in range(steps):
        if agent is not None:
            agent.act(obs, info)
        obs, _, term, trunc, info = env.step(np.asarray(info["expert"], np.float32))
        if record:
            f = env.world.observe(env.dt)
            frames.append((env.camera.lo.pose(f.pos, f.yaw), env.world.dynamic_faces(env.camera.lo.far),
                           env.world.light_states()))
        if term or trunc:
            obs, info = env.reset(seed=seed + k + 1, options={"pair": 0})
    return steps / (time.perf_counter() - start), frames


def reference(env: DriveEnv, frames: list) -> float:
    """Frames per second of just the two renderer calls of each recorded frame."""
    rain = np.random.default_rng(0)
    start = time.perf_counter()
    for pose, dyn, states in frames:
        env.camera.lo.render(pose, dyn, states, rng=rain)
        env.camera.hi.render(pose, dyn, states, rng=rain)
    return len(frames) / (time.perf_counter() - start)


def agents(gaze_run: str | None) -> dict[str, CheckpointAgent]:
    """The benchmark's agents: a raw 1/8-width CIL and a hard one with the demo gaze model in the loop."""
    torch.manual_seed(0)
    if gaze_run:
        gaze = OnlineAttention.from_run(gaze_run)
    else:
        predictor = AttentionPredictor(IntentionBranched(**DEMO_GAZE), "untrained").eval()
        gaze = OnlineAttention(predictor, OnlineClips(4, 64, 32, 2.0, DEMO_FARNEBACK, 64.0))
    return {"raw": CheckpointAgent(CIL(width=0.125, dropout=0.0), "raw", "raw"),
            "hard": CheckpointAgent(CIL(width=0.125, dropout=0.0), "hard", "hard", attention=gaze)}


class ExpertDriven:
    """`agent`'s work at every step (its controls computed and dropped), the expert's controls driven."""

    def __init__(self, agent: CheckpointAgent) -> None:
        self.agent, self.expert, self.name = agent, ExpertAgent(), agent.name

    def reset(self, slot: int = 0) -> None:
        self.agent.reset(slot)

    def act(self, obs: dict, info: dict) -> np.ndarray:
        self.agent.act(obs, info)
        return self.expert.act(obs, info)

    def act_batch(self, obs: dict, infos: list, slots: list) -> np.ndarray:
        self.agent.act_batch(obs, infos, slots)
        return self.expert.act_batch(obs, infos, slots)


def episodes_per_cpu_second(agent: CheckpointAgent, plan: list, batch: int) -> tuple[float, int]:
    """Episodes per CPU-second (and steps driven) of `plan`, one at a time (batch 1) or `batch` side by side."""
    driver, steps = ExpertDriven(agent), 0
    start = time.process_time()
    if batch == 1:
        envs: dict = {}
        for spec in plan:
            key = (spec.town, spec.weather, spec.task)
            env = envs[key] = envs.get(key) or make_env(spec)
            steps += round(run_episode(env, spec, driver)["duration"] * env.cam.fps)
    else:
        venv = make_vector_env(batch, plan[0])
        steps = sum(round(r["duration"] * 10) for _, r in run_batched(venv, plan, driver))
    return len(plan) / (time.process_time() - start), steps


def default_kernels(agent: CheckpointAgent) -> CheckpointAgent:
    """The agent with torch's default kernels again (its nets without `batch_invariant`'s layer methods)."""
    nets = [agent.model] + ([agent.attention.predictor] if agent.attention is not None else [])
    for m in (m for net in nets for m in net.modules()):
        for name in ("_conv_forward", "forward", "_batch_invariant"):
            vars(m).pop(name, None)
    return agent


def batched(args: argparse.Namespace) -> None:
    """Episodes per CPU-second, batched against one at a time (see the module docstring)."""
    plan = Suite(tasks=["straight", "one_turn"], episodes=args.episodes).plan()
    for name in args.agents:
        agent, default = agents(args.gaze)[name], default_kernels(agents(args.gaze)[name])
        ways = {"one at a time": (agent, 1), **{f"batch {b}": (agent, b) for b in args.batch},
                "torch default kernels, one at a time": (default, 1)}
        for a in (agent, default):
            episodes_per_cpu_second(a, plan[:1], 1)  # warm-up
        best: dict[str, float] = {}
        for _ in range(args.rounds):  # each way in turn, `rounds` times: the best of each
            for way, (a, b) in ways.items():
                rate, steps = episodes_per_cpu_second(a, plan, b)
                best[way] = max(best.get(way, 0.0), rate)
        what = "1/8-width CIL" if name == "raw" else "1/8-width CIL + demo gaze model in the loop"
        print(f"batched {name} ({what}), {len(plan)} episodes ({steps} steps), one CPU thread, best of "
              f"{args.rounds}:")
        alone = best["one at a time"]
        for way, rate in best.items():
            print(f"  {way:37s} {rate:6.3f} episodes per CPU-second ({rate * steps / len(plan):5.1f} steps): "
                  f"{rate / alone:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaze", help="a trained gaze run folder (default: the demo's sizes, random weights)")
    parser.add_argument("--batch", type=int, nargs="+", default=[4, 8, 16], help="batch sizes to measure")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per cell of the batched comparison")
    parser.add_argument("--agents", nargs="+", default=["hard"], choices=["raw", "hard"],
                        help="agents of the batched comparison")
    parser.add_argument("--rounds", type=int, default=2, help="times each way of the batched comparison is measured")
    parser.add_argument("--only-batched", action="store_true", help="only the batched comparison")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    if not args.only_batched:
        steps(args)
    batched(args)


def steps(args: argparse.Namespace) -> None:
    """Env and agent steps per second (see the module docstring)."""
    for task, weather in (("navigation", "ClearNoon"), ("navigation_dynamic", "ClearNoon"),
                          ("navigation_dynamic", "SoftRainSunset")):
        env = DriveEnv(town="Town01", weather=weather, task=task)
        drive(env, 0, 20)  # warm-up
        rate, _ = drive(env, 0, STEPS)
        _, frames = drive(env, 0, STEPS, record=True)
        ref = reference(env, frames)
        print(f"env {task:18s} {weather:14s} ({env.vehicles:2d} vehicles, {env.pedestrians:2d} pedestrians): "
              f"{rate:6.1f} steps/s; {rate / ref:.2f}x the plain renderer calls ({ref:.1f} frames/s, "
              f"200x88 + 256x112)")
    env = DriveEnv(town="Town01", weather="ClearNoon", task="navigation")
    for name, agent in agents(args.gaze).items():
        drive(env, 0, 20, agent=agent)  # warm-up
        bare, _ = drive(env, 0, STEPS)
        rate, _ = drive(env, 0, STEPS, agent=agent)
        bare = max(bare, drive(env, 0, STEPS)[0])  # before and after: the faster of the two
        what = "1/8-width CIL" if name == "raw" else "1/8-width CIL + demo gaze model in the loop"
        print(f"agent {name:4s} ({what}): {rate:6.1f} steps/s; {rate / bare:.2f}x the bare env step "
              f"({bare:.1f} steps/s, navigation ClearNoon)")


if __name__ == "__main__":
    main()
