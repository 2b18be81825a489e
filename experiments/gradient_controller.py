"""Train a controller by gradient through the arm and write it as a baseline folder: a thin
alias of ``handreach train`` with ``training.learner = "gradient"``, kept for the commands of
earlier results (``--set name=value`` names a [gradient] setting without its section).

    python experiments/gradient_controller.py --config configs/human-like.toml --seed 0 --out runs/gradient-0
        [--steps N] [--set name=value ...] [--n-eval N] [--quiet]

is ``handreach train --config configs/human-like.toml --set training.learner=gradient --seed 0
--out runs/gradient-0 [--steps N] [--set gradient.name=value ...]``.

The folder (algo 'gradient') is read by 'handreach evaluate RUN', 'handreach figures RUN'
and 'handreach compare RUN' like a Stable-Baselines3 baseline's; its reaches are run by
the project's own arm and task code. Settings: handreach.gradient.controller.Settings.
Needs torch (pip install 'handreach[sb3]').
"""
import argparse
import sys
import time


def main(argv=None) -> int:
    from handreach.errors import HandreachError
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", metavar="TOML", help="config file (default: the paper's settings)")
    p.add_argument("--seed", type=int, default=0, help="seeds the weights and the training pairs")
    p.add_argument("--out", required=True, metavar="DIR", help="new or empty folder")
    p.add_argument("--steps", type=int, help="gradient steps (batches)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a trainer setting")
    p.add_argument("--n-eval", type=int, metavar="N", help="evaluation pairs (default: evaluation.n; 0: none)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = p.parse_args(argv)
    try:
        try:
            from handreach.gradient import controller
        except ImportError as exc:
            raise HandreachError(f"the gradient controller needs torch ({exc}); pip install 'handreach[sb3]'") \
                from None
        from handreach.config import Config
        config = Config.load(args.config) if args.config else Config()
        settings = controller.settings_from(args.set, steps=args.steps)
        t0 = time.perf_counter()
        record, summary = controller.run_gradient(args.out, config, args.seed, settings, args.n_eval,
                                                  log=not args.quiet)
    except HandreachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from handreach.learners import Trained, summary_line
    from pathlib import Path
    print(summary_line(Trained("gradient", record["gradient_steps"], "gradient step", record["train_seconds"],
                               summary, Path(args.out)))
          + f"; {time.perf_counter() - t0:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
