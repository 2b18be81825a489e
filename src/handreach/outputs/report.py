"""The run report (``handreach report``): RUN/report.md and a self-contained RUN/report.html.

Contents, in order: a summary box (the paper's claims beside what this run
shows, from RUN/evaluation.json when there is one, else from the report's own
evaluation), a table of contents, the training facts (train.json) and learning
curve, the movement metrics (``handreach.analysis.metrics``, docs/metrics.md) for the 12
Fig. 3 pairs and over random pairs (``handreach.analysis.evaluation``, the same code as
``handreach evaluate``), every figure of the paper (``handreach.outputs.figures``, drawn
into RUN/figures) with one caption each, the comparison with human reaching
models (the data of ``handreach compare``: RUN/compare/compare.json, or what the
caller passes) and the config. The markdown links the images relatively; the
HTML embeds them.

Both files are built from one list of blocks, so they always say the same thing:
  ("h1" | "h2" | "h3", text)        heading (its anchor: ``anchor(text)``)
  ("p", text)                       paragraph (inline `code`, **bold**, [link](url))
  ("table", header, rows)           table of strings
  ("img", path, caption, anchor, title)  image (path relative to RUN) with its one visible
                                    caption; ``title`` names it in the table of contents
  ("code", text)                    preformatted text
  ("toc", [(level, text, anchor)])  table of contents
  ("box", blocks)                   the blocks inside a framed box
  ("grid", blocks)                  images side by side (HTML; a click enlarges one), one after another (markdown)
"""
from __future__ import annotations

import base64
import html
import json
import math
import re
from pathlib import Path

import numpy as np

from ..analysis import metrics
from ..errors import HandreachError
from ..analysis.evaluation import random_pairs
from ..runtime.files import atomic_write_text
from ..model.pairs import fig3_pairs
from ..learning.runs import CONFIG_FILE, TRAIN_FILE

REPORT_MD = "report.md"
REPORT_HTML = "report.html"
EVALUATION_JSON = "evaluation.json"   # what ``handreach evaluate`` writes by default
COMPARE_FIGURE_CAPTION = "Learned reaches beside the models of human reaching (handreach compare)"

# (row key, column title, digits)
METRIC_COLUMNS = (("time_s", "time [s]", 2), ("path_length_ratio", "path ratio", 3),
                  ("deviation_ratio", "deviation / chord", 3), ("n_peaks", "speed peaks", 0),
                  ("peak_speed", "peak speed [m/s]", 3), ("time_to_peak_ratio", "time to peak / time", 2),
                  ("bell_rmse", "bell RMSE", 3))

# The standard metrics of a speed curve's shape the summary box shows for "bell-shaped"
# (docs/metrics.md), each beside its value for a minimum-jerk bell.
BELL_METRICS = (("time_to_peak_ratio", "time to peak / time", 2), ("peak_to_mean_speed_ratio", "peak / mean speed", 3),
                ("sparc", "SPARC", 2), ("ldlj", "LDLJ", 1))


