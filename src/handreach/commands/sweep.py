"""handreach sweep --out DIR [--vary SECTION.KEY=V1,V2,...] [--seeds 0,1,2] [--trials N] [--jobs J]"""
from __future__ import annotations

from ..errors import HandreachError


def add_parser(sub):
    p = sub.add_parser("sweep", help="change one setting and rerun many seeds; a table of the outcomes",
                       description="Train and evaluate one run per (value, seed) into DIR/<key>=<value>/seed<S>, "
                                   "then write DIR/sweep.csv and DIR/sweep.md. Finished runs are reused.")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--config", metavar="FILE", help="base TOML config (default: the paper's settings)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a setting of the base config (repeatable)")
    p.add_argument("--vary", metavar="SECTION.KEY=V1,V2,...", help="the setting to vary and its values")
    p.add_argument("--seeds", default="0,1,2", metavar="S1,S2,...", help="training seeds (default 0,1,2)")
    p.add_argument("--trials", type=int, metavar="N", help="trials per run (default: training.trials)")
    p.add_argument("--jobs", type=int, default=1, metavar="J", help="runs in parallel (default 1)")
    p.add_argument("--n-eval", type=int, default=1000, metavar="N", help="evaluation pairs per run (default 1000)")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..config import Config
    from ..sweep import parse_vary, sweep
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise HandreachError(f"--seeds {args.seeds!r}: expected whole numbers separated by commas") from None
    if not seeds or min(seeds) < 0:
        raise HandreachError(f"--seeds {args.seeds!r}: expected non-negative whole numbers, e.g. 0,1,2")
    for name, value in (("--jobs", args.jobs), ("--n-eval", args.n_eval), ("--trials", args.trials or 1)):
        if value < 1:
            raise HandreachError(f"{name} {value}: must be at least 1")
    base = (Config.load(args.config) if args.config else Config()).with_overrides(args.set)
    key, values = parse_vary(args.vary)
    sweep(args.out, base, key, values, seeds, trials=args.trials, jobs=args.jobs, n_eval=args.n_eval)
    print((open(f"{args.out}/sweep.md").read()).rstrip())
    return 0
