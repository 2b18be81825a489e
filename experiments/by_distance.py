"""A plan's reaches by distance: per condition, seed and band of start-to-target distance, the
share that succeed, the human-like shares and the share at rest of the reached ones, and how far
short the misses end.

    python experiments/by_distance.py STUDY/gru_goal1 [--bands 0.1,0.2,0.3] [--csv FILE]

Reads the latest evaluation of every run of ``handreach experiment PLAN --out DIR``
(``DIR/runs/CONDITION/seedS/evaluations/trials-N.csv``, the per-reach rows, one per pair, the
same pairs in every run). Bands: [0, 0.1), [0.1, 0.2), [0.2, 0.3), [0.3, inf) m by default. The
flags are the project's (``handreach.analysis.metrics.flag``: 'human_like' the movement rule,
'human_like_t0' the t0 rule, 'ended_at_rest' below 5 % of the peak speed at the trial's end),
over the reached reaches of the band; a miss's end distance is its ``endpoint_error_m``.
Prints a markdown table of the means over seeds (the seed as the unit, with the range of the
seeds); ``--csv`` writes the per-seed rows, the table a results page commits.
"""
from __future__ import annotations

import argparse
import csv
import io
import math
import re
from pathlib import Path

import numpy as np

from handreach.analysis import metrics
from handreach.errors import HandreachError

FLAGS = ("human_like", "human_like_t0", "ended_at_rest")
COLUMNS = ("condition", "seed", "band_low_m", "band_high_m", "pairs", "success", "reached",
           *[f"{f}_of_reached" for f in FLAGS], "misses", "miss_end_distance_median_m")


def latest_evaluation(run: Path) -> Path:
    """The per-reach CSV of the run's evaluation at the most trials."""
    found = [(int(m.group(1)), p) for p in (run / "evaluations").glob("trials-*.csv")
             if (m := re.fullmatch(r"trials-(\d+)\.csv", p.name))]
    if not found:
        raise HandreachError(f"{run}: no evaluations/trials-N.csv (the run is not evaluated yet)")
    return max(found)[1]


def band_rows(condition: str, seed: int, rows: list, edges) -> list:
    """The per-band rows of one run's per-reach ``rows``."""
    values = metrics.reach_values(rows, ("hand_x", "hand_y", "target_x", "target_y", "endpoint_error_m"))
    distance = np.hypot(values["target_x"] - values["hand_x"], values["target_y"] - values["hand_y"])
    reached = np.array([r["outcome"] == "reached" for r in rows])
    columns = sorted({c for f in FLAGS for c in metrics.FLAG_COLUMNS[f]})
    flags = {f: metrics.flag(metrics.reach_values(rows, columns), f) for f in FLAGS}
    out = []
    for low, high in zip(edges[:-1], edges[1:]):
        inside = (low <= distance) & (distance < high)
        hit, miss = inside & reached, inside & ~reached
        n_hit = int(hit.sum())
        out.append(dict(condition=condition, seed=seed, band_low_m=low, band_high_m=high, pairs=int(inside.sum()),
                        success=float(n_hit / inside.sum()) if inside.any() else math.nan, reached=n_hit,
                        **{f"{f}_of_reached": float(flags[f][hit].mean()) if n_hit else math.nan for f in FLAGS},
                        misses=int(miss.sum()),
                        miss_end_distance_median_m=float(np.median(values["endpoint_error_m"][miss]))
                        if miss.any() else math.nan))
    return out


def collect(out: Path, edges) -> list:
    runs = sorted((out / "runs").glob("*/seed*"))
    if not runs:
        raise HandreachError(f"{out}: no runs/CONDITION/seedS folders (not a 'handreach experiment --out' folder)")
    rows = []
    for run in runs:
        if not re.fullmatch(r"seed\d+", run.name):
            continue
        with open(latest_evaluation(run), newline="", encoding="utf-8") as f:
            rows += band_rows(run.parent.name, int(run.name[4:]), list(csv.DictReader(f)), edges)
    return rows


def parse_bands(text: str) -> list:
    try:
        inner = [float(x) for x in text.split(",")]
    except ValueError:
        inner = []
    if not inner or any(not (0 < x < math.inf) for x in inner) or inner != sorted(set(inner)):
        raise HandreachError(f"--bands {text!r}: allowed: increasing distances in m > 0, e.g. 0.1,0.2,0.3")
    return [0.0, *inner, math.inf]


def csv_text(rows: list) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})
    return buffer.getvalue()


def markdown(rows: list) -> str:
    """Per condition and band: the mean over seeds, and the seeds' range in brackets."""
    def cell(values, percent):
        values = [v for v in values if not math.isnan(v)]
        if not values:
            return "–"
        unit = " %" if percent else " cm"   # a fraction in %, a distance in m in cm: both times 100
        mean, low, high = (100 * x for x in (np.mean(values), min(values), max(values)))
        return f"{mean:.1f}{unit} [{low:.1f}, {high:.1f}]"

    keys = [("success", True), *[(f"{f}_of_reached", True) for f in FLAGS], ("miss_end_distance_median_m", False)]
    lines = ["| condition | band [m] | seeds | pairs per seed | " + " | ".join(k for k, _ in keys) + " |",
             "|---|---|---:|---:|" + "---:|" * len(keys)]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["condition"], r["band_low_m"], r["band_high_m"]), []).append(r)
    for (condition, low, high), group in groups.items():
        band = f"{low:g}-{high:g}" if math.isfinite(high) else f"≥ {low:g}"
        pairs = sorted({r["pairs"] for r in group})
        lines.append(f"| {condition} | {band} | {len(group)} | {'/'.join(map(str, pairs))} | "
                     + " | ".join(cell([r[k] for r in group], percent) for k, percent in keys) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", metavar="DIR", help="a 'handreach experiment PLAN --out DIR' folder")
    p.add_argument("--bands", default="0.1,0.2,0.3", help="inner band edges in m (default 0.1,0.2,0.3)")
    p.add_argument("--csv", metavar="FILE", help="write the per-seed, per-band rows to FILE")
    args = p.parse_args(argv)
    rows = collect(Path(args.out), parse_bands(args.bands))
    if args.csv:
        from handreach.runtime.files import atomic_write_text
        atomic_write_text(args.csv, csv_text(rows))
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except HandreachError as exc:
        raise SystemExit(f"by_distance.py: error: {exc}") from None
