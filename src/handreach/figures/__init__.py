"""Every figure of the paper from a run folder (``handreach figures``).

``data`` computes the numbers behind each figure with the run's policy and the
core's simulation; ``draw`` turns them into matplotlib figures (Agg). Only this
package imports matplotlib, and only when something is drawn.

Files written to the output folder (default RUN/figures):
  fig3.png ... fig8.png, learning.png (and .pdf beside each with ``pdf``),
  animation.gif
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import HandreachError

FIGURE_DIR = "figures"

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


def make_figures(run_dir, out=None, names=None, pdf=False, policy=None, eval_rows=None) -> dict:
    """Compute and draw the named figures (default: all) of the run in ``run_dir``.

    ``eval_rows``: rows of an evaluation on the run's default random pairs
    (evaluation.n, evaluation.seed), reused by the Fig. 8 search. Returns
    {name: {"paths": [Path, ...], "data": the figure's data}}.
    """
    from ..policy import Policy
    from . import data as fd

    names = list(FIGURES) if names is None else parse_names(",".join(names))
    policy = policy or Policy.load(run_dir)   # first: a missing run must not get a figures folder
    out = check_writable(Path(out) if out is not None else Path(run_dir) / FIGURE_DIR)
    if "learning" in names:
        learning = fd.learning_data(run_dir)  # read early: a bad log fails before the slow figures
    from . import draw

    compute = dict(fig3=fd.fig3_data, fig4=fd.fig4_data, fig5=fd.fig5_data, fig6=fd.fig6_data, fig7=fd.fig7_data,
                   fig8=lambda p: fd.fig8_data(p, rows=eval_rows), animation=fd.animation_data)
    results = {}
    for name in names:
        path = out / FIGURES[name][0]
        if name == "learning":
            data = learning
            paths = draw.save(draw.draw_learning(data), path, pdf)
        elif name == "animation":
            data = compute[name](policy)
            paths = [draw.save_animation(data, path)]
        else:
            data = compute[name](policy)
            paths = draw.save(getattr(draw, f"draw_{name}")(data), path, pdf)
        results[name] = dict(paths=paths, data=data)
    return results
