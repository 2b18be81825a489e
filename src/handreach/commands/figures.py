"""handreach figures RUN [--out DIR] [--only NAMES] [--pdf] [--dpi N] [--width W] [--style S] [--log-x]"""
from __future__ import annotations

import time

FIGURE_HELP = "fig3, fig4, fig5, fig6, fig7, fig8, learning, animation"


def add_parser(sub):
    from ..outputs.figures import DEFAULT_DPI, DPI_RANGE, STYLES, WIDTHS
    p = sub.add_parser("figures", help="draw every figure of the paper from a trained run",
                       description="Draw the paper's Figs. 3-8, the learning curves and an animation from the run "
                                   "folder RUN, with the same simulation as training. PNG (PDF with --pdf) and "
                                   "animation.gif go to DIR (default RUN/figures).")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train' or 'handreach baseline'")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/figures; created)")
    p.add_argument("--only", metavar="NAMES", help=f"comma-separated figures to draw (default: all): {FIGURE_HELP}")
    p.add_argument("--pdf", action="store_true", help="also write each figure as PDF")
    p.add_argument("--dpi", type=int, metavar="N",
                   help=f"PNG resolution, {DPI_RANGE[0]}..{DPI_RANGE[1]} dots per inch (default {DEFAULT_DPI})")
    p.add_argument("--width", metavar="W",
                   help="figure width: " + ", ".join(f"{k} ({v} in)" for k, v in WIDTHS.items())
                        + " journal column, or inches; the height keeps each figure's aspect "
                          "(default: each figure's own size)")
    p.add_argument("--style", choices=tuple(STYLES), default="default",
                   help="'paper': 7-8 pt type and thin lines for print at the figure's size (default: default)")
    p.add_argument("--log-x", action="store_true", help="learning curves against trials on a log axis")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..outputs.figures import make_figures, parse_names
    t0 = time.perf_counter()
    names = parse_names(args.only)   # a bad name fails before anything is loaded or computed
    results = make_figures(args.run_dir, args.out, names=names, pdf=args.pdf, dpi=args.dpi, width=args.width,
                           style=args.style, log_x=args.log_x)
    for name, result in results.items():
        if "skipped" in result:
            print(f"{name}: skipped ({result['skipped']})")
        else:
            print(f"{name}: " + ", ".join(str(p) for p in result["paths"]))
    print(f"{sum('paths' in r for r in results.values())} figure(s) in {time.perf_counter() - t0:.1f} s")
    return 0
