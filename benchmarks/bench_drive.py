"""Speed of gazeattn/Drive-v0 (one core): environment steps/s with the CoRL2017 camera rendering every step,
and agent steps/s: a 1/8-width CIL in the loop, and the same with the demo gaze model in the loop.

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

`python benchmarks/bench_drive.py [--gaze lightning_logs/demo/gaze/intention]`
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
import torch

from gazeattn.driving.attention import OnlineAttention, OnlineClips
from gazeattn.driving.checkpoint_agent import CheckpointAgent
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaze", help="a trained gaze run folder (default: the demo's sizes, random weights)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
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
