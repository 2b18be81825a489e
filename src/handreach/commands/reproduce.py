"""handreach reproduce [--out RUN]: the paper's settings, 1,000,000 trials, evaluation, summary, report."""
from __future__ import annotations

import time


def add_parser(sub):
    p = sub.add_parser("reproduce", help="the paper end to end: train 1,000,000 trials, evaluate, report",
                       description="Train with the paper's settings (the default config), evaluate on 1,000 "
                                   "random pairs at dt 0.01 s, write RUN/report.md and report.html, and print a "
                                   "summary. Resumes if RUN holds a partial reproduce run of the same seed.")
    p.add_argument("--out", default="runs/reproduce", metavar="RUN", help="run folder (default: runs/reproduce)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="training seed (default 0)")
    p.add_argument("--trials", type=int, metavar="N", help="override the 1,000,000-trial budget")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args) -> int:
    from pathlib import Path

    from ..config import Config
    from ..outputs.report import write_report
    from ..learning.runs import CHECKPOINT_FILE, CONFIG_FILE
    from ..learning.training import train
    from ..reachers import evaluate_run
    from .evaluate import format_summary, human_like_line

    t0 = time.perf_counter()
    config = Config().replace("training", seed=args.seed)
    out = Path(args.out)
    resume = (out / CHECKPOINT_FILE).exists() or (out / CONFIG_FILE).exists()
    summary = train(args.out, config, resume=resume, trials=args.trials,
                    progress=not args.quiet)
    train_seconds = time.perf_counter() - t0
    evaluation, rows, _, _ = evaluate_run(args.out)
    print(f"trained {summary['trials']:,} trials ({summary['steps']:,} steps) in {train_seconds:.1f} s, "
          f"{summary['us_per_step']:.2f} us per learning step" if summary["us_per_step"] else
          f"run already trained: {summary['trials']:,} trials")
    print(format_summary(evaluation))
    print(human_like_line(evaluation))
    md_path, html_path = write_report(args.out, random_evaluation=(evaluation, rows))
    print(f"report -> {md_path}, {html_path}")
    print(f"reproduce took {time.perf_counter() - t0:.1f} s in all -> {args.out}")
    return 0
