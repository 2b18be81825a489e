"""Learners on one objective, side by side: per seed and per condition, the human-like measures.

Each FOLDER is a run of ``handreach train`` or a folder of ``handreach baseline``, evaluated by
``handreach evaluate FOLDER`` (its ``evaluation.json`` and ``evaluation.reaches.csv``); all must share
their pairs. ``NAME=FOLDER`` puts a folder in condition NAME (default: the folder's parent's name and
its own name up to the last '-'). Per folder: success, the human-like fractions of the reached reaches
by the movement rule (``human_like``) and the t0 rule (``human_like_t0``), the medians over the reached
reaches of the movement rule's measures and the path-length ratio, and the share of reached reaches that
end at rest (``movement_end_speed_ratio`` < 0.05: the hand slower than 5 % of its peak speed when the
trial ended, docs/metrics.md). Per condition, the seed as the unit: the mean and its 95 % BCa bootstrap
CI (``handreach.experiment.stats.describe``), and each condition against the first (difference of
means, its CI, Welch's and Mann-Whitney's p; ``stats.compare``). Prints markdown; ``--csv FILE``
also writes the per-folder table as CSV (fractions as fractions, every digit), the table a
results page commits.

    python experiments/learner_screen.py ppo=runs/screen/ppo-s* sac=runs/screen/sac-s* [--csv FILE]
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from handreach.errors import HandreachError
from handreach.experiment import stats

AT_REST = 0.05   # movement_end_speed_ratio below which the reach ended at rest (the movement's offset rule)

# (column, heading, source): source "rate" a top-level number of evaluation.json, "median" the median
# of a metric over the reached reaches, "csv" computed from the per-reach rows.
COLUMNS = (
    ("success_rate", "success", "rate"),
    ("human_like_fraction", "human-like", "rate"),
    ("human_like_t0_fraction", "human-like (t0 rule)", "rate"),
    ("movement_time_to_peak_ratio", "time to peak speed", "median"),
    ("movement_time_to_peak_accel_ratio", "time to peak accel", "median"),
    ("movement_peak_to_mean_speed_ratio", "peak/mean", "median"),
    ("movement_bell_rmse", "shape rmse", "median"),
    ("path_length_ratio", "path ratio", "median"),
    ("at_rest", "ends at rest", "csv"),
    ("mean_time_s", "mean time [s]", "rate"),
)
PERCENT = {"success_rate", "human_like_fraction", "human_like_t0_fraction", "at_rest"}


def measures(folder: Path) -> dict:
    """{column: value} of one evaluated folder (NaN where no reach succeeded)."""
    summary_path = folder / "evaluation.json"
    if not summary_path.is_file():
        raise HandreachError(f"{folder}: no evaluation.json (run 'handreach evaluate {folder}')")
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    with open(folder / "evaluation.reaches.csv", newline="", encoding="utf-8") as f:
        ends = [float(r["movement_end_speed_ratio"]) for r in csv.DictReader(f) if r["outcome"] == "reached"]
    out = {}
    for column, _, source in COLUMNS:
        if source == "rate":
            value = summary.get(column)
        elif source == "median":
            value = (summary.get(column) or {}).get("median")
        else:
            value = float(np.mean(np.array(ends) < AT_REST)) if ends else None
        out[column] = math.nan if value is None else float(value)
    out["pairs"] = (summary["n"], summary["dt"], json.dumps(summary.get("pairs"), sort_keys=True))
    return out


def fmt(column: str, value: float) -> str:
    if not math.isfinite(value):
        return "–"
    return f"{100 * value:.1f} %" if column in PERCENT else f"{value:.3f}"


def fmt_ci(column: str, d: dict) -> str:
    text = fmt(column, d["mean"])
    if math.isfinite(d["ci_low"]):
        scale, unit = (100, "") if column in PERCENT else (1, "")
        digits = 1 if column in PERCENT else 3
        text += f" [{scale * d['ci_low']:.{digits}f}, {scale * d['ci_high']:.{digits}f}]{unit}"
    return text


def condition_of(arg: str) -> tuple[str, Path]:
    if "=" in arg:
        name, folder = arg.split("=", 1)
        return name, Path(folder)
    folder = Path(arg)
    return folder.name.rsplit("-", 1)[0], folder


def write_csv(path, groups: dict):
    """One row per folder: condition, folder, then every column of COLUMNS (empty where undefined)."""
    from handreach.runtime.files import atomic_write_text
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["condition", "folder", *[c for c, _, _ in COLUMNS]])
    for name, rows in groups.items():
        for folder, m in rows:
            writer.writerow([name, folder.as_posix(), *[repr(m[c]) if math.isfinite(m[c]) else "" for c, _, _ in COLUMNS]])
    atomic_write_text(path, out.getvalue())


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", help="FOLDER or NAME=FOLDER (evaluated folders)")
    parser.add_argument("--csv", metavar="FILE", help="also write the per-folder measures to FILE (CSV)")
    args = parser.parse_args(argv)
    groups: dict[str, list[tuple[Path, dict]]] = {}
    for arg in args.folders:
        name, folder = condition_of(arg)
        groups.setdefault(name, []).append((folder, measures(folder)))
    pairs = {m["pairs"] for rows in groups.values() for _, m in rows}
    if len(pairs) != 1:
        raise HandreachError("the folders were evaluated on different pairs (n, dt or source differ)")

    if args.csv:
        write_csv(args.csv, groups)
    headings = [h for _, h, _ in COLUMNS]
    print("| condition | folder | " + " | ".join(headings) + " |")
    print("|---|---|" + "---:|" * len(headings))
    for name, rows in groups.items():
        for folder, m in rows:
            print(f"| {name} | `{folder}` | " + " | ".join(fmt(c, m[c]) for c, _, _ in COLUMNS) + " |")

    print("\nMean over seeds [95 % BCa bootstrap CI] (the seed is the unit):\n")
    print("| condition | seeds | " + " | ".join(headings) + " |")
    print("|---|---:|" + "---:|" * len(headings))
    for name, rows in groups.items():
        cells = [fmt_ci(c, stats.describe([m[c] for _, m in rows], (name, c))) for c, _, _ in COLUMNS]
        print(f"| {name} | {len(rows)} | " + " | ".join(cells) + " |")

    names = list(groups)
    if len(names) > 1:
        control = names[0]
        print(f"\nAgainst {control}: difference of means [95 % bootstrap CI], Welch p, Mann-Whitney p (MW):\n")
        print("| condition | " + " | ".join(headings) + " |")
        print("|---|" + "---:|" * len(headings))
        for name in names[1:]:
            cells = []
            for c, _, _ in COLUMNS:
                d = stats.compare([m[c] for _, m in groups[name]], [m[c] for _, m in groups[control]],
                                  (name, control, c))
                scale, digits = (100, 1) if c in PERCENT else (1, 3)
                if not math.isfinite(d.get("difference", math.nan)):
                    cells.append("–")
                    continue
                cell = f"{scale * d['difference']:+.{digits}f}"
                if math.isfinite(d["ci_low"]):
                    cell += f" [{scale * d['ci_low']:+.{digits}f}, {scale * d['ci_high']:+.{digits}f}]"
                if math.isfinite(d["welch_p"]):
                    cell += f", p = {d['welch_p']:.2g}"
                if math.isfinite(d["mwu_p"]):
                    cell += f", MW p = {d['mwu_p']:.2g}"
                cells.append(cell)
            print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    try:
        main()
    except HandreachError as exc:   # a folder not evaluated, or not of one set of pairs: one line
        raise SystemExit(f"learner_screen.py: error: {exc}") from None
