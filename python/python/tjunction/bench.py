"""``python -m tjunction.bench``: steps per second from Python.

Prints the vector environment's env steps/s (IDM social cars, random ego
actions) at N = 1, 64 and 1024 worlds, the single environment's steps/s,
the PettingZoo environment's agent-steps/s, the Python layer's overhead per
vector step as a share of the Rust step (the same steps taken inside one
Rust call, timed in Rust), and last the line
``py_vector_steps_per_s: N`` (N = 1024). Random actions are drawn up front
(a block of them, reused) so the figure is the environment's, not numpy's
generator's. One thread: the environments are single-threaded.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import tjunction


def _timed(fn, min_s: float) -> tuple[int, float]:
    """Runs ``fn()`` (which returns steps done) until ``min_s`` have passed."""
    fn()  # warm up
    steps, t0 = 0, time.perf_counter()
    while True:
        steps += fn()
        dt = time.perf_counter() - t0
        if dt >= min_s:
            return steps, dt


def bench_vector(n: int, min_s: float) -> float:
    env = tjunction.TJunctionVectorEnv(num_envs=n)
    env.reset(seed=0)
    block = np.random.default_rng(0).integers(0, 3, size=(64, n), dtype=np.int64)

    def run():
        for a in block:
            env.step(a)
        return len(block) * n

    steps, dt = _timed(run, min_s)
    return steps / dt


def python_overhead(n: int, min_s: float) -> tuple[float, float]:
    """The Python layer's cost per step of a vector env of ``n`` worlds:
    the same block of steps taken through ``TJunctionVectorEnv.step`` (one
    call per step, its checks, the gymnasium tuple) and inside one Rust call
    (``step_block``, timed in Rust), alternately on one environment so both
    see the same worlds. Returns (µs per step in Rust, overhead as a
    fraction of it)."""
    env = tjunction.TJunctionVectorEnv(num_envs=n)
    env.reset(seed=0)
    block = np.random.default_rng(1).integers(0, 3, size=(64, n), dtype=np.int64)
    py_s, rust_s, steps = 0.0, 0.0, 0
    t_end = time.perf_counter() + 2 * min_s
    env._core.step_block(block)  # warm up
    while time.perf_counter() < t_end:
        t0 = time.perf_counter()
        for a in block:
            env.step(a)
        py_s += time.perf_counter() - t0
        rust_s += env._core.step_block(block)
        steps += len(block)
    return rust_s / steps * 1e6, (py_s - rust_s) / rust_s


def bench_single(min_s: float) -> float:
    env = tjunction.TJunctionEnv()
    env.reset(seed=0)
    block = np.random.default_rng(0).integers(0, 3, size=4096).tolist()

    def run():
        for a in block:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return len(block)

    steps, dt = _timed(run, min_s)
    return steps / dt


def bench_parallel(min_s: float) -> tuple[float, float]:
    env = tjunction.parallel_env()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    block = rng.integers(0, 3, size=4096).tolist()
    counts = {"agent_steps": 0}

    def run():
        steps = 0
        for i, a in enumerate(block):
            if not env.agents:
                env.reset()
            actions = {agent: block[(i + j) % len(block)] for j, agent in enumerate(env.agents)}
            counts["agent_steps"] += len(actions)
            env.step(actions)
            steps += 1
        return steps

    counts["agent_steps"] = 0
    steps, dt = _timed(run, min_s)
    # The warm-up's agent steps are counted too: rescale by the timed share.
    agent_steps = counts["agent_steps"] * steps / (steps + len(block))
    return steps / dt, agent_steps / dt


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m tjunction.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=2.0, help="time per measurement (default 2)")
    args = p.parse_args(argv)
    print("tjunction", tjunction.__version__, "- steps/s from Python, one thread, IDM social cars, random ego actions")
    vec = {}
    for n in (1, 64, 1024):
        vec[n] = bench_vector(n, args.seconds)
        print(f"vector env  N={n:<5} {vec[n]:>12,.0f} env steps/s")
    single = bench_single(args.seconds)
    print(f"single env           {single:>12,.0f} steps/s")
    steps, agent_steps = bench_parallel(args.seconds)
    print(f"pettingzoo env       {agent_steps:>12,.0f} agent-steps/s ({steps:,.0f} env steps/s)")
    for n in (1, 64, 1024):
        rust_us, over = python_overhead(n, args.seconds / 2)
        print(f"python overhead N={n:<5} {100 * over:>6.1f}% of the Rust step ({rust_us:,.1f} µs per step in Rust)")
    print(f"py_vector_steps_per_s: {vec[1024]:.0f}")


if __name__ == "__main__":
    main()
