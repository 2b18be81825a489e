"""Sample efficiency: success rate against environment steps and wall time for
the paper's learner, Stable-Baselines3 PPO and SAC on the same task.

Every method is stopped at a few budgets and evaluated there on the same random
pairs (``handreach.analysis.evaluation.random_pairs`` with the evaluation seed, full start
range, from rest, no exploration, dt = task.eval_dt = 0.01 s). Wall time is the
cumulative training time only (evaluations excluded). Environment steps are
steps of dt = 0.02 s taken while learning (the paper's learner: its trial steps,
retries included).

    .venv/bin/python benchmarks/sample_efficiency.py [--trials 1000,3000,...] \\
        [--ppo-steps 20000,...] [--sac-steps 5000,...] [--pairs 200] [--json OUT]

Needs the sb3 extra (pip install 'handreach[sb3]'). The defaults take about
12 minutes on a 2-core CPU.
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from handreach.rl.baselines import evaluate_model, import_sb3, make_model, settings_for
from handreach.config import Config
from handreach.core import learner as learner_core
from handreach.analysis.evaluation import evaluate_policy, random_pairs
from handreach.runtime.files import atomic_write_text
from handreach.learning.policy import Policy
from handreach.learning.training import fresh_checkpoint


def budgets(text):
    values = [int(v) for v in text.split(",") if v.strip()]
    if values != sorted(values) or not values or values[0] < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected increasing whole numbers, comma-separated")
    return values


def paper_learner(config, trial_budgets, pairs):
    """The compiled TS learner (core.learner.run_trials) in chunks up to each trial budget."""
    ckpt = fresh_checkpoint(config)
    hp, p = config.params(), config.arm_params()
    stats = np.zeros(learner_core.N_STATS)
    learner_core.run_trials(0, ckpt.w_in, ckpt.w_out, ckpt.learner_state, ckpt.rng_state, hp, p, stats)  # compile
    rows, done, wall = [], 0, 0.0
    for budget in trial_budgets:
        t0 = time.perf_counter()
        learner_core.run_trials(budget - done, ckpt.w_in, ckpt.w_out, ckpt.learner_state, ckpt.rng_state,
                                hp, p, stats)
        wall += time.perf_counter() - t0
        done = budget
        policy = Policy(config, ckpt.w_in, ckpt.w_out)
        summary, _ = evaluate_policy(policy.reach, pairs, config.task.eval_dt)
        rows.append(dict(method="paper (TS actor-critic, 65-20-3)", trials=done, steps=ckpt.steps,
                         wall_seconds=wall, success_rate=summary["success_rate"],
                         penalty_rate=summary["penalty_rate"], timeout_rate=summary["timeout_rate"],
                         start_radius=float(ckpt.learner_state[learner_core.RADIUS])))
        print(_line(rows[-1]), flush=True)
    return rows


def sb3_method(algo, config, step_budgets, pairs, seed, start_radius=None):
    model = make_model(algo, config, seed, start_radius)
    rows, wall = [], 0.0
    for budget in step_budgets:
        t0 = time.perf_counter()
        model.learn(total_timesteps=max(1, budget - model.num_timesteps), reset_num_timesteps=False)
        wall += time.perf_counter() - t0
        summary = evaluate_model(model, config, pairs).summary
        radius = config.curriculum.radius_max if start_radius is None else start_radius
        rows.append(dict(method=f"SB3 {algo.upper()}" + ("" if start_radius is None else f", start radius {radius} m"),
                         trials=None, steps=int(model.num_timesteps), wall_seconds=wall,
                         success_rate=summary["success_rate"], penalty_rate=summary["penalty_rate"],
                         timeout_rate=summary["timeout_rate"], start_radius=radius))
        print(_line(rows[-1]), flush=True)
    return rows


def _line(r):
    method = r["method"] + ("" if r["trials"] is None else f", {r['trials']:,} trials")
    return (f"| {method:<50} | {r['steps']:>11,} | {r['wall_seconds']:>8.1f} | "
            f"{100 * r['success_rate']:>6.1f} | {100 * r['penalty_rate']:>6.1f} | {100 * r['timeout_rate']:>6.1f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=budgets, default=budgets("1000,3000,10000,30000,100000,200000"),
                        help="trial budgets of the paper's learner")
    parser.add_argument("--ppo-steps", type=budgets, default=budgets("20000,50000,100000,200000,300000"),
                        help="environment-step budgets of PPO")
    parser.add_argument("--sac-steps", type=budgets, default=budgets("5000,10000,20000"),
                        help="environment-step budgets of SAC")
    parser.add_argument("--ppo-start-radius", type=float, default=None,
                        help="also run PPO trained on starts within this half-width of the target [m]")
    parser.add_argument("--pairs", type=int, default=200, help="evaluation pairs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="OUT", help="write all rows as JSON here")
    args = parser.parse_args(argv)

    sb3, torch = import_sb3()
    torch.set_num_threads(1)   # as make_model does: fastest for these small networks
    config = Config().replace("training", seed=args.seed)
    pairs = random_pairs(config, args.pairs, config.evaluation.seed)
    print(f"# success on {args.pairs} random pairs (evaluation seed {config.evaluation.seed}), from rest, "
          f"dt {config.task.eval_dt} s; {platform.machine()}, Python {platform.python_version()}, "
          f"stable-baselines3 {sb3.__version__}, torch {torch.__version__} ({torch.get_num_threads()} thread)")
    print(f"| {'method':<50} | {'env steps':>11} | {'wall s':>8} | {'succ %':>6} | {'pen %':>6} | {'tout %':>6} |")
    print(f"|{'-' * 52}|{'-' * 12}:|{'-' * 9}:|{'-' * 7}:|{'-' * 7}:|{'-' * 7}:|")
    rows = paper_learner(config, args.trials, pairs)
    rows += sb3_method("ppo", config, args.ppo_steps, pairs, args.seed)
    if args.ppo_start_radius is not None:
        rows += sb3_method("ppo", config, args.ppo_steps, pairs, args.seed, args.ppo_start_radius)
    rows += sb3_method("sac", config, args.sac_steps, pairs, args.seed)
    if args.json:
        record = dict(rows=rows, pairs=args.pairs, seed=args.seed, ppo_settings=settings_for("ppo"),
                      sac_settings=settings_for("sac"), machine=platform.machine(),
                      stable_baselines3=sb3.__version__, torch=torch.__version__)
        atomic_write_text(args.json, json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
