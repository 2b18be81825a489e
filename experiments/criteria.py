"""Which of the human-like criteria (docs/metrics.md) the reaches of a run fail.

For each per-reach CSV (a run's ``evaluations/trials-T.csv``, or the CSV of
``handreach evaluate``): the share of its reached reaches that pass each
criterion alone, all of them (the ``human_like`` flag), and all but one, so that
the criterion standing most in the way is the one whose removal gains most.
The criteria are the package's own (``handreach.metrics.human_like_criteria``).

    python experiments/criteria.py STUDY/e8/runs/human_like/seed*/evaluations/trials-2000000.csv
"""
from __future__ import annotations

import argparse
import csv
import math

import numpy as np

from handreach import metrics


COLUMNS = ("n_peaks", "time_to_peak_ratio", "time_to_peak_accel_ratio", "peak_to_mean_speed_ratio",
           "path_length_ratio")   # what metrics.human_like_criteria reads


def criteria(rows: list[dict]) -> dict:
    """{criterion: boolean array over the reached reaches} (``metrics.human_like_criteria``)."""
    return metrics.human_like_criteria(
        {name: np.array([float(r[name]) if r[name] not in ("", "nan") else math.nan for r in rows])
         for name in COLUMNS})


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
        passed = criteria(rows)
        every = np.logical_and.reduce(list(passed.values()))
        alone = ", ".join(f"{name} {ok.mean():.0%}" for name, ok in passed.items())
        but = ", ".join(f"but {name} {np.logical_and.reduce([v for k, v in passed.items() if k != name]).mean():.1%}"
                        for name in passed)
        print(f"{path}: {len(rows)} reached; alone: {alone}; all: {every.mean():.1%}; all {but}")


if __name__ == "__main__":
    main()
