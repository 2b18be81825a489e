"""The run report (``handreach report``): RUN/report.md and a self-contained RUN/report.html.

Contents: the training facts (train.json) and learning curve, every figure of
the paper (``handreach.figures``, written to RUN/figures), the movement metrics
(``handreach.metrics``, docs/metrics.md) for the 12 Fig. 3 pairs and over random
pairs (``handreach.evaluation``, the same code as ``handreach evaluate``), the
comparison with human reaching models when RUN/compare/compare.md exists, and
the config. The markdown links the images relatively; the HTML embeds them.

Both files are built from one list of blocks, so they always say the same thing:
  ("h1" | "h2" | "h3", text)   heading
  ("p", text)                  paragraph (inline `code`, **bold**, [link](url))
  ("table", header, rows)      table of strings
  ("img", path, caption)       image, path relative to RUN
  ("code", text)               preformatted text
"""
from __future__ import annotations

import base64
import html
import json
import math
import re
from pathlib import Path

from . import metrics
from .errors import HandreachError
from .evaluation import evaluate_policy, random_pairs
from .files import atomic_write_text
from .pairs import fig3_pairs
from .runs import CONFIG_FILE, TRAIN_FILE

REPORT_MD = "report.md"
REPORT_HTML = "report.html"
COMPARE_MD = Path("compare") / "compare.md"
COMPARE_FIGURE = Path("compare") / "summary.png"

# (row key, column title, digits)
METRIC_COLUMNS = (("time_s", "time [s]", 2), ("path_length_ratio", "path ratio", 3),
                  ("deviation_ratio", "deviation / chord", 3), ("n_peaks", "speed peaks", 0),
                  ("peak_speed", "peak speed [m/s]", 3), ("time_to_peak_ratio", "time to peak / time", 2),
                  ("bell_rmse", "bell RMSE", 3))


def write_report(run_dir, n: int | None = None, progress=None,
                 random_evaluation=None) -> tuple[Path, Path]:
    """Evaluate, draw and write RUN/report.md and RUN/report.html; returns their paths.

    ``n``: random evaluation pairs (default: evaluation.n of the run's config, seed evaluation.seed).
    ``progress``: optional callable taking a one-line message.
    ``random_evaluation``: (summary, rows) of ``evaluate_run`` on those default pairs,
    when the caller has just made it (``reproduce``), so they are not reached twice.
    """
    from .figures import FIGURE_DIR, FIGURES, check_writable, make_figures
    from .policy import Policy

    say = progress or (lambda message: None)
    run_dir = Path(run_dir)
    policy = Policy.load(run_dir)
    check_writable(run_dir)
    config = policy.config
    n = config.evaluation.n if n is None else int(n)
    if n < 1:
        raise HandreachError(f"--n {n}: must be at least 1")
    dt = config.task.eval_dt

    if random_evaluation is not None and random_evaluation[0]["n"] == n and random_evaluation[0]["dt"] == dt:
        random_summary, random_rows = random_evaluation
        say("evaluating the 12 Fig. 3 pairs")
    else:
        say(f"evaluating {n} random pairs and the 12 Fig. 3 pairs")
        random_summary, random_rows = evaluate_policy(policy.reach, random_pairs(config, n, config.evaluation.seed),
                                                      dt)
    _, fig3_rows = evaluate_policy(policy.reach, fig3_pairs(), dt)
    say("drawing the figures")
    figures = make_figures(run_dir, run_dir / FIGURE_DIR, policy=policy, eval_rows=random_rows)

    blocks = [("h1", f"handreach report: {run_dir.name}"),
              ("p", f"Run folder `{run_dir}`. Reaches without exploration from rest at dt = {dt} s, "
                    f"with the same compiled simulation as training. Metric definitions: `docs/metrics.md`.")]
    blocks += _training_blocks(run_dir)
    blocks += [("h2", "Movement metrics"), ("h3", "The 12 combinations of Fig. 3")]
    blocks.append(("table", ["#", "start → target", "outcome"] + [c[1] for c in METRIC_COLUMNS]
                   + ["straight", "bell-shaped"], [_pair_row(r) for r in fig3_rows]))
    blocks += [("h3", f"{n} random pairs (seed {config.evaluation.seed})"),
               ("p", _rates_text(random_summary)),
               ("table", ["metric (reached pairs)", "mean", "median", "90th percentile"],
                _summary_rows(random_summary))]
    blocks.append(("p", f"Straight: path ratio ≤ {metrics.STRAIGHT_MAX_RATIO} and deviation / chord ≤ "
                        f"{metrics.STRAIGHT_MAX_DEVIATION}. Bell-shaped: one speed peak and bell RMSE ≤ "
                        f"{metrics.BELL_MAX_RMSE}."))
    blocks.append(("h2", "Figures"))
    for name, result in figures.items():
        if name == "learning":
            continue
        blocks += [("h3", FIGURES[name][1]), *_figure_notes(name, result["data"]),
                   ("img", result["paths"][0].relative_to(run_dir).as_posix(), FIGURES[name][1])]
    blocks += _compare_blocks(run_dir)
    blocks += [("h2", "Config"), ("p", f"`{CONFIG_FILE}` of the run:"),
               ("code", (run_dir / CONFIG_FILE).read_text(encoding="utf-8"))]

    md_path, html_path = run_dir / REPORT_MD, run_dir / REPORT_HTML
    atomic_write_text(md_path, to_markdown(blocks))
    atomic_write_text(html_path, to_html(blocks, run_dir, title=f"handreach report: {run_dir.name}"))
    return md_path, html_path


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


