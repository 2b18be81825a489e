"""Time per evaluated pair: ``handreach evaluate``'s compiled path against the old per-pair
Python path, in the same run, on the same policy and pairs.

Old: commit BASELINE_COMMIT's ``evaluate_policy`` with its ``metrics.py`` (scipy bell fit,
find_peaks) read with ``git show``, reaching with ``Policy.reach`` (its Python kinematics),
7 metrics per reach. New: ``evaluation.evaluate_learned`` (rollout, kinematics and all 17
metrics in one compiled loop). Compilation is excluded (both paths are warmed up on a few
pairs first) and reported apart. The old metrics are checked to equal the new ones.

    .venv/bin/python benchmarks/evaluate_speed.py [--pairs 2000] [--run RUN] [--trials 100000]

Without --run it trains a run of --trials trials (seed 1) in a temporary folder first.
Needs git and the repository's history.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import numba
import numpy as np

import handreach
from handreach.analysis import evaluation
from handreach.config import Config
from handreach.learning.policy import Policy
from handreach.learning.training import train

BASELINE_COMMIT = "0135fe989bbcfe00a8b576de87af613e4a9775fc"   # the last commit before the compiled metrics
REPO = Path(__file__).resolve().parents[1]


def old_module(path: str, name: str, **replace) -> types.ModuleType:
    """A module from ``path`` at BASELINE_COMMIT, inside the handreach package (for its relative
    imports), with the globals in ``replace`` swapped in after it is loaded."""
    source = subprocess.run(["git", "show", f"{BASELINE_COMMIT}:{path}"], cwd=REPO, check=True,
                            capture_output=True, text=True).stdout
    module = types.ModuleType(f"handreach._baseline_{name}")
    module.__package__ = "handreach"
    exec(compile(source, f"{BASELINE_COMMIT[:7]}:{path}", "exec"), module.__dict__)
    module.__dict__.update(replace)
    return module


def per_pair(function, pairs, repeats: int) -> tuple[float, float]:
    """Best of ``repeats`` (CPU time, wall time) of function(pairs), per pair [s]. CPU time of
    this process counts less of what other programs on a shared machine do."""
    cpu = wall = math.inf
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        function(pairs)
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - t0)
    return cpu / len(pairs), wall / len(pairs)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=2000, help="random evaluation pairs (default 2000)")
    parser.add_argument("--run", help="a trained run folder (default: train one)")
    parser.add_argument("--trials", type=int, default=100_000, help="trials of the run trained without --run")
    parser.add_argument("--repeats", type=int, default=3, help="timings of each path; the best counts")
    parser.add_argument("--dt", type=float, default=0.01, help="evaluation step [s]")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        run = args.run
        if run is None:
            run = os.path.join(tmp, "run")
            config = Config().replace("training", trials=args.trials, seed=1, log_block=10_000)
            t0 = time.perf_counter()
            train(run, config, progress=False)
            print(f"# trained {args.trials:,} trials in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        policy = Policy.load(run)
        pairs = evaluation.random_pairs(policy.config, args.pairs, policy.config.evaluation.seed)

        old_metrics = old_module("src/handreach/metrics.py", "metrics")
        old_evaluation = old_module("src/handreach/evaluation.py", "evaluation", metrics=old_metrics)

        def old_path(p):
            return old_evaluation.evaluate_policy(policy.reach, p, args.dt)

        def new_path(p):
            return evaluation.evaluate_learned(policy, p, args.dt)

        t0 = time.perf_counter()
        new_path(pairs[:3])
        first_call = time.perf_counter() - t0
        old_path(pairs[:3])

        old_s = per_pair(old_path, pairs, args.repeats)
        new_s = per_pair(new_path, pairs, args.repeats)

        # The same numbers for the metrics both paths have.
        _, old_rows = old_path(pairs)
        _, new_rows = new_path(pairs)
        worst = 0.0
        for a, b in zip(old_rows, new_rows):
            assert a["outcome"] == b["outcome"] and a["n_peaks"] == b["n_peaks"]
            for key in old_metrics.METRIC_NAMES:
                if not (math.isnan(a[key]) and math.isnan(b[key])):
                    worst = max(worst, abs(a[key] - b[key]))
        steps = np.mean([r["time_s"] for r in new_rows]) / args.dt

    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, "
          f"load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__}, handreach {handreach.__version__}")
    print(f"# {args.pairs:,} random pairs at dt {args.dt} s, {steps:.1f} steps per reach on average; "
          f"best of {args.repeats}")
    print("| path | ms per pair (CPU / wall) | metrics per reach | 100,000 pairs (wall) |")
    print("|---|---|---|---|")
    print(f"| old ({BASELINE_COMMIT[:7]}: Policy.reach + scipy metrics) | {1e3 * old_s[0]:.3f} / "
          f"{1e3 * old_s[1]:.3f} | {len(old_metrics.METRIC_NAMES)} | {1e5 * old_s[1]:.0f} s |")
    print(f"| new (evaluate_learned, compiled) | {1e3 * new_s[0]:.3f} / {1e3 * new_s[1]:.3f} | "
          f"{len(evaluation.metrics.METRIC_NAMES)} | {1e5 * new_s[1]:.1f} s |")
    print(f"ratio old / new: {old_s[0] / new_s[0]:.1f}x CPU, {old_s[1] / new_s[1]:.1f}x wall (goal >= 10x); "
          f"first call of the new path (compile or cache load) {first_call:.1f} s; "
          f"largest |old - new| over the old metrics {worst:.1e}")


if __name__ == "__main__":
    main()
