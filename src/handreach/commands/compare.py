"""handreach compare RUN [--pairs CSV] [--no-fig3] [--out DIR] [--end reach|target] [--intervals N]"""
from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path

from ..errors import HandreachError

INTERVALS_RANGE = (10, 400)


def add_parser(sub):
    p = sub.add_parser("compare", help="compare learned reaches with minimum-jerk, minimum-torque-change "
                                       "and minimum-time models",
                       description="Reach the 12 start/target combinations of the paper's Fig. 3 (and the pairs "
                                   "of --pairs) with the learned policy of RUN, solve the three models of human "
                                   "reaching for the same arm and pair, and write compare.csv, compare.json, "
                                   "compare.md and figures to DIR. Definitions: docs/human-models.md.")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train'")
    p.add_argument("--pairs", metavar="CSV", help="more pairs, columns hand_x,hand_y,target_x,target_y")
    p.add_argument("--no-fig3", action="store_true", help="leave out the 12 pairs of Fig. 3 (needs --pairs)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/compare; created)")
    p.add_argument("--end", choices=("reach", "target"), default="reach",
                   help="end point of the minimum-jerk and minimum-torque-change reaches: where the learned "
                        "hand stopped (default) or the target centre")
    p.add_argument("--intervals", type=int, default=60, metavar="N",
                   help=f"control intervals of the optimal-control solvers, {INTERVALS_RANGE[0]}.."
                        f"{INTERVALS_RANGE[1]} (default 60)")
    p.add_argument("--mtc-limits", action="store_true",
                   help="the minimum-torque-change reach also obeys the arm's torque, velocity and joint limits "
                        "(Uno et al. pose it without; default: without)")
    p.add_argument("--no-figures", action="store_true", help="write the tables only")
    p.set_defaults(run=run)


def run(args) -> int:
    summary, out = compare_run(args.run_dir, pairs_path=args.pairs, fig3=not args.no_fig3, out=args.out,
                               end=args.end, intervals=args.intervals, mtc_limits=args.mtc_limits,
                               figures=not args.no_figures)
    print(f"{summary['reached']}/{summary['n']} pairs reached; models ok: "
          + ", ".join(f"{k} {summary[k]['ok']}/{summary['n']}" for k in ("mj", "mtc", "mt", "mtr")))
    print(f"-> {out}/compare.csv, compare.json, compare.md" + ("" if args.no_figures else ", figures"))
    return 0


def compare_run(run_dir, pairs_path=None, fig3=True, out=None, end="reach", intervals=60, mtc_limits=False,
                figures=True, progress=True):
    """Run the comparison and write its files; returns (summary, output folder)."""
    from ..evaluation import read_pairs
    from ..files import atomic_write_text
    from ..human import compare
    from ..human.symbolic import casadi
    from ..pairs import fig3_pairs
    from ..policy import Policy

    casadi()   # fail early, with the install hint, if the solvers cannot run
    policy = Policy.load(run_dir)
    config = policy.config
    if not INTERVALS_RANGE[0] <= intervals <= INTERVALS_RANGE[1]:
        raise HandreachError(f"--intervals {intervals}: allowed {INTERVALS_RANGE[0]}..{INTERVALS_RANGE[1]}")
    if end not in compare.END_MODES:
        raise HandreachError(f"--end {end}: allowed {', '.join(compare.END_MODES)}")
    pairs, sources = [], []
    if fig3:
        pairs += list(fig3_pairs())
        sources += ["fig3"] * len(pairs)
    if pairs_path:
        extra = read_pairs(pairs_path, config)
        pairs += list(extra)
        sources += ["pairs"] * len(extra)
    if not pairs:
        raise HandreachError("--no-fig3 without --pairs: no pairs to compare")
    out = Path(out) if out else Path(run_dir) / "compare"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HandreachError(f"--out {out}: cannot create folder ({exc.strerror})") from None

    p, hp, dt = policy.arm_params, policy.task_params, config.task.eval_dt
    rows, reaches, all_models = [], [], []
    t0 = time.perf_counter()
    for index, ((hx, hy, tx, ty), source) in enumerate(zip(pairs, sources)):
        reach = policy.reach((hx, hy), (tx, ty), dt=dt)
        models = compare.solve_models(reach, p, hp, end=end, intervals=intervals, mtc_limits=mtc_limits)
        row = compare.pair_row(index, source, reach, models, end=end)
        rows.append(row)
        reaches.append(reach)
        all_models.append(models)
        if progress:
            print(f"pair {index}: ({hx:.3f}, {hy:.3f}) -> ({tx:.3f}, {ty:.3f}) {reach.outcome}; "
                  + ", ".join(f"{k} {m.status if m.ok else 'NOT OK'}" for k, m in models.items()), flush=True)
        if figures:
            from ..human import figures as figs
            figs.pair_figure(out / f"pair_{index:02d}.png", reach, models, hp.speed_limit, hp.touch_size,
                             title=f"pair {index}: ({hx:.2f}, {hy:.2f}) → ({tx:.2f}, {ty:.2f}), {reach.outcome}")
    summary = compare.summarize(rows)
    summary.update(run=str(run_dir), dt=dt, end=end, intervals=intervals, mtc_limits=mtc_limits,
                   pairs_file=pairs_path,
                   wall_s=time.perf_counter() - t0)
    if figures:
        from ..human import figures as figs
        figs.summary_figure(out / "summary.png", reaches, all_models, rows, hp.touch_size)
    details = [{k: _clean(m.info) for k, m in models.items()} for models in all_models]
    atomic_write_text(out / "compare.csv", _csv(rows, compare.columns()))
    atomic_write_text(out / "compare.json", json.dumps(_clean(dict(summary=summary, rows=rows, solver=details)),
                                                       indent=2) + "\n")
    header = (f"Learned reach vs models of human reaching: run `{run_dir}`, dt {dt} s, minimum jerk and minimum "
              f"torque change end at {'the learned end point' if end == 'reach' else 'the target'}"
              f"{', minimum torque change within the arm limits' if mtc_limits else ''}, "
              f"{intervals} solver intervals.\n")
    atomic_write_text(out / "compare.md", compare.markdown(rows, summary, header))
    return summary, out


def _csv(rows, cols) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(cols)
    for r in rows:
        writer.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    return buffer.getvalue()


def _clean(value):
    """JSON-ready: NaN and infinity to null, numpy scalars to Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
