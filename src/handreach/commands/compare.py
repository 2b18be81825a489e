"""handreach compare RUN [--pairs CSV] [--no-fig3] [--out DIR] [--end reach|target] [--intervals N]

A thin wrapper: the comparison itself is ``handreach.human.compare.compare_run``."""
from __future__ import annotations


def add_parser(sub):
    from ..human import END_MODES, INTERVALS_RANGE
    p = sub.add_parser("compare", help="compare learned reaches with minimum-jerk, minimum-torque-change "
                                       "and minimum-time models",
                       description="Reach the 12 start/target combinations of the paper's Fig. 3 (and the pairs "
                                   "of --pairs) with the learned policy of RUN, solve the three models of human "
                                   "reaching for the same arm and pair, and write compare.csv, compare.json, "
                                   "compare.md and figures to DIR. Definitions: docs/human-models.md.")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train' or 'handreach baseline'")
    p.add_argument("--pairs", metavar="CSV", help="more pairs, columns hand_x,hand_y,target_x,target_y")
    p.add_argument("--no-fig3", action="store_true", help="leave out the 12 pairs of Fig. 3 (needs --pairs)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/compare; created)")
    p.add_argument("--end", choices=END_MODES, default="reach",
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
    from ..human.compare import compare_run
    summary, _, out = compare_run(args.run_dir, pairs_path=args.pairs, fig3=not args.no_fig3, out=args.out,
                                  end=args.end, intervals=args.intervals, mtc_limits=args.mtc_limits,
                                  figures=not args.no_figures)
    print(f"{summary['reached']}/{summary['n']} pairs reached; models ok: "
          + ", ".join(f"{k} {summary[k]['ok']}/{summary['n']}" for k in ("mj", "mtc", "mt", "mtr")))
    print(f"-> {out}/compare.csv, compare.json, compare.md" + ("" if args.no_figures else ", figures"))
    return 0
