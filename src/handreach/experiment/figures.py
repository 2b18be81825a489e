"""Figures of an experiment (matplotlib's Agg canvas, no pyplot state), as PNG bytes.

  figures/metric_<M>.png    metric M against each factor's levels: the mean over seeds with its 95 %
                            bootstrap CI (the summary's, ``experiment.stats``) as error bars; one panel per
                            factor and evaluation point, one series per combination of the other factors'
                            levels (slightly offset sideways so the bars do not hide each other), and, when
                            the runs were evaluated at several points, a panel of M against trials with one
                            series per condition.
  figures/learning_curves.png  the learning curves (CURVE_COLUMNS of learning.csv) against trials, one line
                            per condition: the mean over seeds, the band its 95 % bootstrap CI at each point
                            (``stats.curve_bands``).

Nothing here computes a number that a figure shows.
"""
from __future__ import annotations

import io
import math
import re

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import stats
from .tables import level_text

FIGURE_DIR = "figures"
LEARNING_FIGURE = f"{FIGURE_DIR}/learning_curves.png"
DPI = 110
DODGE = 0.06          # sideways offset between series, in units of the level spacing
MAX_LEGEND = 16       # series named in a legend; more are drawn but not named
LOG_X_RATIO = 30      # trials axes span at least this ratio: logarithmic
MARKERS_UP_TO = 20    # a curve of this few points also gets markers (one point alone is no line)
# Learning-curve columns drawn, with their axis labels (learning.csv, handreach.training): the success rate
# while learning, the mean steps per trial and the Adaptive Slope Method's N_max; curves without any of
# them get every column.
CURVE_COLUMNS = {"success": "success rate while learning (block)", "mean_steps": "mean steps per trial",
                 "n_max": "N_max (Adaptive Slope)"}


def metric_figure_name(metric: str) -> str:
    return f"{FIGURE_DIR}/metric_{re.sub(r'[^A-Za-z0-9_.-]', '_', metric)}.png"


