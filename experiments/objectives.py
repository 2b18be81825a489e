"""What each objective allows at best: the optimal reach of the arm of Table 1 under
each objective, re-simulated by the core and measured by both human-like rules.

For the 12 Fig. 3 pairs and ``--n`` random pairs (``evaluation.random_pairs``, seed
``--seed``, the evaluation's own sampler), each objective of ``OBJECTIVES`` is solved
(``human.minimum_time.solve``: minimum time and time plus effort at three weights, each
also through the actuator's 40 ms lag, minimum time and the two faster weights also
through the second-order actuator, each ended at the paper's touch or at rest; and
``human.torque_change.solve`` over a fixed duration for reference), re-simulated by the
core, sampled at the evaluation step (0.01 s, the nearest step that divides the
duration: ``human.trajectory.resample``) and measured with ``metrics.movement_metrics``.

Writes into ``--out`` (default docs/results/objectives/): ``objectives.csv`` (one row per
objective and pair: status, T, effort, the metrics read by the table and both flags, 6
significant digits; not committed),
``summary.csv`` and ``summary.md`` (one row per objective: solved pairs, human-like by the
movement rule and the t0 rule over the solved ones, medians over them of time to peak
speed and acceleration on the movement, peak/mean, bell rmse, path ratio, movement time
and T; and each criterion's pass rate).

``--only A,B`` solves only the objectives whose names contain A or B and merges their
rows into the files already in ``--out``: the other objectives' rows are kept as they
are, character for character, and the header gains the command and wall time of
this run.

    python experiments/objectives.py [--n 100] [--seed 2026] [--jobs 2] [--intervals 60] [--only lag2]
"""
from __future__ import annotations

import argparse
import csv
import io
import math
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from handreach.analysis import metrics
from handreach.config import Config
from handreach.errors import HandreachError
from handreach.analysis.evaluation import random_pairs
from handreach.human import minimum_time, torque_change
from handreach.human.trajectory import resample
from handreach.model.pairs import fig3_pairs

LAG = 0.04                    # s, the actuator lag of configs/human-like.toml
# The second-order actuator: an activation stage of 30 ms (docs/readings.md: tau_a about
# 0.03-0.04 s) before the same 40 ms force lag, so that its rows differ from the 40 ms
# lag's by the added stage alone.
ACTIVATION = 0.03             # s
LAG2_EFFORTS = (0.01, 0.3)    # the weights at which the 40 ms lag came closest to a bell
LAG2_LABEL = f"the {1000 * ACTIVATION:g} + {1000 * LAG:g} ms second-order actuator"
EFFORTS = (0.01, 0.3, 10.0)   # 1/(N^2 m^2): nearly minimum time, between, slow
TORQUE_CHANGE_DURATION = 0.5  # s, minimum torque change to rest at the target

# (name, description, solver keyword arguments); torque change has 'duration'.
OBJECTIVES = (
    [("time_touch", "minimum time to the touch (the paper's)", dict(end="touch")),
     ("time_rest", "minimum time to rest", dict(end="rest"))]
    + [(f"effort{w:g}_{end}", f"time + {w:g} ‖τ‖², to {'the touch' if end == 'touch' else 'rest'}",
        dict(end=end, effort=w)) for w in EFFORTS for end in ("touch", "rest")]
    + [(f"lag_time_{end}", f"minimum time through the 40 ms lag, to {'the touch' if end == 'touch' else 'rest'}",
        dict(end=end, time_constant=LAG)) for end in ("touch", "rest")]
    + [(f"lag_effort{w:g}_{end}",
        f"time + {w:g} ‖τ‖² through the 40 ms lag, to {'the touch' if end == 'touch' else 'rest'}",
        dict(end=end, effort=w, time_constant=LAG)) for w in EFFORTS for end in ("touch", "rest")]
    + [(f"lag2_time_{end}", f"minimum time through {LAG2_LABEL}, to {'the touch' if end == 'touch' else 'rest'}",
        dict(end=end, time_constant=LAG, activation_time_constant=ACTIVATION)) for end in ("touch", "rest")]
    + [(f"lag2_effort{w:g}_{end}",
        f"time + {w:g} ‖τ‖² through {LAG2_LABEL}, to {'the touch' if end == 'touch' else 'rest'}",
        dict(end=end, effort=w, time_constant=LAG, activation_time_constant=ACTIVATION))
       for w in LAG2_EFFORTS for end in ("touch", "rest")]
    + [("torque_change", f"minimum torque change, {TORQUE_CHANGE_DURATION} s to rest (reference)",
        dict(duration=TORQUE_CHANGE_DURATION))])

MEASURES = ("n_peaks", "movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio",
            "movement_peak_to_mean_speed_ratio", "movement_bell_rmse", "path_length_ratio", "movement_time_s",
            "time_to_peak_ratio", "time_to_peak_accel_ratio", "peak_to_mean_speed_ratio")
