"""Microseconds per learning step of two source trees, paired: is a change slower?

Two warm worker processes, one per tree (``--before``, ``--after``: folders holding
``src/handreach``), learn the default config from the same seed, in turns of
``--trials`` trials, the order swapped every pair, each turn timed by the worker's
own thread CPU time. When both trees give the default run bit for bit, every pair
does the same steps (checked), so the two turns of a pair differ only by the code
and by the load of the moment, which both turns share: on a shared machine this
resolves a difference of about 1 %, where the ratios of separate
``learning_step.py`` runs spread over +-10 %.

    .venv/bin/python benchmarks/learning_step_ab.py --before DIR --after DIR [--pairs 60] [--trials 3000]

Make a tree of a commit with ``git archive COMMIT src | tar -x -C DIR``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy import stats

WORKER = """
import os, sys, time
import numpy as np
from handreach.config import Config
from handreach.core import learner
try:
    from handreach.learning.training import fresh_checkpoint
except ImportError:   # a tree from before the package's layer folders
    from handreach.training import fresh_checkpoint
config = Config()
params, p = config.params(), config.arm_params()
ck = fresh_checkpoint(config)
w_in, w_out, ls, rng = ck.w_in.copy(), ck.w_out.copy(), ck.learner_state.copy(), ck.rng_state.copy()
stats = np.zeros(learner.N_STATS)
learner.run_trials(10, w_in, w_out, ls, rng, params, p, stats)   # compile or load the cache first
print("ready", flush=True)
for line in sys.stdin:
    steps = ls[learner.STEPS]
    t0 = time.thread_time()
    learner.run_trials(int(line), w_in, w_out, ls, rng, params, p, stats)
    t = time.thread_time() - t0
    print(1e6 * t / (ls[learner.STEPS] - steps), int(ls[learner.STEPS] - steps), flush=True)
"""


def start(tree: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    worker = subprocess.Popen([sys.executable, "-c", WORKER], cwd=tree, env=env, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    if worker.stdout.readline().strip() != "ready":
        raise SystemExit(f"{tree}: the worker did not start (is src/handreach there?)")
    return worker


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="tree of the baseline (holds src/handreach)")
    parser.add_argument("--after", type=Path, required=True, help="tree of the change")
    parser.add_argument("--pairs", type=int, default=60, help="pairs of turns (default 60)")
    parser.add_argument("--trials", type=int, default=3000, help="trials per turn (default 3000)")
    args = parser.parse_args()
    workers = {"before": start(args.before.resolve()), "after": start(args.after.resolve())}
    times = {name: [] for name in workers}
    steps = {name: [] for name in workers}
    for i in range(args.pairs):
        for name in ("before", "after") if i % 2 == 0 else ("after", "before"):
            workers[name].stdin.write(f"{args.trials}\n")
            workers[name].stdin.flush()
            us, n = workers[name].stdout.readline().split()
            times[name].append(float(us))
            steps[name].append(int(n))
    for worker in workers.values():
        worker.stdin.close()
        worker.wait()
    if steps["before"] != steps["after"]:
        raise SystemExit("the trees learn differently (other steps per turn): the pairs are not the same work")
    before, after = np.array(times["before"]), np.array(times["after"])
    log_ratio = np.log(after / before)
    ci = stats.bootstrap((log_ratio,), np.mean, n_resamples=10_000, random_state=0).confidence_interval
    print(f"{args.pairs} pairs of {args.trials} trials, {sum(steps['before']):,} steps each side, one thread; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"us/step median: before {np.median(before):.4f}, after {np.median(after):.4f}")
    print(f"after / before, geometric mean over pairs: {np.exp(log_ratio.mean()):.4f} "
          f"(95 % bootstrap CI {np.exp(ci.low):.4f}..{np.exp(ci.high):.4f}); median {np.median(after / before):.4f}; "
          f"Wilcoxon signed-rank p = {stats.wilcoxon(after, before).pvalue:.3g}")


if __name__ == "__main__":
    main()
