"""Learners against their loss's optimum, one row per ``loss_optimum.py --out`` folder, and the
mean over them with its CI (the seed as the unit); or, with ``--optima``, the optima alone.

    python experiments/optimum_gaps.py DIR [DIR ...] [--csv FILE] [--optima]

Per folder (its ``pairs.csv``, one row per pair): the pairs, the median gap (learner's loss /
optimum's), the share of pairs with a gap below 1, the shares of pairs where the learner and
the optimum (over the trial) are human-like by the movement rule, and the median ratio of the
learner's hold-distance term to the optimum's (``learner_position / optimum_position``). Over
the folders: the mean and its 95 % BCa bootstrap CI (``handreach.experiment.stats.describe``).
Prints markdown; ``--csv`` writes the per-folder rows.

``--optima``: one row per folder for its optima (a folder with or without a learner): the pairs,
IPOPT's converged count, the median optimum loss, the median share of the loss that effort and
torque change carry (each term times its weight in run.json's settings, over the loss), the
counts of pairs human-like under the trial end and over the whole horizon, the medians of the
optimum's reach under the trial end (peak speed and acceleration times over the movement, shape
RMSE, path ratio) and the largest re-simulation error. Different losses: no mean row.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from handreach.analysis import metrics
from handreach.errors import HandreachError
from handreach.experiment import stats
from handreach.human.loss_optimum import CONVERGED

COLUMNS = ("folder", "pairs", "gap_median", "gap_below_1_fraction", "learner_human_like_fraction",
           "optimum_human_like_fraction", "hold_distance_ratio_median")


OPTIMA_COLUMNS = ("folder", "pairs", "converged", "optimum_loss_median", "effort_share_median",
                  "torque_change_share_median", "optimum_human_like_trial", "optimum_human_like_horizon",
                  "peak_time_median", "accel_time_median", "bell_rmse_median", "path_median", "resim_error_max")


def read_pairs(folder: Path) -> list:
    path = folder / "pairs.csv"
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))
    except OSError as exc:
        raise HandreachError(f"{folder}: no readable pairs.csv ({exc.strerror}); a loss_optimum.py --out folder "
                             f"is expected") from None


def folder_row(folder: Path) -> dict:
    path = folder / "pairs.csv"
    rows = read_pairs(folder)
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


def optima_row(folder: Path) -> dict:
    """The ``--optima`` row of one folder (``OPTIMA_COLUMNS``)."""
    rows = read_pairs(folder)
    try:
        settings = json.loads((folder / "run.json").read_text(encoding="utf-8"))["settings"]
    except (OSError, ValueError, KeyError) as exc:
        raise HandreachError(f"{folder}: no readable run.json with its settings ({exc}); a loss_optimum.py --out "
                             f"folder is expected") from None
    columns = ("optimum_loss", "optimum_effort", "optimum_torque_change", "optimum_trial_peak_time",
               "optimum_trial_accel_time", "optimum_trial_bell_rmse", "optimum_trial_path", "resim_error")
    missing = [k for k in columns if not rows or k not in rows[0]]
    if missing:
        raise HandreachError(f"{folder / 'pairs.csv'}: no column {', '.join(missing)} (not a loss_optimum.py table)")
    v = metrics.reach_values(rows, columns)
    share = lambda term: float(np.nanmedian(float(settings[term]) * v[f"optimum_{term}"] / v["optimum_loss"]))
    return dict(folder=folder.as_posix(), pairs=len(rows), converged=sum(r["status"] in CONVERGED for r in rows),
                optimum_loss_median=float(np.nanmedian(v["optimum_loss"])), effort_share_median=share("effort"),
                torque_change_share_median=share("torque_change"),
                optimum_human_like_trial=sum(r["optimum_trial_human_like"] == "True" for r in rows),
                optimum_human_like_horizon=sum(r["optimum_horizon_human_like"] == "True" for r in rows),
                peak_time_median=float(np.nanmedian(v["optimum_trial_peak_time"])),
                accel_time_median=float(np.nanmedian(v["optimum_trial_accel_time"])),
                bell_rmse_median=float(np.nanmedian(v["optimum_trial_bell_rmse"])),
                path_median=float(np.nanmedian(v["optimum_trial_path"])),
                resim_error_max=float(np.nanmax(v["resim_error"])))


def markdown(rows: list, columns=COLUMNS, mean=True) -> str:
    keys = columns[1:]
    lines = ["| folder | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
    lines += [f"| `{r['folder']}` | " + " | ".join(f"{r[k]:.4g}" for k in keys) + " |" for r in rows]
    if not mean:
        return "\n".join(lines)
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
    p.add_argument("--optima", action="store_true", help="the optima alone, one row per folder (no learner needed)")
    args = p.parse_args(argv)
    columns = OPTIMA_COLUMNS if args.optima else COLUMNS
    rows = [(optima_row if args.optima else folder_row)(Path(f)) for f in args.folders]
    if args.csv:
        from handreach.runtime.files import atomic_write_text
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(args.csv, buffer.getvalue())
    print(markdown(rows, columns, mean=not args.optima))
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except HandreachError as exc:
        raise SystemExit(f"optimum_gaps.py: error: {exc}") from None