def _summary_rows(s: dict) -> list[list[str]]:
    rows = []
    for key, title, digits in METRIC_COLUMNS:
        stats = s[key]
        d = 2 if digits == 0 else digits
        rows.append([title] + [_fmt(stats[k], d) for k in ("mean", "median", "p90")])
    return rows


def _training_blocks(run_dir: Path) -> list:
    blocks = [("h2", "Training")]
    try:
        info = json.loads((run_dir / TRAIN_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        info = None
    if info:
        us = info.get("us_per_step")
        blocks.append(("p", f"{info.get('trials', 0):,} trials ({'finished' if info.get('finished') else 'not finished'}, "
                            f"budget {info.get('target_trials', 0):,}), {info.get('steps', 0):,} learning steps, "
                            f"{info.get('wall_seconds', 0.0):.1f} s wall"
                            + (f", {us:.2f} µs per learning step" if us else "")
                            + f"; handreach {info.get('handreach_version', '?')}, Python {info.get('python', '?')}, "
                              f"{info.get('machine', '?')}."))
    else:
        blocks.append(("p", f"No readable `{TRAIN_FILE}` in the run folder."))
    blocks.append(("img", "figures/learning.png", "Learning curves"))
    return blocks


def _figure_notes(name: str, data: dict) -> list:
    if name == "fig7":
        r = data["reach"]
        status = "reached" if data["reached"] else f"NOT reached ({r.outcome}) by any of {data['tried']} candidates"
        return [("p", f"Start ({r.start[0]:.2f}, {r.start[1]:.2f}), target ({r.target[0]:.2f}, {r.target[1]:.2f}): "
                      f"{status}.")]
    if name == "fig8":
        if not data["found"]:
            return [("p", f"None found among {data['n_pairs']} pairs: no reached pair has two or more speed peaks.")]
        r, m = data["reach"], data["metrics"]
        return [("p", f"Among {data['n_pairs']} random pairs, the reached pair with at least two speed peaks and the "
                      f"largest path ratio: start ({r.start[0]:.2f}, {r.start[1]:.2f}), target "
                      f"({r.target[0]:.2f}, {r.target[1]:.2f}), path ratio {m['path_length_ratio']:.3f}, "
                      f"{m['n_peaks']} speed peaks.")]
    return []


def _compare_blocks(run_dir: Path) -> list:
    blocks = [("h2", "Comparison with human reaching models")]
    path = run_dir / COMPARE_MD
    if not path.is_file():
        blocks.append(("p", f"Not made yet: run `handreach compare {run_dir}` (writes `{COMPARE_MD.as_posix()}`), "
                            f"then `handreach report {run_dir}` again."))
        return blocks
    blocks.append(("p", f"From `{COMPARE_MD.as_posix()}` (written by `handreach compare`):"))
    blocks += parse_markdown(path.read_text(encoding="utf-8"))
    if (run_dir / COMPARE_FIGURE).is_file():
        blocks.append(("img", COMPARE_FIGURE.as_posix(), "Learned reaches and the models"))
    return blocks


# ---- rendering --------------------------------------------------------------------------------

def parse_markdown(text: str) -> list:
    """Blocks of a simple markdown text: headings, pipe tables, fenced code, lists, paragraphs.

    Headings are pushed one level down (the included text sits under an h2).
    A list becomes one paragraph per item, prefixed with a bullet.
    """
    blocks, para = [], []
    lines = text.splitlines()

    def flush():
        if para:
            blocks.append(("p", " ".join(para)))
            para.clear()

    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if line.startswith("```"):
            flush()
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            blocks.append(("code", "\n".join(lines[i + 1:j]) + "\n"))
            i = j + 1
            continue
        heading = re.match(r"(#{1,6})\s+(.*)", line)
        if heading:
            flush()
            blocks.append((f"h{min(6, len(heading.group(1)) + 2)}", heading.group(2)))
        elif line.startswith("|"):
            flush()
            table = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
                if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                    table.append(cells)
                i += 1
            blocks.append(("table", table[0], table[1:]))
            continue
        elif re.match(r"[-*]\s+", line):
            flush()
            blocks.append(("p", "• " + re.sub(r"^[-*]\s+", "", line)))
        elif not line.strip():
            flush()
        else:
            para.append(line.strip())
        i += 1
    flush()
    return blocks


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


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
            out.append(f"![{block[2]}]({block[1]})")
        elif kind == "code":
            out.append("```\n" + block[1].rstrip("\n") + "\n```")
    return "\n\n".join(out) + "\n"


def _inline_html(text: str) -> str:
    """Escape, then the three inline forms the report uses: `code`, **bold**, [text](url)."""
    text = html.escape(text, quote=False)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", text)
    return re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', text)


_MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".svg": "image/svg+xml"}

CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.45;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #bbb;padding:3px 7px;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
pre{background:#f5f5f5;padding:0.8em;overflow-x:auto;font-size:0.85em}code{background:#f2f2f2;padding:0 3px}
figure{margin:1em 0}figcaption{color:#555;font-size:0.9em}"""


def to_html(blocks: list, base: Path, title: str) -> str:
    """One HTML file with every image embedded as base64 (no external reference)."""
    out = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
           f"<style>{CSS}</style></head><body>"]
    for block in blocks:
        kind = block[0]
        if kind.startswith("h"):
            out.append(f"<{kind}>{_inline_html(block[1])}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{_inline_html(block[1])}</p>")
        elif kind == "table":
            header, rows = block[1], block[2]
            out.append("<table><thead><tr>" + "".join(f"<th>{_inline_html(c)}</th>" for c in header)
                       + "</tr></thead><tbody>"
                       + "".join("<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in row) + "</tr>"
                                 for row in rows) + "</tbody></table>")
        elif kind == "img":
            path = base / block[1]
            if path.is_file():
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                mime = _MIME.get(path.suffix.lower(), "application/octet-stream")
                out.append(f'<figure><img alt="{html.escape(block[2])}" src="data:{mime};base64,{data}">'
                           f"<figcaption>{_inline_html(block[2])}</figcaption></figure>")
            else:
                out.append(f"<p><em>missing image {html.escape(block[1])}</em></p>")
        elif kind == "code":
            out.append(f"<pre>{html.escape(block[1])}</pre>")
    out.append("</body></html>\n")
    return "\n".join(out)
