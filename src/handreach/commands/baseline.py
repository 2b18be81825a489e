"""handreach baseline --algo ppo|sac --steps N --out DIR [--set NAME=VALUE] [--tensorboard DIR] ..."""
from __future__ import annotations

import argparse
import sys

from ..config import Config


def add_parser(sub):
    from ..rl.baseline_folder import ALGOS
    p = sub.add_parser("baseline", help="train a Stable-Baselines3 PPO or SAC on HandReach-v0 and evaluate it",
                       description="Train Stable-Baselines3 PPO or SAC on HandReach-v0 (the 65 network inputs, "
                                   "the paper's sparse reward) for N environment steps, writing a learning curve "
                                   "(learning.csv: success against environment steps), then evaluate it from rest "
                                   "on the pairs of 'handreach evaluate'. Needs: pip install 'handreach[sb3]'.")
    p.add_argument("--algo", required=True, choices=ALGOS, help="Stable-Baselines3 algorithm")
    p.add_argument("--steps", required=True, type=int, metavar="N", help="environment steps of training")
    p.add_argument("--out", required=True, metavar="DIR", help="new or empty folder for the model and evaluation")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the model and environments (default 0)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="an algorithm setting, value read as TOML (e.g. learning_rate=3e-4, n_steps=1024, "
                        "n_envs=4); a dotted name changes the config instead (e.g. task.max_time=2)")
    p.add_argument("--n-eval", type=int, metavar="N",
                   help="random evaluation pairs (default: evaluation.n of the config)")
    p.add_argument("--pairs", metavar="CSV", help="evaluation pairs file with columns hand_x,hand_y,target_x,target_y")
    p.add_argument("--config", metavar="FILE", help="TOML config (defaults: the paper's settings)")
    p.add_argument("--start-radius", type=float, metavar="M",
                   help="training start range: half-width around the target in m (default: the full range)")
    p.add_argument("--eval-every", type=int, metavar="N",
                   help="environment steps between learning-curve rows (default: a twentieth of --steps)")
    p.add_argument("--curve-pairs", type=int, default=100, metavar="N",
                   help="evaluation pairs per learning-curve row (default 100)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="SB3's progress bar while training (needs tqdm and rich; default: on a terminal, "
                        "when installed); without it, one line per tenth of the training on stderr. The "
                        "evaluation shows its progress either way (a bar on a terminal, one line per tenth off it)")
    p.add_argument("--tensorboard", metavar="DIR", help="write SB3's TensorBoard logs into DIR (needs tensorboard)")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..rl.baselines import check_progress_bar, run_baseline, split_assignments
    from ..errors import HandreachError
    from .evaluate import format_summary, human_like_line
    config_sets, algo_sets = split_assignments(args.set)
    config = Config.load(args.config) if args.config else Config()
    if config_sets:
        config = config.with_overrides(config_sets)
    progress = args.progress
    if progress is None:   # on a terminal, if SB3's progress bar can be drawn
        try:
            check_progress_bar()
            progress = sys.stderr.isatty()
        except HandreachError:
            progress = False
    record, s = run_baseline(args.out, args.algo, args.steps, config, seed=args.seed, n_eval=args.n_eval,
                             pairs_path=args.pairs, start_radius=args.start_radius, settings=algo_sets,
                             progress=progress, tensorboard=args.tensorboard, eval_every=args.eval_every,
                             curve_pairs=args.curve_pairs, log=True)
    print(f"{args.algo.upper()}: trained {record['steps']:,} environment steps in {record['train_seconds']:.1f} s")
    print(format_summary(s))
    print(human_like_line(s))
    print(f"-> {args.out}")
    return 0
