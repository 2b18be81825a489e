"""handreach train --out RUN [--config FILE] [--set KEY=VALUE] [--trials N | --steps N] [--seed S] [--n-eval N]
[--resume]: any learner (``training.learner``), through ``handreach.learners``."""
from __future__ import annotations

import signal
import sys

from ..config import Config


def add_parser(sub):
    p = sub.add_parser("train", help="learn to reach (any learner: training.learner); writes a run folder",
                       description="Train the learner the config names (training.learner: paper, ppo, sac or "
                                   "gradient; default the paper's) into the run folder RUN, then evaluate it on "
                                   "evaluation.n random pairs. Ctrl-C or SIGTERM saves its state; --resume "
                                   "continues from it, bit for bit.")
    p.add_argument("--out", required=True, metavar="RUN", help="run folder (new or empty; or existing with --resume)")
    p.add_argument("--config", metavar="FILE", help="TOML config (defaults: the paper's settings)")
    p.add_argument("--trials", type=int, metavar="N", help="the paper's learner: total trials of the run "
                                                             "(overrides training.trials)")
    p.add_argument("--steps", type=int, metavar="N", help="ppo, sac: environment steps; gradient: gradient steps "
                                                            "(overrides ppo.steps, sac.steps or gradient.steps)")
    p.add_argument("--n-eval", type=int, metavar="N", help="random evaluation pairs after training (default: "
                                                             "evaluation.n; 0: no evaluation)")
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
    from .. import learners
    from ..runtime import interrupts
    from ..learning.training import CLI_NAMES, check_request
    from ..errors import HandreachError
    check_request(args.out, args.resume, args.trials, CLI_NAMES)
    check_request(args.out, args.resume, args.steps, {**CLI_NAMES, "trials": "--steps"})
    if args.n_eval is not None and not 0 <= args.n_eval <= 1_000_000:
        raise HandreachError(f"--n-eval {args.n_eval}: allowed: a whole number from 0 (no evaluation) to 1,000,000")
    # Outside the learners' own blocks (the config's checks compile, the last line is printed)
    # the line is read from the folder, which is then either untouched or whole.
    with interrupts.exit_at_once(lambda name: learners.folder_line(name, args.out, args.resume)):
        return _train(args, learners, CLI_NAMES)


def _train(args, learners, names) -> int:
    from ..errors import HandreachError
    from ..learning.training import TrainingInterrupted, interrupted_line
    from ..rl.learner_folder import LearnerInterrupted, interrupted_line as learner_interrupted_line
    config = config_from_args(args)   # its checks compile: Ctrl-C exits at once, one line
    learner, _ = learners.learner_of(args.out, config, args.resume)
    if learner == "paper" and args.steps is not None:
        raise HandreachError("--steps is the budget of the ppo, sac and gradient learners; the paper's learner "
                             "counts trials: --trials")
    if learner != "paper" and args.trials is not None:
        raise HandreachError(f"--trials is the paper's learner's budget; the {learner} learner's is --steps "
                             f"({learner}.steps)")
    try:
        trained = learners.train(args.out, config, resume=args.resume,
                                 budget_=args.trials if learner == "paper" else args.steps,
                                 n_eval=args.n_eval, progress=not args.quiet, names=names)
    except LearnerInterrupted as stop:
        print(learner_interrupted_line(stop), file=sys.stderr)
        return stop.exit_code
    except TrainingInterrupted as stop:
        print(interrupted_line(signal.Signals(stop.signum).name, stop.trials, args.out), file=sys.stderr)
        return stop.exit_code
    print(learners.summary_line(trained))
    return 0
