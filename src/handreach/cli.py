"""The ``handreach`` command line. Each subcommand lives in ``handreach.commands``."""
from __future__ import annotations

import argparse
import importlib
import sys

from ._version import __version__
from .runtime import interrupts
from .errors import HandreachError

COMMANDS = ["train", "evaluate", "reproduce", "experiment", "sweep", "baseline", "compare", "compare-runs", "figures",
            "report"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handreach",
        description="A two-link arm that learns to reach by reinforcement learning (Shibata, Sugisaka & Ito): "
                    "train, evaluate, draw the paper's figures, compare with human reaching models.")
    parser.add_argument("--version", action="version", version=f"handreach {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"handreach.commands.{name.replace('-', '_')}").add_parser(sub)
    return parser


def main(argv=None) -> int:
    own_process = argv is None   # the command itself, not a call in a Python session (tests do that)
    argv = sys.argv[1:] if argv is None else list(argv)
    # From the first line on, Ctrl-C and SIGTERM never raise inside a compile (``interrupts``).
    interrupts.install(interrupts.command_name(argv))
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        from .learning.training import TrainingInterrupted
        try:
            return int(args.run(args) or 0)
        except TrainingInterrupted as stop:
            print(f"handreach {args.command}: {stop}; checkpoint saved in {stop.out}, run the same command "
                  f"again to continue", file=sys.stderr)
            return stop.exit_code
        except HandreachError as exc:
            print(f"handreach {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:   # the last net: the system's reason and the path, in one line
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"handreach {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
            return 2
    finally:
        if own_process:
            interrupts.finish()
        else:
            interrupts.uninstall()


if __name__ == "__main__":
    sys.exit(main())
