"""Every figure of the paper from a run folder (``handreach figures``).

``data`` computes the numbers behind each figure with the run's policy and the
core's simulation; ``draw`` turns them into matplotlib figures (Agg). Only this
package imports matplotlib, and only when something is drawn.

Files written to the output folder (default RUN/figures):
  fig3.png ... fig8.png, learning.png (and .pdf beside each with ``pdf``),
  animation.gif

Print-ready options: ``width`` (a journal column, ``WIDTHS``, or inches; the
height keeps each figure's aspect; below ``draw.NARROW_WIDTH`` the figures with
panels side by side stack them), ``dpi`` and ``style`` (``STYLES``: "paper" sets
7-8 pt type and thin lines for a figure printed at its own size; both embed
TrueType fonts in the PDF, as journals ask). A PNG is exactly width x dpi pixels
wide. The figures carry no title: the caption (``FIGURES``) goes beside them.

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


def make_figures(run_dir, out=None, names=None, pdf=False, policy=None, eval_rows=None, dpi=None, width=None,
                 style="default", log_x=False) -> dict:
    """Compute and draw the named figures (default: all) of the run in ``run_dir``.

    ``eval_rows``: rows of an evaluation on the run's default random pairs
    (evaluation.n, evaluation.seed), reused by the Fig. 8 search. ``dpi``,
    ``width`` (inches, 'single' or 'double'), ``style``: see the module doc;
    ``log_x``: the learning curves against trials on a log axis. Returns
    {name: {"paths": [Path, ...], "data": the figure's data}}; a figure the run
    cannot have (Fig. 6 without a value function) is {"skipped": why}.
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
            if name == "learning":
                data = learning
                paths = draw.save(draw.draw_learning(data, width=width, log_x=log_x), path, pdf, dpi)
            elif name == "animation":
                data = compute[name](policy)
                paths = [draw.save_animation(data, path)]
            else:
                data = compute[name](policy)
                paths = draw.save(getattr(draw, f"draw_{name}")(data, width=width), path, pdf, dpi)
            results[name] = dict(paths=paths, data=data)
    return results
