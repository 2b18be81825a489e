"""handreach sweep --out DIR --vary SECTION.KEY=V1,V2,... [--seeds 0,1,2] [--trials N] [--jobs J]

A one-factor experiment plan spelled on the command line: the same engine,
folders and outputs as ``handreach experiment``.
"""
from __future__ import annotations

from ..errors import HandreachError


def add_parser(sub):
    p = sub.add_parser("sweep", help="change one setting and rerun many seeds (a one-factor experiment)",
                       description="Train and evaluate one run per (value, seed) into "
                                   "DIR/runs/<key>=<value>/seed<S>, then write the experiment outputs "
                                   "(runs.csv, summary.md, comparisons.md, report.html). Finished runs are reused.")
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


def parse_vary(text: str | None):
    """'learner.zeta=0.5,1,2' -> ('learner.zeta', [0.5, 1, 2]); None -> (None, [])."""
    from ..config import parse_assignment
    if text is None:
        return None, []
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise HandreachError(f"--vary {text!r}: expected section.key=v1,v2,..., e.g. learner.zeta=0.5,1,2")
    values = [parse_assignment(f"{key}={part}", "--vary")[1] for part in raw.split(",") if part.strip()]
    if not values:
        raise HandreachError(f"--vary {text!r}: give at least one value, e.g. learner.zeta=0.5,1,2")
    return key, values


def parse_seeds(text: str) -> list:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise HandreachError(f"--seeds {text!r}: expected whole numbers separated by commas") from None
    if not seeds or min(seeds) < 0:
        raise HandreachError(f"--seeds {text!r}: expected non-negative whole numbers, e.g. 0,1,2")
    return seeds


def build_plan(args):
    import shlex

    from ..config import Config
    from ..learning.training import check_trials
    from ..experiment.plan import one_factor_plan, plan_from_dict
    seeds = parse_seeds(args.seeds)
    for name, value in (("--jobs", args.jobs), ("--n-eval", args.n_eval)):
        if value < 1:
            raise HandreachError(f"{name} {value}: must be at least 1")
    check_trials(args.trials, "--trials")
    base = (Config.load(args.config) if args.config else Config()).with_overrides(args.set)
    trials = args.trials or base.training.trials
    base_dict = base.to_dict()
    del base_dict["training"]["seed"], base_dict["training"]["trials"]
    key, values = parse_vary(args.vary)
    data = one_factor_plan(base_dict, key, values, seeds, trials, args.n_eval)
    words = ["handreach", "sweep", "--vary", args.vary or "", "--seeds", args.seeds, "--trials", str(trials)]
    words += [w for s in args.set for w in ("--set", s)] + (["--config", args.config] if args.config else [])
    return plan_from_dict(data, source="sweep", text="# " + shlex.join(words) + "\n")


def run(args) -> int:
    import sys

    from ..experiment.engine import ExperimentInterrupted, echo_stderr, run_plan, short_summary
    plan = build_plan(args)
    try:
        run_plan(plan, args.out, jobs=args.jobs, echo=echo_stderr, live=sys.stderr.isatty())
    except ExperimentInterrupted as stop:
        echo_stderr(f"handreach sweep: {stop}")
        return stop.exit_code
    print(short_summary(plan, args.out))
    return 0
