"""handreach train --out RUN [--config FILE] [--set KEY=VALUE] [--trials N] [--seed S] [--resume]"""
from __future__ import annotations

import signal
import sys

from ..config import Config


def add_parser(sub):
    p = sub.add_parser("train", help="learn to reach (the paper's learner); writes a run folder",
                       description="Train the paper's agent into the run folder RUN. Ctrl-C or SIGTERM saves "
                                   "a checkpoint; --resume continues from it, bit for bit.")
    p.add_argument("--out", required=True, metavar="RUN", help="run folder (new or empty; or existing with --resume)")
    p.add_argument("--config", metavar="FILE", help="TOML config (defaults: the paper's settings)")
    p.add_argument("--trials", type=int, metavar="N", help="total trials of the run (overrides training.trials)")
    p.add_argument("--seed", type=int, metavar="S", help="overrides training.seed")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one setting, e.g. --set learner.zeta=2 (repeatable)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in RUN from its checkpoint; --config, --set and --seed then apply to "
                        "its saved config and may not change it")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def config_from_args(args) -> Config | None:
    """The config of --config with --set and --seed applied, or None when none is given.

    With --resume the flags apply to the run's saved config, so that repeating a
    flag the run was made with (or one that changes nothing) is not a change.
    """
    if args.config is None and args.seed is None and not args.set:
        return None
    if args.config:
        config = Config.load(args.config)
    elif args.resume:
        from ..learning.runs import load_config
        config = load_config(args.out)
    else:
        config = Config()
    config = config.with_overrides(args.set)
    if args.seed is not None:
        config = config.replace("training", seed=args.seed)
    return config


def run(args) -> int:
    from .. import api
    from ..runtime import interrupts
    from ..learning.training import CLI_NAMES, TrainingInterrupted, check_request, folder_line, interrupted_line
    check_request(args.out, args.resume, args.trials, CLI_NAMES)
    # Outside train()'s own block (the config's checks compile, the run is loaded afterwards)
    # the line is read from the folder, which is then either untouched or whole.
    with interrupts.exit_at_once(lambda name: folder_line(name, args.out, args.resume)):
        config = config_from_args(args)
        try:
            summary = api.train(args.out, config, resume=args.resume, trials=args.trials,
                                progress=not args.quiet, _names=CLI_NAMES).summary
        except TrainingInterrupted as stop:
            print(interrupted_line(signal.Signals(stop.signum).name, stop.trials, args.out), file=sys.stderr)
            return stop.exit_code
        print(f"trained {summary['trials']:,} trials, {summary['steps']:,} steps in {summary['wall_seconds']:.1f} s "
              f"({summary['us_per_step']:.2f} us per learning step) -> {args.out}" if summary["us_per_step"]
              else f"run {args.out} already has {summary['trials']:,} trials")
    return 0
