"""handreach figures RUN [--out DIR] [--only NAMES] [--pdf]"""
from __future__ import annotations

import time

FIGURE_HELP = "fig3, fig4, fig5, fig6, fig7, fig8, learning, animation"


def add_parser(sub):
    p = sub.add_parser("figures", help="draw every figure of the paper from a trained run",
                       description="Draw the paper's Figs. 3-8, the learning curves and an animation from the run "
                                   "folder RUN, with the same simulation as training. PNG (PDF with --pdf) and "
                                   "animation.gif go to DIR (default RUN/figures).")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train'")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/figures; created)")
    p.add_argument("--only", metavar="NAMES", help=f"comma-separated figures to draw (default: all): {FIGURE_HELP}")
    p.add_argument("--pdf", action="store_true", help="also write each figure as PDF")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..figures import make_figures, parse_names
    t0 = time.perf_counter()
    names = parse_names(args.only)   # a bad name fails before anything is loaded or computed
    results = make_figures(args.run_dir, args.out, names=names, pdf=args.pdf)
    for name, result in results.items():
        print(f"{name}: " + ", ".join(str(p) for p in result["paths"]))
    print(f"{len(results)} figure(s) in {time.perf_counter() - t0:.1f} s")
    return 0