def write_report(run_dir, n: int | None = None, progress=None, random_evaluation=None,
                 comparison=None) -> tuple[Path, Path]:
    """Evaluate, draw and write RUN/report.md and RUN/report.html; returns their paths.

    ``n``: random evaluation pairs (default: evaluation.n of the run's config, seed evaluation.seed).
    ``progress``: optional callable taking a one-line message.
    ``random_evaluation``: (summary, rows) of ``evaluate_run`` on those default pairs,
    when the caller has just made it (``reproduce``), so they are not reached twice.
    ``comparison``: {"summary", "rows"} of ``human.compare.compare_run``; default: read
    from RUN/compare/compare.json if it is there.
    """
    from .figures import FIGURE_DIR, FIGURES, check_writable, make_figures
    from ..human.compare import COMPARE_DIR, load_comparison
    from ..reachers import load_any

    say = progress or (lambda message: None)
    run_dir = Path(run_dir)
    policy = load_any(run_dir)
    check_writable(run_dir)
    config = policy.config
    n = config.evaluation.n if n is None else int(n)
    if n < 1:
        raise HandreachError(f"--n {n}: must be at least 1")
    dt = config.task.eval_dt
    # Read the optional inputs before anything is written: a corrupt one stops here.
    saved_summary = read_evaluation_summary(run_dir)
    if comparison is None:
        comparison = load_comparison(run_dir / COMPARE_DIR)

    def evaluate(pairs):
        return policy.evaluate_rows(pairs, dt)
    if random_evaluation is not None and random_evaluation[0]["n"] == n and random_evaluation[0]["dt"] == dt:
        random_summary, random_rows = random_evaluation
        say("evaluating the 12 Fig. 3 pairs")
    else:
        say(f"evaluating {n} random pairs and the 12 Fig. 3 pairs")
        random_summary, random_rows = evaluate(random_pairs(config, n, config.evaluation.seed))
    _, fig3_rows = evaluate(fig3_pairs())
    say("drawing the figures")
    figures = make_figures(run_dir, run_dir / FIGURE_DIR, policy=policy, eval_rows=random_rows, reuse=True)
    reused = [name for name, result in figures.items() if result.get("reused")]
    if reused:
        say(f"kept {len(reused)} figure(s) already drawn and newer than the run: {', '.join(reused)}")

    blocks = [("h2", "Training"), *_training_blocks(run_dir, figures.get("learning"), FIGURES["learning"][1])]
    blocks += [("h2", "Movement metrics"), ("h3", "The 12 combinations of Fig. 3")]
    blocks.append(("table", ["#", "start → target", "outcome"] + [c[1] for c in METRIC_COLUMNS]
                   + ["straight", "bell-shaped"], [_pair_row(r) for r in fig3_rows]))
    blocks += [("h3", f"{n} random pairs (seed {config.evaluation.seed})"),
               ("p", _rates_text(random_summary)),
               ("table", ["metric (reached pairs)", "mean", "median", "90th percentile"],
                _summary_rows(random_summary)),
               ("p", _rules_text())]
    blocks.append(("h2", "Figures"))
    for name, result in figures.items():
        if name == "learning":
            continue
        if "skipped" in result:
            blocks.append(("p", f"{FIGURES[name][1].split(':')[0]} is not drawn: {result['skipped']}."))
            continue
        caption = " ".join([FIGURES[name][1] + "."] + _figure_notes(name, result["summary"]))
        blocks.append(("img", result["paths"][0].relative_to(run_dir).as_posix(), caption, name, FIGURES[name][1]))
    blocks += _compare_blocks(run_dir, comparison, COMPARE_DIR)
    blocks += [("h2", "Config"), ("p", f"`{CONFIG_FILE}` of the run:"),
               ("code", (run_dir / CONFIG_FILE).read_text(encoding="utf-8"))]

    title = report_title(run_dir, policy)
    head = [("h1", title),
            ("p", f"Run folder `{run_dir}`. Reaches without exploration from rest at dt = {dt} s, "
                  f"with the same compiled simulation as training. Metric definitions: `docs/metrics.md`."),
            ("box", summary_blocks(*(saved_summary or (random_summary, f"this report's {n} random pairs"))))]
    blocks = head + [("toc", table_of_contents(blocks))] + blocks

    md_path, html_path = run_dir / REPORT_MD, run_dir / REPORT_HTML
    atomic_write_text(md_path, to_markdown(blocks))
    atomic_write_text(html_path, to_html(blocks, run_dir, title=title))
    return md_path, html_path


def report_title(run_dir: Path, reacher) -> str:
    """The report's title: the folder's name, and for anything but the paper's learner (a
    baseline) what it is (``Reacher.description``)."""
    title = f"handreach report: {Path(run_dir).name}"
    return title if reacher.kind == "paper" else f"{title} ({reacher.description})"


# ---- the summary box --------------------------------------------------------------------------

def read_evaluation_summary(run_dir: Path):
    """(summary, where from) of RUN/evaluation.json, None if there is none; a file that
    is not a summary object is a one-line error naming it."""
    path = Path(run_dir) / EVALUATION_JSON
    if not path.is_file():
        return None
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise HandreachError(f"{path}: not a readable evaluation summary ({exc}); "
                             f"run 'handreach evaluate' again or remove it") from None
    if not isinstance(summary, dict):
        raise HandreachError(f"{path}: not an evaluation summary (a JSON object is expected); "
                             f"run 'handreach evaluate' again or remove it")
    n, pairs = summary.get("n"), summary.get("pairs")
    return summary, f"`{EVALUATION_JSON}`" + (f" ({n} pairs" + (f", {pairs}" if pairs else "") + ")" if n else "")


