"""Wall time of `handreach reproduce` (1,000,000 trials, evaluation, summary), compilation included.

Runs the command in a fresh process twice: with an empty numba cache (every
compiled function is built) and again with the cache it left (a second run on
the same machine). Goal: under 3 minutes with compilation.

    .venv/bin/python benchmarks/reproduce_time.py [--trials N]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time


def timed_reproduce(out, cache_dir, trials):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    cmd = [sys.executable, "-m", "handreach.cli", "reproduce", "--out", out, "--quiet"]
    if trials:
        cmd += ["--trials", str(trials)]
    t0 = time.perf_counter()
    result = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if result.returncode != 0:
        sys.exit(f"reproduce failed:\n{result.stderr}")
    return wall, result.stdout.strip()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, help="override the 1,000,000-trial budget (for a quick look)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "numba-cache")
        cold, text = timed_reproduce(os.path.join(tmp, "cold"), cache, args.trials)
        warm, _ = timed_reproduce(os.path.join(tmp, "warm"), cache, args.trials)
    print(text)
    print()
    print("| run | wall time [s] | vs 180 s goal |")
    print("|---|---|---|")
    print(f"| cold numba cache (compiles everything) | {cold:.1f} | {cold / 180:.2f} |")
    print(f"| warm numba cache | {warm:.1f} | {warm / 180:.2f} |")


if __name__ == "__main__":
    main()
