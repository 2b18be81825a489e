"""The ``handreach`` command line. Each subcommand lives in ``handreach.commands``."""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import HandreachError

COMMANDS = ["train", "evaluate", "reproduce", "sweep", "baseline", "compare", "figures", "report"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handreach",
        description="A two-link arm that learns to reach by reinforcement learning (Shibata, Sugisaka & Ito): "
                    "train, evaluate, draw the paper's figures, compare with human reaching models.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"handreach.commands.{name}").add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except HandreachError as exc:
        print(f"handreach {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"handreach {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
