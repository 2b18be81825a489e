"""handreach baseline --algo ppo|sac --steps N --out DIR [--seed S] [--n-eval N] [--pairs CSV] [--config FILE]"""
from __future__ import annotations

from ..config import Config

ALGOS = ("ppo", "sac")


def add_parser(sub):
    p = sub.add_parser("baseline", help="train a Stable-Baselines3 PPO or SAC on HandReach-v0 and evaluate it",
                       description="Train Stable-Baselines3 PPO or SAC on HandReach-v0 (the 65 network inputs, "
                                   "the paper's sparse reward) for N environment steps, then evaluate it from rest "
                                   "on the pairs of 'handreach evaluate'. Needs: pip install 'handreach[sb3]'.")
    p.add_argument("--algo", required=True, choices=ALGOS, help="Stable-Baselines3 algorithm")
    p.add_argument("--steps", required=True, type=int, metavar="N", help="environment steps of training")
    p.add_argument("--out", required=True, metavar="DIR", help="new or empty folder for the model and evaluation")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the model and environments (default 0)")
    p.add_argument("--n-eval", type=int, metavar="N",
                   help="random evaluation pairs (default: evaluation.n of the config)")
    p.add_argument("--pairs", metavar="CSV", help="evaluation pairs file with columns hand_x,hand_y,target_x,target_y")
    p.add_argument("--config", metavar="FILE", help="TOML config (defaults: the paper's settings)")
    p.add_argument("--start-radius", type=float, metavar="M",
                   help="training start range: half-width around the target in m (default: the full range)")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..baselines import run_baseline
    from .evaluate import format_summary
    from ..errors import HandreachError
    if args.steps < 1:
        raise HandreachError(f"--steps {args.steps}: must be at least 1")
    config = Config.load(args.config) if args.config else Config()
    record, s = run_baseline(args.out, args.algo, args.steps, config, seed=args.seed, n_eval=args.n_eval,
                             pairs_path=args.pairs, start_radius=args.start_radius)
    print(f"{args.algo.upper()}: trained {record['steps']:,} environment steps in {record['train_seconds']:.1f} s")
    print(format_summary(s))
    print(f"-> {args.out}")
    return 0