def png_bytes(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def _grid(n_panels, width=4.4, height=3.4):
    ncols = min(3, n_panels)
    nrows = math.ceil(n_panels / ncols)
    fig = Figure(figsize=(width * ncols, height * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _errorbar(ax, x, summaries, label, color):
    mean = np.array([s.mean for s in summaries])
    low = np.array([s.ci_low for s in summaries])
    high = np.array([s.ci_high for s in summaries])
    # No CI (one seed, all seeds equal): the point without a bar.
    yerr = np.nan_to_num(np.vstack([mean - low, high - mean]), nan=0.0)
    ax.errorbar(x, mean, yerr=yerr, fmt="o-", ms=4, lw=1, capsize=3, label=label, color=color)


def _color(i, n):
    import matplotlib
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return cmap(i % cmap.N)


def _legend(ax, n_series):
    if n_series > 1:
        handles, labels = ax.get_legend_handles_labels()
        # Beside the panel, not on it: never hides a point, and no costly search for a free corner.
        ax.legend(handles[:MAX_LEGEND], labels[:MAX_LEGEND], fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0)


def trials_label(trials) -> str:
    """300000 -> '300k', 1000000 -> '1M', 2500 -> '2.5k': short tick labels."""
    for size, suffix in ((1_000_000, "M"), (1_000, "k")):
        if abs(trials) >= size:
            return f"{trials / size:g}{suffix}"
    return f"{trials:g}"


def _trials_axis(ax, points, ticks_at_points=False):
    """Trials on x: logarithmic when they span a wide range; ticks at the evaluation points if asked."""
    from matplotlib.ticker import FuncFormatter, NullFormatter
    positive = [p for p in points if p > 0]
    if positive and max(positive) / min(positive) >= LOG_X_RATIO:
        ax.set_xscale("log")
    if ticks_at_points:
        ax.set_xticks(list(points), [trials_label(p) for p in points])
        ax.xaxis.set_minor_formatter(NullFormatter())
    else:
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: trials_label(v)))
    ax.set_xlabel("trials")


def metric_figure(results: stats.Results, metric: str) -> Figure:
    exp = results.experiment
    cell = {(s.condition, s.trials): s for s in results.summaries if s.metric == metric}
    factors = list(exp.factors) or [None]          # no factor: the conditions side by side
    panels = [(f, t) for t in exp.trials_points for f in factors]
    several_points = len(exp.trials_points) > 1
    fig, axes = _grid(len(panels) + several_points)
    for ax, (factor, trials) in zip(axes, panels):
        if factor is None:
            names = [c for c in exp.conditions if (c, trials) in cell]
            _errorbar(ax, np.arange(len(names)), [cell[(c, trials)] for c in names], None, _color(0, 1))
            ax.set_xticks(np.arange(len(names)), names, rotation=30, ha="right", fontsize=8)
            ax.set_xlabel("condition")
            n_series = 1
        else:
            levels = exp.factors[factor]
            column = list(exp.factors).index(factor)
            groups = stats.slices(exp, factor)
            n_series = len(groups)
            for j, (fixed, names) in enumerate(groups.items()):
                rows = [(levels.index(exp.levels(c)[column]), cell[(c, trials)])
                        for c in names if (c, trials) in cell and exp.levels(c)[column] in levels]
                rows.sort(key=lambda item: item[0])
                if not rows:
                    continue
                x = np.array([i for i, _ in rows]) + (j - (n_series - 1) / 2) * DODGE
                label = ", ".join(f"{k} = {level_text(v)}" for k, v in fixed) or None
                _errorbar(ax, x, [s for _, s in rows], label, _color(j, n_series))
            ax.set_xticks(np.arange(len(levels)), [level_text(v) for v in levels])
            ax.set_xlabel(factor)
        ax.set_title(f"at {trials_label(trials)} trials", fontsize=9)
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
        _legend(ax, n_series)
    if several_points:
        ax = axes[-1]
        names = list(exp.conditions)
        for j, name in enumerate(names):
            points = [t for t in exp.trials_points if (name, t) in cell]
            if points:
                _errorbar(ax, points, [cell[(name, t)] for t in points], name, _color(j, len(names)))
        _trials_axis(ax, exp.trials_points, ticks_at_points=True)
        ax.set_ylabel(metric)
        ax.set_title("against training", fontsize=9)
        ax.grid(alpha=0.3)
        _legend(ax, len(names))
    fig.suptitle(f"{metric}: mean over seeds, bars {100 * stats.CONFIDENCE:.0f} % bootstrap CI", fontsize=10)
    return fig


def learning_figure(bands: dict, exp: stats.Experiment) -> Figure | None:
    """Learning curves per condition (mean over seeds, band: 95 % bootstrap CI of the mean); None without curves."""
    if not bands:
        return None
    columns = list(dict.fromkeys(c for band in bands.values() for c in band if c not in ("x", "n")))
    labels = {c: CURVE_COLUMNS.get(c, c) for c in columns}
    fig, axes = _grid(len(columns), width=5.2)
    names = [c for c in exp.conditions if c in bands]
    for ax, column in zip(axes, columns):
        for j, name in enumerate(names):
            band = bands[name]
            if column not in band:
                continue
            mean, low, high = band[column]
            color = _color(j, len(names))
            label = f"{name} (n = {band['n']})"
            if len(band["x"]) < 2:      # a band needs two points: the CI as an error bar
                ax.errorbar(band["x"], mean, yerr=np.nan_to_num([mean - low, high - mean]), fmt="o", ms=3,
                            capsize=3, color=color, label=label)
                continue
            ax.plot(band["x"], mean, color=color, lw=1.2, label=label,
                    marker="o" if len(band["x"]) <= MARKERS_UP_TO else None, ms=3)
            ax.fill_between(band["x"], low, high, color=color, alpha=0.2, lw=0)
        _trials_axis(ax, [x for b in bands.values() for x in (b["x"][:1].tolist() + b["x"][-1:].tolist())])
        ax.set_ylabel(labels[column])
        ax.grid(alpha=0.3)
        _legend(ax, len(names))
    fig.suptitle(f"Learning curves: mean over seeds, band {100 * stats.CONFIDENCE:.0f} % bootstrap CI of the mean",
                 fontsize=10)
    return fig


def figure_files(results: stats.Results, curves=None) -> dict[str, bytes]:
    """{path relative to the output folder: PNG bytes} of every figure; nothing is written here."""
    files = {metric_figure_name(m): png_bytes(metric_figure(results, m)) for m in results.experiment.metrics}
    if curves:
        present = {c for table in curves.values() for c in table}
        columns = [c for c in CURVE_COLUMNS if c in present] or None
        fig = learning_figure(stats.curve_bands(curves, results.experiment, columns=columns), results.experiment)
        if fig is not None:
            files[LEARNING_FIGURE] = png_bytes(fig)
    return files