ROW_COLUMNS = ("objective", "pair", "source", "hand_x", "hand_y", "target_x", "target_y", "status", "T_s",
               "effort", "node_error", *MEASURES, "human_like", "human_like_t0")
MEDIANS = (("time to peak speed", "movement_time_to_peak_ratio"),
           ("time to peak accel", "movement_time_to_peak_accel_ratio"),
           ("peak/mean", "movement_peak_to_mean_speed_ratio"), ("bell rmse", "movement_bell_rmse"),
           ("path ratio", "path_length_ratio"), ("movement time [s]", "movement_time_s"), ("T [s]", "T_s"))

_CONTEXT = {}


def _init(intervals, objectives=OBJECTIVES):
    config = Config()
    _CONTEXT.update(p=config.arm_params(), hp=config.task_params(), dt=config.task.eval_dt, intervals=intervals,
                    objectives=objectives)


def select(only):
    """The objectives whose names contain one of the comma-separated ``only`` (all for None),
    or a one-line error naming the allowed names."""
    if only is None:
        return OBJECTIVES
    parts = [part for part in only.split(",") if part]
    chosen = tuple(o for o in OBJECTIVES if any(part in o[0] for part in parts))
    if not chosen:
        raise HandreachError(f"--only {only!r} matches no objective; names: "
                             + ", ".join(name for name, _, _ in OBJECTIVES))
    return chosen


def solve_one(name, kwargs, start, target):
    """The objective's re-simulated Trajectory for one pair."""
    c = _CONTEXT
    if "duration" in kwargs:
        return torque_change.solve(start, target, kwargs["duration"], c["p"], intervals=c["intervals"])
    return minimum_time.solve(start, target, c["p"], c["hp"], intervals=c["intervals"], **kwargs)


def measure(traj, target):
    """The movement metrics of a trajectory sampled at the evaluation step."""
    t, hand, speed = resample(traj, _CONTEXT["dt"])
    return metrics.movement_metrics(t, hand, speed, target=target)


def pair_rows(job):
    index, source, (hx, hy, tx, ty) = job
    rows = []
    for name, _, kwargs in _CONTEXT["objectives"]:
        row = dict.fromkeys(ROW_COLUMNS, "")
        row.update(objective=name, pair=index, source=source, hand_x=hx, hand_y=hy, target_x=tx, target_y=ty)
        try:
            traj = solve_one(name, kwargs, (hx, hy), (tx, ty))
        except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:   # a solver crash is that pair's status
            row["status"] = f"error: {type(exc).__name__}"
            rows.append(row)
            continue
        row["status"] = traj.status
        if traj.ok:
            m = measure(traj, (tx, ty))
            row.update(T_s=traj.duration, effort=traj.info.get("effort", ""), node_error=traj.info.get("node_error"),
                       **{k: m[k] for k in MEASURES}, human_like=int(m["human_like"]),
                       human_like_t0=int(m["human_like_t0"]))
        rows.append(row)
    return rows


def summarize(rows, objectives=OBJECTIVES):
    out = []
    for name, description, _ in objectives:
        mine = [r for r in rows if r["objective"] == name]
        ok = [r for r in mine if r["status"] == "ok"]
        s = dict(objective=name, description=description, pairs=len(mine), solved=len(ok))
        s["human_like"] = float(np.mean([r["human_like"] for r in ok])) if ok else math.nan
        s["human_like_t0"] = float(np.mean([r["human_like_t0"] for r in ok])) if ok else math.nan
        for label, key in MEDIANS:
            values = np.array([float(r[key]) for r in ok], dtype=float)
            values = values[np.isfinite(values)]
            s[key] = float(np.median(values)) if values.size else math.nan
        if ok:
            m = {k: np.array([float(r[k]) for r in ok]) for k in metrics.HUMAN_RULE_COLUMNS["movement"]}
            for criterion, passed in metrics.human_like_criteria(m).items():
                s[f"pass: {criterion}"] = float(np.mean(passed))
        out.append(s)
    return out


