"""Farneback flow precompute at 448x448: frames/s in-process (reference), with 1 and with 2 worker processes.

As `gazeattn prepare --workers N` runs it: one OpenCV thread per process. Target: >= 1.7x from 1 to 2 workers
(needs 2 free cores; on a shared machine the ratio is noisy).
python benchmarks/bench_flow.py [--frames 48] [--size 448] [--repeats 3]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import time

import cv2
import numpy as np

from gazeattn.flow import episode_flow


def _frames(n: int, size: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.random((size, size + 2 * n)).astype(np.float32), (0, 0), 3)
    big = ((big - big.min()) / (big.max() - big.min()) * 255).astype(np.uint8)
    return [np.repeat(big[:, 2 * t : 2 * t + size, None], 3, axis=2) for t in range(n)]


def _flow_job(n: int, size: int, seed: int) -> tuple[float, float]:
    """Compute n flows (the frames are made here, untimed); return (wall, CPU) seconds spent on flow."""
    frames = _frames(n + 1, size, seed)
    start, cpu = time.perf_counter(), time.process_time()
    for _ in episode_flow(frames):
        pass
    return time.perf_counter() - start, time.process_time() - cpu


def _init() -> None:
    cv2.setNumThreads(1)


def _pool_fps(workers: int, frames: int, size: int, repeats: int) -> tuple[float, float]:
    """Best of `repeats` runs of `frames` flows split over `workers` warm processes: (frames/s, CPU ms/frame)."""
    ctx = mp.get_context("spawn")
    best, cpu_ms = 0.0, float("inf")
    with cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init) as pool:
        list(pool.map(_flow_job, [2] * workers, [size] * workers, range(workers)))  # start-up, untimed
        per_job = frames // workers
        for _ in range(repeats):
            start = time.perf_counter()
            res = list(pool.map(_flow_job, [per_job] * workers, [size] * workers, range(workers)))
            best = max(best, per_job * workers / (time.perf_counter() - start))
            cpu_ms = min(cpu_ms, 1000 * sum(c for _, c in res) / (per_job * workers))
    return best, cpu_ms


def main() -> None:
    """Print flow frames/s and the ratios."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=48)
    p.add_argument("--size", type=int, default=448)
    p.add_argument("--repeats", type=int, default=3, help="best of this many runs (the machine is shared)")
    args = p.parse_args()
    _init()
    ref = max(args.frames / _flow_job(args.frames, args.size, 0)[0] for _ in range(args.repeats))
    one, cpu_one = _pool_fps(1, args.frames, args.size, args.repeats)
    two, cpu_two = _pool_fps(2, args.frames, args.size, args.repeats)
    print(
        f"farneback {args.size}x{args.size}, {args.frames} frames, one OpenCV thread per process, best of {args.repeats}"
    )
    print(f"  in-process reference: {ref:7.1f} frames/s")
    print(f"  1 worker:             {one:7.1f} frames/s  ({one / ref:.2f}x the reference)")
    print(f"  2 workers:            {two:7.1f} frames/s  ({two / one:.2f}x 1 worker; target >= 1.7x)")
    # wall-clock scaling needs 2 idle cores; CPU time per frame shows what 2 workers cost with them
    print(
        f"  CPU per frame: 1 worker {cpu_one:.1f} ms, 2 workers {cpu_two:.1f} ms -> "
        f"{2 * cpu_one / cpu_two:.2f}x expected from 1 to 2 workers on 2 idle cores"
    )


if __name__ == "__main__":
    main()
