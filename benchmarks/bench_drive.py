"""Speed of gazeattn/Drive-v0 (one core): environment steps/s with the CoRL2017 camera rendering every step.

An env step simulates 0.1 s (world, traffic, infractions) and renders `rgb` at 200x88 and `rgb_hires` at
256x112 (the demo's CIL camera). CPU time is shared and noisy, so each figure is also printed as a ratio
against the plain reference run in the same process: the same renderer calls (both cameras) on the same
frames, without the simulation. The ratio is the share of an env step that is the renderer's own work.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from gazeattn.synthetic.env import DriveEnv

STEPS = 200


def drive(env: DriveEnv, seed: int, steps: int, record: bool = False) -> tuple[float, list]:
    """Steps per second of the expert driving `steps` steps (restarting at episode ends); the frames if record."""
    obs, info = env.reset(seed=seed, options={"pair": 0})
    frames = []
    start = time.perf_counter()
    for k in range(steps):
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


def main() -> None:
    cv2.setNumThreads(1)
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


if __name__ == "__main__":
    main()
