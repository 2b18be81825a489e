"""Learners against their loss's optimum, one row per ``loss_optimum.py --out`` folder, and the
mean over them with its CI (the seed as the unit).

    python experiments/optimum_gaps.py DIR [DIR ...] [--csv FILE]

Per folder (its ``pairs.csv``, one row per pair): the pairs, the median gap (learner's loss /
optimum's), the share of pairs with a gap below 1, the shares of pairs where the learner and
the optimum (over the trial) are human-like by the movement rule, and the median ratio of the
learner's hold-distance term to the optimum's (``learner_position / optimum_position``). Over
the folders: the mean and its 95 % BCa bootstrap CI (``handreach.experiment.stats.describe``).
Prints markdown; ``--csv`` writes the per-folder rows.
"""
from __future__ import annotations

import argparse
import csv
import io
import math
from pathlib import Path

import numpy as np

from handreach.analysis import metrics
from handreach.errors import HandreachError
from handreach.experiment import stats

COLUMNS = ("folder", "pairs", "gap_median", "gap_below_1_fraction", "learner_human_like_fraction",
           "optimum_human_like_fraction", "hold_distance_ratio_median")


def folder_row(folder: Path) -> dict:
    path = folder / "pairs.csv"
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise HandreachError(f"{folder}: no readable pairs.csv ({exc.strerror}); a loss_optimum.py --out folder "
                             f"is expected") from None
    needed = ("gap", "learner_human_like", "optimum_trial_human_like", "learner_position", "optimum_position")
    missing = [k for k in needed if not rows or k not in rows[0]]
    if missing:
        raise HandreachError(f"{path}: no column {', '.join(missing)} (not a loss_optimum.py table with a learner)")
    values = metrics.reach_values(rows, ("gap", "learner_position", "optimum_position"))
    gap = values["gap"]
    return dict(folder=folder.as_posix(), pairs=len(rows), gap_median=float(np.nanmedian(gap)),
                gap_below_1_fraction=float(np.mean(gap < 1.0)),
                learner_human_like_fraction=float(np.mean([r["learner_human_like"] == "True" for r in rows])),
                optimum_human_like_fraction=float(np.mean([r["optimum_trial_human_like"] == "True" for r in rows])),
                hold_distance_ratio_median=float(np.nanmedian(values["learner_position"] / values["optimum_position"])))


def markdown(rows: list) -> str:
    keys = COLUMNS[1:]
    lines = ["| folder | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
    lines += [f"| `{r['folder']}` | " + " | ".join(f"{r[k]:.4g}" for k in keys) + " |" for r in rows]
    means = ["/".join(str(n) for n in sorted({r["pairs"] for r in rows}))]
    for k in keys[1:]:
        d = stats.describe([r[k] for r in rows], ("optimum_gaps", k))
        cell = f"{d['mean']:.4g}"
        if math.isfinite(d["ci_low"]):
            cell += f" [{d['ci_low']:.4g}, {d['ci_high']:.4g}]"
        means.append(cell)
    lines.append(f"| mean of {len(rows)} [95 % CI] | " + " | ".join(means) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="+", metavar="DIR", help="loss_optimum.py --out folders (with a --controller)")
    p.add_argument("--csv", metavar="FILE", help="write the per-folder rows to FILE")
    args = p.parse_args(argv)
    rows = [folder_row(Path(f)) for f in args.folders]
    if args.csv:
        from handreach.runtime.files import atomic_write_text
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(args.csv, buffer.getvalue())
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except HandreachError as exc:
        raise SystemExit(f"optimum_gaps.py: error: {exc}") from None
