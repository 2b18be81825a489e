"""Every figure of the paper from a run folder (``handreach figures``).

``data`` computes the numbers behind each figure with the run's policy and the
core's simulation; ``draw`` turns them into matplotlib figures (Agg). Only this
package imports matplotlib, and only when something is drawn.

Files written to the output folder (default RUN/figures):
  fig3.png ... fig8.png, learning.png (and .pdf beside each with ``pdf``),
  animation.gif, figures.json (``STAMP_FILE``: how each was drawn)

Print-ready options: ``width`` (a journal column, ``WIDTHS``, or inches; the
height keeps each figure's aspect; below ``draw.NARROW_WIDTH`` the figures with
panels side by side stack them), ``dpi`` and ``style`` (``STYLES``: "paper" sets
7-8 pt type and thin lines for a figure printed at its own size; both embed
TrueType fonts in the PDF, as journals ask). A PNG is exactly width x dpi pixels
wide. The figures carry no title: the caption (``FIGURES``) goes beside them.

Beside the figures, ``STAMP_FILE`` (figures.json) records how each was drawn (the options,
handreach's version) and what its caption needs (``figure_summary``): with ``reuse``,
``make_figures`` keeps a figure that is newer than every run file it is drawn from
(``SOURCE_FILES``) and was drawn with the same options, instead of drawing it again
(``handreach report`` after ``handreach figures``).

The run folder may hold the paper's learner or a baseline (``reachers.load_any``);
a reacher without a value function (``has_value`` False) gets no Fig. 6, the value map,
and a baseline whose learning.csv has no rows (``rl.own_model``) no learning curve.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ...errors import HandreachError

FIGURE_DIR = "figures"

from .style import DEFAULT_DPI, DPI_RANGE, STYLES, WIDTH_RANGE, WIDTHS, trials_label  # noqa: F401

# name -> (file name, caption)
FIGURES = {
    "fig3": ("fig3.png", "Fig. 3: hand paths and tangential speed for the 12 start/target combinations"),
    "fig4": ("fig4.png", "Fig. 4: arm configuration at the start locations"),
    "fig5": ("fig5.png", "Fig. 5: joint torques and angular velocities, start (0.06, 0.06), target (0.24, 0.24)"),
    "fig6": ("fig6.png", "Fig. 6: value function and hand motion vector at rest, target (0.24, 0.24)"),
    "fig7": ("fig7.png", "Fig. 7: a reach that starts outside the visual field"),
    "fig8": ("fig8.png", "Fig. 8: a reach that is not straight and has more than one speed peak"),
    "learning": ("learning.png", "Learning curves"),
    "animation": ("animation.gif", "Animation: arm and sensor image during a few reaches"),
}



STAMP_FILE = "figures.json"
# The run's files a figure may be drawn from: the policy (the paper learner's checkpoint or a
# baseline's weights and model), the config and the learning log.
SOURCE_FILES = ("checkpoint.npz", "policy.npz", "model.zip", "baseline.json", "config.toml", "learning.csv")


def parse_names(text: str | None) -> list[str]:
    """Figure names from a comma-separated list (None or empty: all), checked against FIGURES."""
    if not text:
        return list(FIGURES)
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise HandreachError(f"unknown figure {', '.join(repr(n) for n in unknown)}; "
                             f"allowed: {', '.join(FIGURES)}")
    if not names:
        raise HandreachError(f"no figure named; allowed: {', '.join(FIGURES)}")
    return list(dict.fromkeys(names))


def parse_width(text) -> float | None:
    """Figure width in inches from 'single', 'double' or a number of inches (None: each figure's own)."""
    if text is None:
        return None
    key = str(text).strip().lower()
    if key in WIDTHS:
        return WIDTHS[key]
    allowed = (f"allowed: {', '.join(f'{k} ({v} in)' for k, v in WIDTHS.items())} or inches "
               f"{WIDTH_RANGE[0]:g}..{WIDTH_RANGE[1]:g}")
    try:
        inches = float(key)
    except ValueError:
        raise HandreachError(f"--width {text!r}: {allowed}") from None
    if not WIDTH_RANGE[0] <= inches <= WIDTH_RANGE[1]:   # also rejects NaN
        raise HandreachError(f"--width {text!r}: {allowed}")
    return inches


def check_dpi(dpi) -> int:
    if dpi is None:
        return DEFAULT_DPI
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise HandreachError(f"--dpi {dpi!r}: allowed a whole number {DPI_RANGE[0]}..{DPI_RANGE[1]}")
    return dpi


def check_style(name) -> str:
    if name not in STYLES:
        raise HandreachError(f"--style {name!r}: allowed {', '.join(STYLES)}")
    return name


def check_writable(out: Path) -> Path:
    """Create ``out`` if needed and prove a file can be written there; a one-line error otherwise."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise HandreachError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    return out


def figure_summary(name: str, data: dict) -> dict:
    """What the report's caption of figure ``name`` says about its data (JSON-able): the reach drawn in
    Figs. 7 and 8 and what was searched, Fig. 6's arrow scale, the learning log's kind."""
    if name == "fig6":
        return dict(arrow_key=float(data["arrow_key"]))
    if name == "fig7":
        r = data["reach"]
        return dict(start=list(r.start), target=list(r.target), reached=bool(data["reached"]), outcome=r.outcome,
                    tried=int(data["tried"]))
    if name == "fig8":
        summary = dict(found=bool(data["found"]), n_pairs=int(data["n_pairs"]), seed=int(data["seed"]))
        if data["found"]:
            r, m = data["reach"], data["metrics"]
            summary.update(start=list(r.start), target=list(r.target),
                           path_length_ratio=float(m["path_length_ratio"]), n_peaks=int(m["n_peaks"]))
        return summary
    if name == "learning":
        return dict(kind=data.get("kind"))
    return {}


def _options(name, policy, eval_rows, dpi, width, style, pdf, log_x) -> dict:
    """The options a figure is drawn with: the same ones give the same picture from the same run."""
    from ..._version import __version__
    options = dict(handreach=__version__, dpi=dpi, width=width, style=style, pdf=bool(pdf))
    if name == "learning":
        options["log_x"] = bool(log_x)
    if name == "fig8":   # the random pairs searched: the evaluation's, or the config's default ones
        options["pairs"] = [len(eval_rows) if eval_rows is not None else policy.config.evaluation.n,
                            policy.config.evaluation.seed]
    return options


def read_stamp(out: Path) -> dict:
    """{name: {"options", "summary", "files"}} of STAMP_FILE in ``out``; {} if it is missing or unreadable."""
    import json
    try:
        stamp = json.loads((Path(out) / STAMP_FILE).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return {}
    return stamp if isinstance(stamp, dict) else {}


def _write_stamp(out: Path, stamp: dict):
    import json
    from ...runtime.files import atomic_write_text
    atomic_write_text(Path(out) / STAMP_FILE, json.dumps(stamp, indent=1, sort_keys=True) + "\n")


def up_to_date(run_dir, out, name: str, options: dict, stamp: dict) -> bool:
    """True when figure ``name`` in ``out`` was drawn with ``options`` (``stamp``) and each of its files
    is newer than every file of the run it is drawn from (``SOURCE_FILES``)."""
    entry = stamp.get(name)
    if not isinstance(entry, dict) or entry.get("options") != options or not entry.get("files"):
        return False
    sources = [Path(run_dir) / f for f in SOURCE_FILES if (Path(run_dir) / f).is_file()]
    newest = max((p.stat().st_mtime_ns for p in sources), default=0)
    try:
        return all((Path(out) / f).stat().st_mtime_ns > newest for f in entry["files"])
    except OSError:
        return False


def make_figures(run_dir, out=None, names=None, pdf=False, policy=None, eval_rows=None, dpi=None, width=None,
                 style="default", log_x=False, reuse=False) -> dict:
    """Compute and draw the named figures (default: all) of the run in ``run_dir``.

    ``eval_rows``: rows of an evaluation on the run's random pairs (evaluation.seed; default
    evaluation.n of them), reused by the Fig. 8 search. ``dpi``, ``width`` (inches, 'single' or
    'double'), ``style``: see the module doc; ``log_x``: the learning curves against trials on a
    log axis. ``reuse``: keep a figure already in ``out`` that is up to date (``up_to_date``)
    instead of drawing it again. Returns {name: {"paths": [Path, ...], "summary":
    ``figure_summary``, "data": the figure's data (absent for a figure reused), "reused": bool}};
    a figure the run cannot have (Fig. 6 without a value function) is {"skipped": why}.
    """
    from ...reachers import has_value, load_any
    from . import data as fd

    names = list(FIGURES) if names is None else parse_names(",".join(names))
    dpi, width, style = check_dpi(dpi), parse_width(width), check_style(style)
    policy = policy or load_any(run_dir)   # first: a missing run must not get a figures folder
    out = check_writable(Path(out) if out is not None else Path(run_dir) / FIGURE_DIR)
    if "learning" in names:
        learning = fd.learning_data(run_dir)  # read early: a bad log fails before the slow figures
    from . import draw

    compute = dict(fig3=fd.fig3_data, fig4=fd.fig4_data, fig5=fd.fig5_data, fig6=fd.fig6_data, fig7=fd.fig7_data,
                   fig8=lambda p: fd.fig8_data(p, rows=eval_rows), animation=fd.animation_data)
    stamp = read_stamp(out)
    results = {}
    with draw.style(style):
        for name in names:
            path = out / FIGURES[name][0]
            if name == "fig6" and not has_value(policy):
                results[name] = dict(skipped="this run's policy has no value function")
                continue
            if name == "learning" and "missing" in learning:
                results[name] = dict(skipped=learning["missing"])
                continue
            options = _options(name, policy, eval_rows, dpi, width, style, pdf, log_x)
            if reuse and up_to_date(run_dir, out, name, options, stamp):
                entry = stamp[name]
                results[name] = dict(paths=[out / f for f in entry["files"]], summary=entry.get("summary", {}),
                                     reused=True)
                continue
            if name == "learning":
                data = learning
                paths = draw.save(draw.draw_learning(data, width=width, log_x=log_x), path, pdf, dpi)
            elif name == "animation":
                data = compute[name](policy)
                paths = [draw.save_animation(data, path)]
            else:
                data = compute[name](policy)
                paths = draw.save(getattr(draw, f"draw_{name}")(data, width=width), path, pdf, dpi)
            summary = figure_summary(name, data)
            results[name] = dict(paths=paths, data=data, summary=summary, reused=False)
            stamp[name] = dict(options=options, summary=summary, files=[p.name for p in paths])
            _write_stamp(out, stamp)   # after each figure: one drawn before a failure is kept
    return results
