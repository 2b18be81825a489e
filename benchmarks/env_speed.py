"""Environment steps per second: HandReach-v0 (single, vectorised) against
Gymnasium's MuJoCo Reacher-v5, all in the same run.

Random actions are drawn before timing; an ended episode is reset (single envs)
or autoreset (vector envs) inside the timed loop, as in training. Ratios are
against Reacher-v5 made with ``gymnasium.make``.

    .venv/bin/python benchmarks/env_speed.py [--seconds 2] [--arms 64]
"""
from __future__ import annotations

import argparse
import platform
import time

import gymnasium
import numpy as np

import handreach  # noqa: F401  (registers HandReach-v0)
from handreach.rl import HandReachEnv


def time_single(env, seconds, seed=0):
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, size=(100_000,) + low.shape).astype(env.action_space.dtype)
    env.reset(seed=seed)
    for a in actions[:200]:   # warm-up (compiled code loaded, caches filled)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in actions[steps % 90_000: steps % 90_000 + 1000]:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        steps += 1000
    return steps / (time.perf_counter() - t0)


def time_vector(envs, seconds, seed=0):
    rng = np.random.default_rng(seed)
    space = envs.single_action_space
    actions = rng.uniform(space.low, space.high, size=(1000, envs.num_envs) + space.shape).astype(space.dtype)
    envs.reset(seed=seed)
    for a in actions[:20]:
        envs.step(a)
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in actions[:100]:
            envs.step(a)
        steps += 100 * envs.num_envs
    return steps / (time.perf_counter() - t0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="timed seconds per row")
    parser.add_argument("--arms", type=int, default=64, help="environments in the vector rows")
    parser.add_argument("--repeats", type=int, default=3, help="timings per row; the best is reported")
    args = parser.parse_args(argv)
    n = args.arms
    rows = [
        ("Reacher-v5, gymnasium.make", lambda: time_single(gymnasium.make("Reacher-v5"), args.seconds)),
        (f"Reacher-v5, SyncVectorEnv x {n}", lambda: time_vector(
            gymnasium.make_vec("Reacher-v5", num_envs=n, vectorization_mode="sync"), args.seconds)),
        ("HandReach-v0, gymnasium.make", lambda: time_single(gymnasium.make("HandReach-v0"), args.seconds)),
        ("HandReach-v0, unwrapped HandReachEnv", lambda: time_single(HandReachEnv(), args.seconds)),
        (f"HandReach-v0, SyncVectorEnv x {n}", lambda: time_vector(
            gymnasium.make_vec("HandReach-v0", num_envs=n, vectorization_mode="sync"), args.seconds)),
        (f"HandReach-v0, HandReachVectorEnv x {n} (make_vec)", lambda: time_vector(
            gymnasium.make_vec("HandReach-v0", num_envs=n), args.seconds)),
    ]
    # The best of a few timings: other work on a shared machine only ever slows a run down.
    results = [(name, max(fn() for _ in range(args.repeats))) for name, fn in rows]
    base = results[0][1]
    print(f"# env steps per second, random actions, best of {args.repeats} x {args.seconds:g} s per row; "
          f"{platform.machine()}, Python {platform.python_version()}, gymnasium {gymnasium.__version__}")
    print(f"| {'environment':<48} | {'steps/s':>12} | {'vs Reacher-v5':>13} |")
    print(f"|{'-' * 50}|{'-' * 13}:|{'-' * 14}:|")
    for name, rate in results:
        print(f"| {name:<48} | {rate:>12,.0f} | {rate / base:>12.2f}x |")
    frame_ms = min(time_frames(args.seconds) for _ in range(args.repeats))
    print(f"HandReach-v0 render_mode='rgb_array': {frame_ms:.2f} ms a frame (best of {args.repeats})")


def time_frames(seconds):
    """Milliseconds per ``render()`` frame, the arm moving."""
    env = gymnasium.make("HandReach-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frames = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
        env.render()
        frames += 1
    return 1000 * (time.perf_counter() - t0) / frames


if __name__ == "__main__":
    main()
