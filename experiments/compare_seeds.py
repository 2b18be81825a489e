"""Two groups of seeds from committed per-seed tables, compared with the experiments' statistics.

    python experiments/compare_seeds.py A.csv:COLUMN B.csv:COLUMN [--names A,B]

Each argument is a CSV with one row per training seed (a plan's ``runs.csv``, an
``optimum_gaps.py --csv`` table) and the column to compare. The groups may come from different
plans (two configurations confirmed on different untouched seeds): the seeds are independent
samples, so the test is the two-sample one of ``handreach.experiment.stats.compare``, the same
numbers a plan's ``comparisons.md`` gives: the difference of means (A - B) with its 95 % BCa
bootstrap CI, Welch's and the Mann-Whitney p. Prints one markdown table.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from handreach.errors import HandreachError
from handreach.experiment import stats


def read_column(spec: str) -> list:
    """The values of ``FILE:COLUMN``, one per row; a one-line error names what is missing."""
    path, sep, column = spec.rpartition(":")
    if not sep or not path or not column:
        raise HandreachError(f"{spec!r}: expected FILE.csv:COLUMN")
    file = Path(path)
    if not file.is_file():
        raise HandreachError(f"{file}: no such file")
    with file.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise HandreachError(f"{file}: no rows")
    if column not in rows[0]:
        raise HandreachError(f"{file}: no column {column!r}; its columns: {', '.join(rows[0])}")
    try:
        return [float(r[column]) for r in rows]
    except ValueError as e:
        raise HandreachError(f"{file}: column {column!r} is not numeric ({e})") from None


def fmt(x: float) -> str:
    return "–" if math.isnan(x) else f"{x:.4g}"


def table(a: list, b: list, names=("A", "B"), label=()) -> str:
    c = stats.compare(a, b, name=("compare_seeds", *label))
    head = (f"| {names[0]} (n) | {names[1]} (n) | {names[0]} − {names[1]} [95 % BCa CI] | Welch p | Mann–Whitney p |\n"
            "|---|---|---|---|---|\n")
    row = (f"| {fmt(c['mean'])} ({c['n']}) | {fmt(c['mean_control'])} ({c['n_control']}) | "
           f"{fmt(c['difference'])} [{fmt(c['ci_low'])}, {fmt(c['ci_high'])}] | "
           f"{c['welch_p']:.2g} | {c['mwu_p']:.2g} |")
    return head + row + (f"\n\n{c['note']}" if c["note"] else "")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", metavar="A.csv:COLUMN")
    p.add_argument("b", metavar="B.csv:COLUMN")
    p.add_argument("--names", default="A,B", help="the two groups' names in the table (default A,B)")
    args = p.parse_args(argv)
    names = tuple(args.names.split(","))
    try:
        if len(names) != 2:
            raise HandreachError(f"--names {args.names!r}: expected two names, e.g. --names new,old")
        print(table(read_column(args.a), read_column(args.b), names, label=(args.a, args.b)))
    except HandreachError as e:
        print(f"compare_seeds.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
