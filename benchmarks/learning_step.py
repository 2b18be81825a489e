"""Microseconds per learning step: the compiled trial loop against the plain-numpy
oracle (handreach.reference), in the same run, on one thread.

A learning step is one call of the step rule: observe, forward pass, TS training
of the previous step, exploration, torque, RK4, outcome (and terminal training).
The compiled figure is ``core.learner.run_trials`` over whole trials, so it
includes choosing starts and targets and the curriculum, amortised per step.
Goal (issue 2): <= 1.5 us per learning step on one core.

Also reported: the first call in a fresh process, with numba's on-disk cache as
it is (normally warm: loading only) and with an empty cache directory (a full
compile).

    .venv/bin/python benchmarks/learning_step.py [--trials 100000] [--oracle-steps 3000] [--no-first-call]
"""
from __future__ import annotations

import os

# One thread everywhere, set before numba or numpy load.
for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

from handreach import reference  # noqa: E402
from handreach.config import Config  # noqa: E402
from handreach.core import arm as arm_core  # noqa: E402
from handreach.core import learner, network, task  # noqa: E402
from handreach.core import rng as rng_core  # noqa: E402

FIRST_CALL = """
import os, time
t0 = time.perf_counter()
import numpy as np
from handreach.config import Config
from handreach.core import learner, network, rng as rng_core
cfg = Config(); hp, p = cfg.task_params(), cfg.arm_params()
rng = rng_core.seed_state(0)
t1 = time.perf_counter()
w_in, w_out = network.init_weights(65, cfg.learner.hidden, cfg.learner.init_range, rng)
ls = learner.initial_learner_state(cfg.learner.n_max_start, cfg.curriculum.radius_start)
learner.run_trials(1, w_in, w_out, ls, rng, hp, p, np.zeros(learner.N_STATS))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def first_call(cache_dir: str | None) -> tuple[float, float]:
    """(import seconds, first run_trials call seconds) in a fresh interpreter."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1])


def fresh_learner(cfg: Config, seed: int):
    rng = rng_core.seed_state(seed)
    w_in, w_out = network.init_weights(65, cfg.learner.hidden, cfg.learner.init_range, rng)
    ls = learner.initial_learner_state(cfg.learner.n_max_start, cfg.curriculum.radius_start)
    return w_in, w_out, ls, rng


def time_compiled(cfg: Config, trials: int, chunks: int = 5):
    """us per step of run_trials, per chunk of trials (learning goes on across chunks)."""
    hp, p = cfg.task_params(), cfg.arm_params()
    w_in, w_out, ls, rng = fresh_learner(cfg, seed=0)
    learner.run_trials(1, w_in, w_out, ls, rng, hp, p, np.zeros(learner.N_STATS))  # compiled / loaded
    per_chunk = []
    total_steps, total_wall, total_cpu = 0.0, 0.0, 0.0
    for _ in range(chunks):
        stats = np.zeros(learner.N_STATS)
        t0, c0 = time.perf_counter(), time.thread_time()
        learner.run_trials(trials // chunks, w_in, w_out, ls, rng, hp, p, stats)
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        steps = stats[learner.S_STEPS]
        per_chunk.append(1e6 * cpu / steps)
        total_steps += steps
        total_wall += wall
        total_cpu += cpu
    return total_steps, total_wall, total_cpu, per_chunk, (w_in, w_out, ls)


def time_oracle(cfg: Config, n_steps: int, learned):
    """us per step of reference.learning_step on the same task (starts, targets, curriculum from the core)."""
    hp, p = cfg.task_params(), cfg.arm_params()
    w_in, w_out, ls = (a.copy() for a in learned)
    rng = rng_core.seed_state(1)
    draws = np.random.default_rng(1)
    memory = reference.Memory()
    state = np.zeros(4)
    steps_done = 0
    t0, c0 = time.perf_counter(), time.thread_time()
    while steps_done < n_steps:
        learner.choose_trial(ls, rng, hp, p)
        th1, th2 = arm_core.joint_angles(ls[learner.START_X], ls[learner.START_Y], p)
        state[:] = th1, th2, 0.0, 0.0
        memory.clear()
        outcome, steps = task.TIMEOUT, 0
        for _ in range(hp.max_steps):
            u1, u2 = draws.random(2)
            result, _ = reference.learning_step(state, ls[learner.TARGET_X], ls[learner.TARGET_Y], u1, u2,
                                                w_in, w_out, ls, hp, p, memory)
            steps += 1
            if result != task.CONTINUE:
                outcome = result
                break
        learner.finish_trial(outcome, steps, ls, hp)
        steps_done += steps
    return steps_done, time.perf_counter() - t0, time.thread_time() - c0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100_000, help="trials of the compiled loop (default 100000)")
    parser.add_argument("--oracle-steps", type=int, default=3000, help="learning steps of the numpy oracle (default 3000)")
    parser.add_argument("--no-first-call", action="store_true", help="skip the fresh-process first-call timings")
    args = parser.parse_args(argv)
    cfg = Config()

    print(f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs; python {platform.python_version()}, "
          f"numpy {np.__version__}, numba {numba.__version__}; NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}")
    print(f"config: defaults (dt {cfg.task.dt} s, max {cfg.max_steps} steps per trial, {cfg.learner.hidden} hidden)")

    if not args.no_first_call:
        imp, warm = first_call(None)
        with tempfile.TemporaryDirectory() as empty:
            _, cold = first_call(empty)
        print(f"first call in a fresh process: import {imp:.2f} s; run_trials(1) {warm:.2f} s with the cache as it is, "
              f"{cold:.2f} s with an empty cache (full compile)")

    steps_c, wall_c, cpu_c, chunks, learned = time_compiled(cfg, args.trials)
    steps_o, wall_o, cpu_o = time_oracle(cfg, args.oracle_steps, learned)
    us_c, us_o = 1e6 * cpu_c / steps_c, 1e6 * cpu_o / steps_o
    print()
    print("us/step from this thread's CPU time (wall-clock in brackets; they differ when the machine is busy)")
    print(f"{'implementation':<34}{'steps':>10}{'CPU s':>8}{'us/step':>10}{'(wall)':>10}{'vs compiled':>13}")
    print(f"{'compiled core.learner.run_trials':<34}{steps_c:>10.0f}{cpu_c:>8.2f}{us_c:>10.3f}"
          f"{1e6 * wall_c / steps_c:>10.3f}{1.0:>12.1f}x")
    print(f"{'numpy reference.learning_step':<34}{steps_o:>10.0f}{cpu_o:>8.2f}{us_o:>10.1f}"
          f"{1e6 * wall_o / steps_o:>10.1f}{us_o / us_c:>12.0f}x")
    print()
    print("compiled us/step (CPU) per fifth of the run:", ", ".join(f"{c:.3f}" for c in chunks),
          f"(best {min(chunks):.3f})")
    print(f"goal <= 1.5 us/step: {'met' if us_c <= 1.5 else 'NOT met'} ({us_c:.3f} us/step CPU over the whole run)")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