def _number(summary: dict, key: str, stat: str | None = None):
    """summary[key] (or summary[key][stat]) if it is a finite number, else None."""
    value = summary.get(key)
    if stat is not None:
        value = value.get(stat) if isinstance(value, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def minimum_jerk_reference() -> dict:
    """The shape metrics of a minimum-jerk reach (0.2 m in 0.5 s at dt 0.01 s), as
    ``metrics.movement_metrics`` measures them: the bell the summary box compares with."""
    from ..human.minimum_jerk import hand_trajectory
    t = np.linspace(0.0, 0.5, 51)
    hand, velocity, _ = hand_trajectory((0.0, 0.0), (0.2, 0.0), 0.5, t)
    return metrics.movement_metrics(t, hand, np.hypot(velocity[:, 0], velocity[:, 1]))


def summary_blocks(summary: dict, source: str) -> list:
    """The summary box: the paper's claims beside this run's numbers. A row whose
    numbers the summary lacks is left out."""
    def pct(v):
        return f"{100 * v:.1f} %"

    rows = []
    success = _number(summary, "success_rate")
    if success is not None:
        rest = [f"{label} {pct(v)}" for label, v in (("penalty", _number(summary, "penalty_rate")),
                                                     ("time-out", _number(summary, "timeout_rate")))
                if v is not None]
        rows.append(["reaching", "after learning the hand reaches the target (Figs. 3, 7)",
                     f"success {pct(success)}" + (f" ({', '.join(rest)})" if rest else "")])
    straight = _number(summary, "straight_fraction")
    if straight is not None:
        ratio = _number(summary, "path_length_ratio", "median")
        rows.append(["straight path", "the hand path is roughly straight (Fig. 3), not always (Fig. 8)",
                     f"straight {pct(straight)} of reached pairs (path ratio ≤ {metrics.STRAIGHT_MAX_RATIO}, "
                     f"deviation / chord ≤ {metrics.STRAIGHT_MAX_DEVIATION})"
                     + ("" if ratio is None else f"; median path ratio {ratio:.3f}")])
    single = _number(summary, "single_peak_fraction")
    if single is not None:
        rows.append(["one speed peak", "the speed curve has one peak in many cases, more in some (Fig. 8)",
                     f"one peak in {pct(single)} of reached pairs"])
    bell = _number(summary, "bell_shaped_fraction")
    reference = minimum_jerk_reference()
    shape = [f"{title} {value:.{digits}f} (minimum jerk {reference[key]:.{digits}f})"
             for key, title, digits in BELL_METRICS
             if (value := _number(summary, key, "median")) is not None]
    if bell is not None or shape:
        parts = ([] if bell is None else [f"bell-shaped {pct(bell)} of reached pairs"]) + \
                ([f"medians: {', '.join(shape)}"] if shape else [])
        rows.append(["bell-shaped speed", "the speed curve is roughly bell-shaped, some not exactly (Fig. 3)",
                     "; ".join(parts)])
    human = _number(summary, "human_like_fraction")
    if human is not None:
        # The criteria's names from the one definition (metrics.human_like_criteria); the fraction as the
        # evaluation summary gives it.
        criteria = ", ".join(metrics.human_like_criteria(reference))
        rows.append(["human-like", "not a claim of the paper: this project's rule for a human reach, "
                                   "in bands around the minimum-jerk bell (docs/metrics.md)",
                     f"human-like {pct(human)} of reached pairs (all of: {criteria})"])
    blocks = [("h2", "Summary")]
    if rows:
        blocks += [("table", ["claim", "the paper", "this run"], rows),
                   ("p", f"This run: from {source}, reaches without exploration. Rules and metrics: "
                         f"`docs/metrics.md`.")]
    else:
        blocks.append(("p", f"{source} holds none of the numbers the paper's claims are measured by."))
    return blocks


# ---- content ----------------------------------------------------------------------------------

def _fmt(value, digits=3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if digits == 0:
        return str(int(value))
    return f"{value:.{digits}f}"


def _pair_row(r: dict) -> list[str]:
    return ([str(r["index"] + 1), f"({r['hand_x']:.2f}, {r['hand_y']:.2f}) → ({r['target_x']:.2f}, {r['target_y']:.2f})",
             r["outcome"]] + [_fmt(r[key], digits) for key, _, digits in METRIC_COLUMNS]
            + ["yes" if r["straight"] else "no", "yes" if r["bell_shaped"] else "no"])


def _rates_text(s: dict) -> str:
    def pct(v):
        return "—" if v is None else f"{100 * v:.1f} %"
    return (f"Success {pct(s['success_rate'])}, joint-limit penalty {pct(s['penalty_rate'])}, timeout "
            f"{pct(s['timeout_rate'])}. Of the reached pairs: straight {pct(s['straight_fraction'])}, one speed "
            f"peak {pct(s['single_peak_fraction'])}, bell-shaped {pct(s['bell_shaped_fraction'])}.")


def _rules_text() -> str:
    return (f"Straight: path ratio ≤ {metrics.STRAIGHT_MAX_RATIO} and deviation / chord ≤ "
            f"{metrics.STRAIGHT_MAX_DEVIATION}. Bell-shaped: one speed peak, bell RMSE ≤ {metrics.BELL_MAX_RMSE} "
            f"and a smooth onset (the whole rule: `docs/metrics.md`).")


def _summary_rows(s: dict) -> list[list[str]]:
    rows = []
    for key, title, digits in METRIC_COLUMNS:
        stats = s[key]
        d = 2 if digits == 0 else digits
        rows.append([title] + [_fmt(stats[k], d) for k in ("mean", "median", "p90")])
    return rows


def _training_blocks(run_dir: Path, learning, caption) -> list:
    from ..learning.runs import BASELINE_FILE, is_baseline

    blocks = []
    baseline = is_baseline(run_dir)
    try:
        info = json.loads((run_dir / (BASELINE_FILE if baseline else TRAIN_FILE)).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        info = None
    if baseline:
        info = info if isinstance(info, dict) else {}
        steps = info.get("steps")
        blocks.append(("p", f"A Stable-Baselines3 baseline (`{BASELINE_FILE}`): {str(info.get('algo', '?')).upper()}"
                            + (f", {steps:,} environment steps" if isinstance(steps, int) else "")
                            + (", trained outside handreach" if info.get("source") == "own" else "")
                            + ". It has no value function, so Fig. 6 is not drawn."))
    elif isinstance(info, dict):
        us = info.get("us_per_step")
        blocks.append(("p", f"{info.get('trials', 0):,} trials ({'finished' if info.get('finished') else 'not finished'}, "
                            f"budget {info.get('target_trials', 0):,}), {info.get('steps', 0):,} learning steps, "
                            f"{info.get('wall_seconds', 0.0):.1f} s wall"
                            + (f", {us:.2f} µs per learning step" if us else "")
                            + f"; handreach {info.get('handreach_version', '?')}, Python {info.get('python', '?')}, "
                              f"{info.get('machine', '?')}."))
    else:
        blocks.append(("p", f"No readable `{TRAIN_FILE}` in the run folder."))
    if learning is not None and "skipped" in learning:
        blocks.append(("p", learning["skipped"][0].upper() + learning["skipped"][1:] + "."))
    if learning is not None and "paths" in learning:
        what = ("success and steps per reach without exploration against environment steps"
                if learning["summary"].get("kind") == "baseline"
                else "success, steps per trial and the learning schedule against trials")
        blocks.append(("img", learning["paths"][0].relative_to(run_dir).as_posix(),
                       f"{caption}: {what} (learning.csv).", "learning", caption))
    return blocks


def _figure_notes(name: str, summary: dict) -> list[str]:
    """What a figure's data adds to its caption (the reach drawn, what was found), from its
    ``figures.figure_summary`` (kept beside a figure that is reused)."""
    def pair(s):
        return (f"start ({s['start'][0]:.2f}, {s['start'][1]:.2f}), target "
                f"({s['target'][0]:.2f}, {s['target'][1]:.2f})")
    if name == "fig7":
        status = ("reached" if summary["reached"]
                  else f"NOT reached ({summary['outcome']}) by any of {summary['tried']} candidates")
        text = pair(summary)
        return [f"{text[0].upper()}{text[1:]}: {status}."]
    if name == "fig8":
        if not summary["found"]:
            return [f"None found among {summary['n_pairs']} pairs: no reached pair has two or more speed peaks."]
        return [f"Among {summary['n_pairs']} random pairs, the reached pair with at least two speed peaks and the "
                f"largest path ratio: {pair(summary)}, path ratio {summary['path_length_ratio']:.3f}, "
                f"{summary['n_peaks']} speed peaks."]
    if name == "fig6":
        return [f"Arrow scale: the key's arrow is {summary['arrow_key']:g} m/s²."]
    return []


def _compare_blocks(run_dir: Path, comparison, compare_dir) -> list:
    from ..human import compare

    blocks = [("h2", "Comparison with human reaching models")]
    if comparison is None:
        blocks.append(("p", f"Not made yet: run `handreach compare {run_dir}` (writes "
                            f"`{compare_dir}/{compare.JSON_FILE}`), then `handreach report {run_dir}` again."))
        return blocks
    summary, rows = comparison["summary"], comparison["rows"]
    header, body, failures = compare.table(rows, summary)
    if {"run", "dt", "end", "mtc_limits", "intervals"} <= set(summary):
        blocks.append(("p", compare.describe(summary)))
    blocks += [("table", header, body), ("p", compare.TABLE_NOTE)]
    if failures:
        blocks.append(("p", "Models without a result:"))
        blocks += [("p", f"• {line}") for line in failures]
    figure = Path(compare_dir) / compare.SUMMARY_FIGURE
    if (run_dir / figure).is_file():
        blocks.append(("img", figure.as_posix(), COMPARE_FIGURE_CAPTION + ".", "compare-summary",
                       COMPARE_FIGURE_CAPTION))
    return blocks


# ---- table of contents and anchors ------------------------------------------------------------

def anchor(text: str) -> str:
    """The anchor of a heading, as GitHub makes it: lower case, spaces to '-', punctuation dropped."""
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def table_of_contents(blocks: list) -> list:
    """(level, text, anchor) of every h2 and every image in ``blocks``, images one level down."""
    entries = []
    for block in blocks:
        if block[0] == "h2":
            entries.append((1, block[1], anchor(block[1])))
        elif block[0] == "img":
            entries.append((2, block[4], block[3]))
        elif block[0] == "grid":
            entries += table_of_contents(block[1])
    return entries


# ---- rendering --------------------------------------------------------------------------------

def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def _alt(caption: str) -> str:
    """The image's alt text: the caption's name ("Fig. 3"), so the caption's words appear once."""
    return caption.split(":")[0].rstrip(".")


def to_markdown(blocks: list) -> str:
    out = []
    for block in blocks:
        kind = block[0]
        if kind.startswith("h"):
            out.append("#" * int(kind[1:]) + " " + block[1])
        elif kind == "p":
            out.append(block[1])
        elif kind == "table":
            header, rows = block[1], block[2]
            out.append("\n".join(["| " + " | ".join(_md_cell(c) for c in header) + " |",
                                  "|" + "---|" * len(header)]
                                 + ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]))
        elif kind == "img":
            _, path, caption, name, _ = block
            out.append(f'<a id="{name}"></a>\n\n![{_alt(caption)}]({path})\n\n*{caption}*')
        elif kind == "code":
            out.append("```\n" + block[1].rstrip("\n") + "\n```")
        elif kind == "toc":
            out.append("**Contents**\n\n" + "\n".join(f"{'  ' * (level - 1)}- [{text}](#{name})"
                                                     for level, text, name in block[1]))
        elif kind == "grid":
            out.append(to_markdown(block[1]).rstrip("\n"))
        elif kind == "box":
            inner = to_markdown(block[1]).rstrip("\n")
            out.append("\n".join(("> " + line).rstrip() for line in inner.splitlines()))
    return "\n\n".join(out) + "\n"


def _inline_html(text: str) -> str:
    """Escape, then the three inline forms the report uses: `code`, **bold**, [text](url)."""
    text = html.escape(text, quote=False)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", text)
    return re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', text)


_MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".svg": "image/svg+xml"}

# Tables scroll sideways inside their own box (never the page) with the first column held in view; a
# cell of a few words (a number, its CI, a verdict, a start and target) stays on one line, a longer text
# (a note, a list of settings) wraps at a readable width instead of one word per line. Figures of a "grid" block sit side by side; a click enlarges one to
# the full width. A long line of preformatted text (the config's) wraps inside its box rather than
# running past the page's right edge.
WRAP_WORDS, WRAP_CHARS = 4, 40   # a text cell of this many words (or characters) or more may wrap
CSS = """body{font-family:system-ui,sans-serif;max-width:1800px;margin:2em auto;padding:0 1.5em;line-height:1.45;color:#222}
p,nav.toc,pre{max-width:1100px}
.table{overflow-x:auto;max-width:100%;margin:1em 0}
table{border-collapse:collapse;font-size:0.9em}th,td{border:1px solid #bbb;padding:3px 7px;text-align:left}
th{text-align:center}td{white-space:nowrap}td.num{text-align:right}td.wrap{white-space:normal;min-width:16em}
th{background:#eee;min-width:4em}td:first-child,th:first-child{text-align:left;position:sticky;left:0;background:#fff}
th:first-child{background:#eee}img{max-width:100%;border:1px solid #ddd}
pre{background:#f5f5f5;padding:0.8em;overflow-x:auto;font-size:0.85em;white-space:pre-wrap;overflow-wrap:anywhere}code{background:#f2f2f2;padding:0 3px}
figure{margin:1.2em 0}figcaption{color:#444;font-size:0.92em;margin-top:0.3em}
figure.animation img{width:100%;max-width:960px}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(100%,520px),1fr));gap:0.5em 1.2em}
.grid figure{margin:0.4em 0;cursor:zoom-in}.grid figure.wide{grid-column:1/-1;cursor:zoom-out}
.grid img{width:100%}.grid figcaption{font-size:0.85em}.grid figure.wide img{width:auto}
.summary{border:2px solid #4a7ab0;background:#f4f8fc;padding:0.2em 1.2em 0.6em;margin:1.2em 0;border-radius:4px}
.summary td,.summary th{text-align:left;vertical-align:top;white-space:normal;background:none}nav.toc ul{margin:0.2em 0}"""
# A click on a figure of a grid shows it across the page (and back).
GRID_JS = ("document.querySelectorAll('.grid figure').forEach(f=>f.addEventListener('click',"
           "()=>f.classList.toggle('wide')));")


def to_html(blocks: list, base: Path, title: str) -> str:
    """One HTML file with every image embedded as base64 (no external reference)."""
    out = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
           f"<style>{CSS}</style></head><body>", _html_blocks(blocks, base)]
    if any(block[0] == "grid" for block in blocks):
        out.append(f"<script>{GRID_JS}</script>")
    out.append("</body></html>\n")
    return "\n".join(out)


