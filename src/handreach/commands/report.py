"""handreach report RUN [--n N]"""
from __future__ import annotations

import sys
import time


def add_parser(sub):
    p = sub.add_parser("report", help="write RUN/report.md and RUN/report.html: summary, metrics, figures, config",
                       description="Evaluate the run on the 12 Fig. 3 pairs and on N random pairs, draw every "
                                   "figure into RUN/figures, and write RUN/report.md (relative image links) and "
                                   "RUN/report.html (self-contained). It opens with the paper's claims beside this "
                                   "run's numbers (from RUN/evaluation.json if present) and includes the comparison "
                                   "of 'handreach compare' (RUN/compare/compare.json) if present.")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train' or 'handreach baseline'")
    p.add_argument("--n", type=int, metavar="N", help="random pairs (default: evaluation.n of the config)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..outputs.report import write_report
    t0 = time.perf_counter()
    progress = None if args.quiet else (lambda message: print(message, file=sys.stderr, flush=True))
    md_path, html_path = write_report(args.run_dir, n=args.n, progress=progress)
    print(f"report -> {md_path}, {html_path} ({time.perf_counter() - t0:.1f} s)")
    return 0
