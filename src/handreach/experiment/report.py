"""Everything an experiment writes from its finished runs: ``write_outputs``.

DIR/runs.csv, summary.csv, summary.md, comparisons.csv, training.csv, trends.csv and comparisons.md
(``tables``); DIR/figures/*.png (``figures``); DIR/report.md and DIR/report.html: the plan, the summary
table, the comparisons (with the control, along training, trends) and the figures. The HTML is
self-contained (images embedded as base64 PNG); the markdown links the PNGs. Both are built from the
same blocks as the run report (``handreach.outputs.report``), so they say the same thing.

The inputs are checked and every number, table and figure is made in memory before the first file
is written, so bad input (a one-line HandreachError) leaves nothing behind; each file is written
atomically.
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

from ..runtime.files import atomic_write_bytes, atomic_write_text
from . import figures, stats, tables

REPORT_MD = "report.md"
REPORT_HTML = "report.html"


def write_outputs(out_dir, runs, curves, factors, conditions, control, plan_text, margins=None) -> list[Path]:
    """Statistics, tables, figures and report of one experiment into ``out_dir``; returns the written paths.

    ``runs``: one dict per finished run and evaluation point: ``condition``, one key per factor (its config
    key), ``seed``, ``trials`` and one number (or NaN/None) per metric; every other numeric key is a metric.
    ``curves``: {(condition, seed): {"trial_end": array, column: array, ...}} (may be empty).
    ``factors``: {config key: [levels in plan order]}; ``conditions``: {name: {config key: level}} in plan
    order; ``control``: the control condition's name; ``plan_text``: the plan as TOML text (or a dict).
    ``margins``: optional {metric: margin}, the largest difference from the control that would not matter;
    a comparison within it reads "equivalent within ±margin" (``stats.comparisons``).
    """
    from ..outputs.figures import check_writable
    from ..outputs.report import to_html, to_markdown

    exp = stats.experiment(runs, factors, conditions, control)
    results = stats.analyse(exp, margins)
    texts = tables.table_files(results)
    pngs = figures.figure_files(results, curves or {})
    title = report_title(plan_text, out_dir)
    blocks = report_blocks(results, plan_text, list(pngs), title=title)

    out = check_writable(Path(out_dir))
    (out / figures.FIGURE_DIR).mkdir(exist_ok=True)
    written = []
    for name, text in texts.items():
        atomic_write_text(out / name, text)
        written.append(out / name)
    for name, data in pngs.items():
        atomic_write_bytes(out / name, data)
        written.append(out / name)
    atomic_write_text(out / REPORT_MD, to_markdown(blocks))
    atomic_write_text(out / REPORT_HTML, to_html(blocks, out, title=title))
    # A figure of a metric these runs no longer have would sit beside the report as if it belonged to it.
    for stale in (out / figures.FIGURE_DIR).glob("metric_*.png"):
        if stale not in written:
            stale.unlink()
    return written + [out / REPORT_MD, out / REPORT_HTML]


def report_title(plan_text, out_dir) -> str:
    """"handreach experiment: " and the plan's name ([plan] name), else the output folder's name."""
    if isinstance(plan_text, str):
        try:
            plan_text = tomllib.loads(plan_text)
        except tomllib.TOMLDecodeError:
            plan_text = {}
    meta = plan_text.get("plan") if isinstance(plan_text, dict) else None
    name = meta.get("name") if isinstance(meta, dict) else None
    if not isinstance(name, str) or not name.strip():
        name = Path(out_dir).name
    return f"handreach experiment: {name.strip()}"


def _plan_text(plan_text) -> str:
    if isinstance(plan_text, str):
        return plan_text
    return json.dumps(plan_text, indent=2, default=str) + "\n"


def report_blocks(results: stats.Results, plan_text, figure_names, title) -> list:
    exp = results.experiment
    n_runs = len({(r["condition"], r["seed"]) for r in exp.runs})
    points = [f"{t:,}" for t in exp.trials_points]
    points = " and ".join([", ".join(points[:-1]), points[-1]] if len(points) > 1 else points)
    blocks = [("h1", title),
              ("p", f"{len(exp.conditions)} conditions, {n_runs} runs, evaluated at {points} trials; control "
                    f"**{exp.control}**. Tables: `{tables.RUNS_CSV}` (one row per run and evaluation point), "
                    f"`{tables.SUMMARY_CSV}`, `{tables.COMPARISONS_CSV}`, `{tables.TRAINING_CSV}`, "
                    f"`{tables.TRENDS_CSV}`."),
              ("h2", "Plan"), ("code", _plan_text(plan_text)),
              ("h2", "Summary per condition"), *tables.summary_blocks(results, heading="h3"),
              ("h2", "Comparisons with the control"), *tables.comparison_blocks(results),
              ("h2", "Figures")]
    # The learning curves across the page; the metrics' figures side by side (a click enlarges one).
    grid, against = [], "factors' levels" if exp.factors else "conditions"
    for name in figure_names:
        if name == figures.LEARNING_FIGURE:
            caption = "Learning curves per condition"
            blocks.append(("img", name, caption, Path(name).stem, caption))   # handreach.outputs.report's image block
        else:
            metric = Path(name).stem.removeprefix("metric_")
            caption = f"{figures.metric_label(metric)[0]} (`{metric}`) against the {against}"
            grid.append(("img", name, caption, Path(name).stem, caption))
    if grid:
        blocks += [("p", "Each metric's figure; click one to see it at full width."), ("grid", grid)]
    return blocks