def _html_blocks(blocks: list, base: Path) -> str:
    out = []
    for block in blocks:
        kind = block[0]
        if kind.startswith("h"):
            out.append(f'<{kind} id="{anchor(block[1])}">{_inline_html(block[1])}</{kind}>')
        elif kind == "p":
            out.append(f"<p>{_inline_html(block[1])}</p>")
        elif kind == "table":
            header, rows = block[1], block[2]
            out.append('<div class="table"><table><thead><tr>'
                       + "".join(f"<th>{_inline_html(c)}</th>" for c in header) + "</tr></thead><tbody>"
                       + "".join("<tr>" + "".join(_td(c) for c in row) + "</tr>" for row in rows)
                       + "</tbody></table></div>")
        elif kind == "img":
            _, rel, caption, name, _ = block
            path = base / rel
            if path.is_file():
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                mime = _MIME.get(path.suffix.lower(), "application/octet-stream")
                css = ' class="animation"' if path.suffix.lower() == ".gif" else ""
                out.append(f'<figure id="{name}"{css}><img alt="{html.escape(_alt(caption))}" '
                           f'src="data:{mime};base64,{data}"><figcaption>{_inline_html(caption)}</figcaption></figure>')
            else:
                out.append(f"<p><em>missing image {html.escape(rel)}</em></p>")
        elif kind == "code":
            out.append(f"<pre>{html.escape(block[1])}</pre>")
        elif kind == "toc":
            out.append('<nav class="toc"><strong>Contents</strong>' + _toc_html(block[1]) + "</nav>")
        elif kind == "box":
            out.append(f'<section class="summary">{_html_blocks(block[1], base)}</section>')
        elif kind == "grid":
            out.append(f'<div class="grid">{_html_blocks(block[1], base)}</div>')
    return "\n".join(out)


NUMBER_CELL = re.compile(r"[-+−]?(\d|\.\d|nan\b|inf\b|—$)")   # a number (with its CI, its unit), or none


def _td(text: str) -> str:
    """A cell: a number right-aligned, a long text free to wrap, any other text on one line."""
    words = [w for w in text.split() if re.search(r"[^\W\d_]{2}", w)]
    prose = len(words) >= WRAP_WORDS or len(text) >= WRAP_CHARS
    css = "num" if NUMBER_CELL.match(text) else "wrap" if prose else ""
    return f'<td class="{css}">{_inline_html(text)}</td>' if css else f"<td>{_inline_html(text)}</td>"


def _toc_html(entries: list) -> str:
    out, level = [], 0
    for depth, text, name in entries:
        while level < depth:
            out.append("<ul>")
            level += 1
        while level > depth:
            out.append("</ul>")
            level -= 1
        out.append(f'<li><a href="#{name}">{_inline_html(text)}</a></li>')
    out.append("</ul>" * level)
    return "".join(out)
