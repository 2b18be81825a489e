"""Which of the human-like criteria (docs/metrics.md) the reaches of a run fail, by both rules.

For each per-reach CSV (a run's ``evaluations/trials-T.csv``, or the CSV of
``handreach evaluate``) and each rule of ``handreach.analysis.metrics.HUMAN_RULES`` ("movement",
the ``human_like`` flag, measured from the movement's onset to its offset; "t0", the earlier
``human_like_t0``, from t = 0 to the end of the trial): the share of its reached reaches that
pass each criterion alone, all of them (the flag), and all but one, so that the criterion
standing most in the way is the one whose removal gains most. The criteria are the package's
own (``handreach.analysis.metrics.human_like_criteria``). A CSV written before the movement rule lacks
its columns: that rule is reported as missing (re-evaluate the run with ``handreach evaluate``).

    python experiments/criteria.py STUDY/e8/runs/human_like/seed*/evaluations/trials-2000000.csv
"""
from __future__ import annotations

import argparse
import csv
import math

import numpy as np

from handreach.analysis import metrics


def criteria(rows: list[dict], rule: str = "movement") -> dict:
    """{criterion: boolean array over the rows} (``metrics.human_like_criteria(..., rule)``)."""
    return metrics.human_like_criteria(
        {name: np.array([float(r[name]) if r[name] not in ("", "nan") else math.nan for r in rows])
         for name in metrics.HUMAN_RULE_COLUMNS[rule]}, rule)


def report(rows: list[dict], rule: str) -> str:
    """One line: each criterion alone, all, and all but each one, over ``rows``."""
    missing = [c for c in metrics.HUMAN_RULE_COLUMNS[rule] if c not in rows[0]]
    if missing:
        return f"rule {rule}: no column(s) {', '.join(missing)} (re-evaluate the run)"
    passed = criteria(rows, rule)
    every = np.logical_and.reduce(list(passed.values()))
    alone = ", ".join(f"{name} {ok.mean():.0%}" for name, ok in passed.items())
    but = ", ".join(f"but {name} {np.logical_and.reduce([v for k, v in passed.items() if k != name]).mean():.1%}"
                    for name in passed)
    return f"rule {rule}: alone: {alone}; all: {every.mean():.1%}; all {but}"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("csv", nargs="+", help="per-reach CSV files")
    args = parser.parse_args(argv)
    for path in args.csv:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.DictReader(f) if r["outcome"] == "reached"]
        if not rows:
            print(f"{path}: no reached reaches")
            continue
        print(f"{path}: {len(rows)} reached")
        for rule in metrics.HUMAN_RULES:
            print(f"  {report(rows, rule)}")


if __name__ == "__main__":
    main()