def markdown(summary, header, kept=({}, {})):
    """The two tables, one line per objective in the order of ``OBJECTIVES``: from
    ``summary``, or for an objective not in it its line in ``kept`` (per table,
    description -> line, as ``table_lines`` reads them), unchanged."""
    head = ["objective", "solved", "human-like", "human-like (t0 rule)"] + [label for label, _ in MEDIANS]
    criteria = [k for k in summary[0] if k.startswith("pass: ")]
    new = ({}, {})
    for s in summary:
        new[0][s["description"]] = "| " + " | ".join(
            [s["description"], f"{s['solved']}/{s['pairs']}", f"{100 * s['human_like']:.1f} %",
             f"{100 * s['human_like_t0']:.1f} %"] + [f"{s[key]:.3f}" for _, key in MEDIANS]) + " |"
        new[1][s["description"]] = "| " + s["description"] + " | " + " | ".join(
            f"{100 * s[c]:.0f} %" if c in s else "–" for c in criteria) + " |"

    def rows(table):
        return [new[table].get(d, kept[table].get(d)) for _, d, _ in OBJECTIVES
                if d in new[table] or d in kept[table]]

    lines = [header, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + rows(0)
    lines += ["", "Share of the solved pairs that pass each criterion of the movement rule alone:", "",
              "| objective | " + " | ".join(c[6:] for c in criteria) + " |", "|" + "---|" * (len(criteria) + 1)]
    return "\n".join(lines + rows(1)) + "\n"


def table_lines(text):
    """(header, kept) of a summary.md: the text before its first table, and per table the
    line of each objective by its description."""
    header, _, rest = text.partition("\n\n| objective")
    kept = ({}, {})
    table = -1
    for line in ("| objective" + rest).splitlines():
        if line.startswith("| objective"):
            table += 1
        elif line.startswith("| ") and table < 2:
            kept[table][line[2:].split(" | ")[0]] = line
    return header, kept


def merged_rows(path, new_rows, names):
    """The rows of the CSV at ``path`` (as text, unchanged) of the objectives not in
    ``names``, with ``new_rows`` in their place, in the order of ``OBJECTIVES``."""
    old = list(csv.DictReader(io.StringIO(path.read_text()))) if path.exists() else []
    order = {name: i for i, (name, _, _) in enumerate(OBJECTIVES)}
    rows = [r for r in old if r["objective"] not in names and r["objective"] in order] + list(new_rows)
    return sorted(rows, key=lambda r: order[r["objective"]])   # stable: pairs keep their order


def to_csv(rows, columns):
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()} for row in rows)
    return buffer.getvalue()


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=100, help="random pairs (default 100)")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the random pairs (default 2026)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--intervals", type=int, default=60)
    parser.add_argument("--out", default="docs/results/objectives")
    parser.add_argument("--only", default=None,
                        help="comma-separated parts of objective names: solve only those and merge into --out")
    args = parser.parse_args()
    objectives = select(args.only)
    config = Config()
    jobs = [(i, "fig3", tuple(row)) for i, row in enumerate(fig3_pairs())]
    jobs += [(12 + i, "random", tuple(row)) for i, row in enumerate(random_pairs(config, args.n, args.seed))]
    t0 = time.perf_counter()
    rows = []
    with Pool(args.jobs, initializer=_init, initargs=(args.intervals, objectives)) as pool:
        for done, pair in enumerate(pool.imap(pair_rows, jobs), 1):
            rows += pair
            print(f"pair {done}/{len(jobs)} done, {time.perf_counter() - t0:.0f} s", flush=True)
    wall = time.perf_counter() - t0
    summary = summarize(rows, objectives)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = f"python experiments/objectives.py --n {args.n} --seed {args.seed} --jobs {args.jobs}"
    if args.intervals != 60:
        command += f" --intervals {args.intervals}"
    if args.only is None:
        (out / "objectives.csv").write_text(to_csv(rows, ROW_COLUMNS))
        (out / "summary.csv").write_text(to_csv(summary, list(summary[0].keys())))
        header = (f"The optimal reach under each objective: the 12 Fig. 3 pairs and {args.n} random pairs "
                  f"(`evaluation.random_pairs`, seed {args.seed}), {args.intervals} control intervals, re-simulated "
                  f"by the core and sampled at {config.task.eval_dt} s; medians over the solved pairs. "
                  f"`{command}`: {wall:.0f} s wall.")
        text = markdown(summary, header)
    else:
        names = {name for name, _, _ in objectives}
        summary_path = out / "summary.csv"
        old_columns = next(csv.reader(io.StringIO(summary_path.read_text()))) if summary_path.exists() else []
        columns = old_columns + [k for k in summary[0] if k not in old_columns]
        (out / "objectives.csv").write_text(to_csv(merged_rows(out / "objectives.csv", rows, names), ROW_COLUMNS))
        summary_path.write_text(to_csv(merged_rows(summary_path, summary, names), columns))
        old_header, kept = table_lines((out / "summary.md").read_text()) if (out / "summary.md").exists() \
            else ("", ({}, {}))
        note = f"The rows of `--only {args.only}`: `{command} --only {args.only}`: {wall:.0f} s wall."
        paragraphs = [p for p in old_header.split("\n\n") if p and not p.startswith(f"The rows of `--only {args.only}`")]
        text = markdown(summary, "\n\n".join(paragraphs + [note]), kept)
    (out / "summary.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
