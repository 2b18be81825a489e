"""Microseconds per learning step: the compiled trial loop against a minimal
numba loop of the same step (the speed reference) and the plain-numpy oracle
(handreach.model.reference), in the same run, on one thread.

A learning step is one call of the step rule: observe, forward pass, TS training
of the previous step, exploration, torque, RK4, outcome (and terminal training).
The compiled figure is ``core.learner.run_trials`` over whole trials, so it
includes choosing starts and targets and the curriculum, amortised per step.

Speed reference: a ~150-line numba loop of the same step (dense
network, fastmath) kept outside the project; its path is ``--reference``
(default: the team's shared copy beside the repository). Both loops learn from
fresh weights for the same number of trials, in alternating rounds, timed by
this thread's CPU time; the ratio is handreach's us/step over the reference's.
Goal: <= 1.0x, without fastmath and with the default run unchanged bit for bit.

Also reported: the first call in a fresh process, with numba's on-disk cache as
it is (normally warm: loading only) and with an empty cache directory (a full
compile).

    .venv/bin/python benchmarks/learning_step.py [--trials 20000] [--rounds 5] [--reference PATH]
                                                 [--oracle-steps 3000] [--no-first-call]
"""
from __future__ import annotations

import os

# One thread everywhere, set before numba or numpy load.
for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

from handreach.model import reference  # noqa: E402
from handreach.config import Config  # noqa: E402
from handreach.core import arm as arm_core  # noqa: E402
from handreach.core import learner, network, task  # noqa: E402
from handreach.core import rng as rng_core  # noqa: E402

# The speed reference lives outside the project (it is not the project's code).
from machine import DEFAULT_REFERENCE, cpu_name  # noqa: E402

FIRST_CALL = """
import os, time
t0 = time.perf_counter()
import numpy as np
from handreach.config import Config
from handreach.core import learner, network, rng as rng_core
cfg = Config(); hp, p = cfg.params(), cfg.arm_params()
rng = rng_core.seed_state(0)
t1 = time.perf_counter()
w_in, w_out = network.init_weights(65, cfg.learner.hidden, cfg.learner.init_range, rng)
ls = learner.initial_learner_state(cfg.learner.n_max_start, cfg.curriculum.radius_start)
learner.run_trials(1, w_in, w_out, ls, rng, hp, p, np.zeros(learner.N_STATS))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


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


def load_reference(path: Path):
    """The minimal numba loop as a module, or None when the file is absent."""
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location("minimal_loop", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # numba's cache finds the module of its functions by name
    spec.loader.exec_module(module)
    return module


def run_compiled(cfg: Config, trials: int, seed: int):
    """(steps, CPU s, learned state) of run_trials over ``trials`` fresh trials."""
    hp, p = cfg.params(), cfg.arm_params()
    w_in, w_out, ls, rng = fresh_learner(cfg, seed)
    stats = np.zeros(learner.N_STATS)
    c0 = time.thread_time()
    learner.run_trials(trials, w_in, w_out, ls, rng, hp, p, stats)
    return stats[learner.S_STEPS], time.thread_time() - c0, (w_in, w_out, ls)


def run_reference(module, trials: int, seed: int):
    """(steps, CPU s) of the reference loop over ``trials`` fresh trials, its own
    example settings (printed actor rule, lr 0.5, zeta 1, A0 1, growth 1.05)."""
    c0 = time.thread_time()
    steps = module.train(trials, seed, 1.0, 1.0, 0.5, 500, 0.02, 1.0, 0, 1.05)[0]
    return float(steps), time.thread_time() - c0


def time_against_reference(cfg: Config, module, trials: int, rounds: int):
    """Alternating rounds; per round us/step of each and their ratio."""
    hp, p = cfg.params(), cfg.arm_params()
    w_in, w_out, ls, rng = fresh_learner(cfg, seed=0)
    learner.run_trials(1, w_in, w_out, ls, rng, hp, p, np.zeros(learner.N_STATS))  # compiled / loaded
    if module is not None:
        run_reference(module, 1, 0)
    rows, learned = [], None
    for r in range(rounds):
        steps_c, cpu_c, learned = run_compiled(cfg, trials, seed=r)
        row = dict(steps_c=steps_c, cpu_c=cpu_c, us_c=1e6 * cpu_c / steps_c)
        if module is not None:
            steps_r, cpu_r = run_reference(module, trials, seed=r + 1)
            row.update(steps_r=steps_r, cpu_r=cpu_r, us_r=1e6 * cpu_r / steps_r)
            row["ratio"] = row["us_c"] / row["us_r"]
        rows.append(row)
    return rows, learned


def time_oracle(cfg: Config, n_steps: int, learned):
    """us per step of reference.learning_step on the same task (starts, targets, curriculum from the core)."""
    hp, p = cfg.params(), cfg.arm_params()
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
        for _ in range(hp.task.max_steps):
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
    parser.add_argument("--trials", type=int, default=20_000, help="trials per round of each loop (default 20000)")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    parser.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE,
                        help="path of the minimal numba loop (speed reference)")
    parser.add_argument("--oracle-steps", type=int, default=3000,
                        help="learning steps of the numpy oracle (default 3000; 0 skips it)")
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

    module = load_reference(args.reference)
    if module is None:
        print(f"speed reference not found at {args.reference}: skipping the ratio (pass --reference PATH)")
    rows, learned = time_against_reference(cfg, module, args.trials, args.rounds)
    print()
    print(f"us/step from this thread's CPU time, {args.trials} fresh trials per round and loop")
    header = f"{'round':>5}{'handreach steps':>17}{'us/step':>9}"
    if module is not None:
        header += f"{'reference steps':>17}{'us/step':>9}{'ratio':>8}"
    print(header)
    for r, row in enumerate(rows):
        line = f"{r:>5}{row['steps_c']:>17.0f}{row['us_c']:>9.3f}"
        if module is not None:
            line += f"{row['steps_r']:>17.0f}{row['us_r']:>9.3f}{row['ratio']:>7.3f}x"
        print(line)
    us_c = 1e6 * sum(r["cpu_c"] for r in rows) / sum(r["steps_c"] for r in rows)
    print(f"handreach core.learner.run_trials: {us_c:.3f} us/step over all rounds")
    if module is not None:
        us_r = 1e6 * sum(r["cpu_r"] for r in rows) / sum(r["steps_r"] for r in rows)
        ratios = sorted(r["ratio"] for r in rows)
        median = ratios[len(ratios) // 2]
        best = min(r["us_c"] for r in rows) / min(r["us_r"] for r in rows)
        print(f"reference minimal loop (fastmath): {us_r:.3f} us/step over all rounds")
        print(f"ratio handreach / reference: {us_c / us_r:.3f}x over all rounds, median of rounds {median:.3f}x "
              f"(range {ratios[0]:.3f}-{ratios[-1]:.3f}), fastest round against fastest round {best:.3f}x "
              f"(the least disturbed by other load); goal <= 1.0x: {'met' if median <= 1.0 else 'NOT met'} (median)")

    if args.oracle_steps > 0:
        steps_o, wall_o, cpu_o = time_oracle(cfg, args.oracle_steps, learned)
        us_o = 1e6 * cpu_o / steps_o
        print(f"numpy reference.learning_step (the test oracle): {us_o:.1f} us/step over {steps_o:.0f} steps, "
              f"{us_o / us_c:.0f}x the compiled loop")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
