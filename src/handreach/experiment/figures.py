"""Figures of an experiment (matplotlib's Agg canvas, no pyplot state), as PNG bytes.

  figures/metric_<M>.png    metric M against each factor's levels: the mean over seeds with its 95 %
                            bootstrap CI (the summary's, ``experiment.stats``) as error bars; one panel per
                            factor and evaluation point, one series per combination of the other factors'
                            levels (slightly offset sideways so the bars do not hide each other), and, when
                            the runs were evaluated at several points, a panel of M against trials with one
                            series per condition. Named conditions (no factors): one panel, the conditions
                            side by side, one series per evaluation point (one condition: M against trials).
                            Axis labels in words with units (``metric_label``); a fraction in percent from 0.
  figures/learning_curves.png  the learning curves (CURVE_COLUMNS of learning.csv) against trials, one line
                            per condition: the mean over seeds, the band its 95 % bootstrap CI at each point
                            (``stats.curve_bands``).

Nothing here computes a number that a figure shows.
"""
from __future__ import annotations

import io
import math
import re
import textwrap

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..outputs.figures import trials_label
from . import stats
from .tables import level_text

FIGURE_DIR = "figures"
LEARNING_FIGURE = f"{FIGURE_DIR}/learning_curves.png"
DPI = 110
DODGE = 0.06          # sideways offset between series, in units of the level spacing
MAX_LEGEND = 16       # series named in a legend; more are drawn but not named
LOG_X_RATIO = 30      # trials axes span at least this ratio: logarithmic
MARKERS_UP_TO = 20    # a curve of this few points also gets markers (one point alone is no line)
# Learning-curve columns drawn, with their axis labels (learning.csv, handreach.learning.training): the success rate
# while learning, the mean steps per trial and the Adaptive Slope Method's N_max; curves without any of
# them get every column.
CURVE_COLUMNS = {"success": "success while learning (block) [%]", "mean_steps": "mean steps per trial",
                 "n_max": "N_max, Adaptive Slope [steps]"}
PERCENT_CURVES = ("success",)      # learning-curve columns that are fractions, drawn in percent
LABEL_WIDTH = 34                   # characters of an axis label's line
PAD = 0.12                         # in, free margin around each figure: no text touches its edge

# Axis labels of the experiment's metrics (engine.RATE_METRICS, the per-reach metrics of docs/metrics.md whose
# median runs.csv carries, the learning log's last block): words and units. A fraction is drawn in percent on
# an axis from 0.
FRACTIONS = {"success_rate": "success", "penalty_rate": "joint-limit penalty", "timeout_rate": "time-out",
             "single_peak_fraction": "one speed peak", "straight_fraction": "straight",
             "bell_shaped_fraction": "bell-shaped", "human_like_fraction": "human-like",
             "final_block_success": "success in the last training block"}
QUANTITIES = {"mean_time_s": "mean movement time [s]", "time_s": "movement time [s]",
              "path_length_ratio": "path length / chord", "deviation_ratio": "largest deviation / chord",
              "n_peaks": "speed peaks", "peak_speed": "peak speed [m/s]",
              "time_to_peak_ratio": "time to peak speed / movement time", "bell_rmse": "bell fit RMSE / peak speed",
              "time_to_peak_accel_ratio": "time to peak acceleration / movement time",
              "peak_to_mean_speed_ratio": "peak / mean speed", "accel_decel_time_ratio": "acceleration / deceleration time",
              "accel_to_speed_peak_time_ratio": "time to peak acceleration / time to peak speed",
              "speed_skewness": "speed skewness", "speed_kurtosis": "speed kurtosis", "ldlj": "LDLJ (log dimensionless jerk)",
              "sparc": "SPARC (spectral arc length)", "initial_direction_error_deg": "initial direction error [deg]",
              "endpoint_error_m": "endpoint error [m]"}


def metric_label(metric: str) -> tuple[str, bool]:
    """(axis label in words with its unit, whether the metric is a fraction drawn in percent) of a runs.csv
    metric: 'human_like_fraction' -> ('human-like [% of reached pairs]', True), 'sparc_median' ->
    ('median SPARC (spectral arc length)', False), 'fig3_success_rate' -> ('Fig. 3 pairs: success [%]', True);
    a metric of no known kind reads as its name with spaces."""
    prefix = ""
    if metric.startswith("fig3_"):
        prefix, metric = "Fig. 3 pairs: ", metric.removeprefix("fig3_")
    if metric in FRACTIONS:
        of = " of reached pairs" if metric.endswith("_fraction") else ""
        return f"{prefix}{FRACTIONS[metric]} [%{of}]", True
    median = metric.endswith("_median")
    base = metric.removesuffix("_median")
    words = QUANTITIES.get(base, base.replace("_", " "))
    return prefix + ("median " if median else "") + words, False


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
    fig.get_layout_engine().set(w_pad=PAD, h_pad=PAD)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _errorbar(ax, x, summaries, label, color, scale=1.0, line=True):
    mean = scale * np.array([s.mean for s in summaries], dtype=float)
    low = scale * np.array([s.ci_low for s in summaries], dtype=float)
    high = scale * np.array([s.ci_high for s in summaries], dtype=float)
    # No CI (one seed, all seeds equal): the point without a bar.
    yerr = np.nan_to_num(np.vstack([mean - low, high - mean]), nan=0.0)
    # Points joined where x is ordered (levels, trials); apart where x is a list of conditions.
    ax.errorbar(x, mean, yerr=yerr, fmt="o-" if line else "o", ms=4, lw=1, capsize=3, label=label, color=color)


def _color(i, n):
    import matplotlib
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return cmap(i % cmap.N)


def _legends(axes):
    """One legend for each set of series: panels that show the same series (the same metric at each
    evaluation point) share one, beside the last of them, not on it: it never hides a point, and no
    costly search for a free corner. A panel of one series needs none."""
    last = {}
    for ax in axes:
        handles, labels = ax.get_legend_handles_labels()
        if len(labels) > 1:
            last[tuple(labels)] = (ax, handles, labels)
    for ax, handles, labels in last.values():
        ax.legend(handles[:MAX_LEGEND], labels[:MAX_LEGEND], fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0)


def _suptitle(fig, text):
    """The figure's title, in as many lines as its width needs (10 pt: about 11 characters an inch)."""
    fig.suptitle(textwrap.fill(text, max(30, int(11 * fig.get_figwidth()))), fontsize=10)


def _fraction_axis(ax):
    """A fraction's axis, in percent: from 0 (a rate is never negative, an all-zero one sits on the
    axis) up to the data's top, at most 100 %."""
    all_zero = not ax.dataLim.y1 > 0       # also a panel with no point (its data limits are empty)
    ax.set_ylim(0.0, 100.0 if all_zero else min(ax.get_ylim()[1], 100.0))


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
    several_points = len(exp.trials_points) > 1
    label, fraction = metric_label(metric)
    scale = 100.0 if fraction else 1.0
    if not exp.factors:
        # Named conditions: one panel, the conditions side by side with one series per evaluation point
        # (it holds what a panel per point and one against training would show twice); a single
        # condition: that condition against training.
        names = list(exp.conditions)
        if len(names) == 1 and several_points:
            fig, axes = _grid(1)
            _against_training(axes[0], exp, cell, scale)
        else:
            fig, axes = _grid(1, width=max(4.4, 0.45 * len(names) + 2.0))
            ax = axes[0]
            points = exp.trials_points
            for j, trials in enumerate(points):
                present = [(i, cell[(c, trials)]) for i, c in enumerate(names) if (c, trials) in cell]
                x = np.array([i for i, _ in present], dtype=float) + (j - (len(points) - 1) / 2) * DODGE * 2
                _errorbar(ax, x, [s for _, s in present], f"at {trials_label(trials)} trials" if several_points
                          else None, _color(j, len(points)), scale, line=False)
            ax.set_xticks(np.arange(len(names)), names, rotation=30, ha="right", fontsize=8)
            ax.set_xlabel("condition")
            if not several_points:
                ax.set_title(f"at {trials_label(points[0])} trials", fontsize=9)
    else:
        factors = list(exp.factors)
        panels = [(f, t) for t in exp.trials_points for f in factors]
        fig, axes = _grid(len(panels) + several_points)
        for ax, (factor, trials) in zip(axes, panels):
            levels = exp.factors[factor]
            column = factors.index(factor)
            groups = stats.slices(exp, factor)
            n_series = len(groups)
            for j, (fixed, names) in enumerate(groups.items()):
                rows = [(levels.index(exp.levels(c)[column]), cell[(c, trials)])
                        for c in names if (c, trials) in cell and exp.levels(c)[column] in levels]
                rows.sort(key=lambda item: item[0])
                if not rows:
                    continue
                x = np.array([i for i, _ in rows]) + (j - (n_series - 1) / 2) * DODGE
                series = ", ".join(f"{k} = {level_text(v)}" for k, v in fixed) or None
                _errorbar(ax, x, [s for _, s in rows], series, _color(j, n_series), scale)
            ax.set_xticks(np.arange(len(levels)), [level_text(v) for v in levels])
            ax.set_xlabel(factor)
            ax.set_title(f"at {trials_label(trials)} trials", fontsize=9)
        if several_points:
            _against_training(axes[-1], exp, cell, scale)
    for ax in axes:
        ax.set_ylabel(textwrap.fill(label, LABEL_WIDTH))   # a long label in two lines, not beyond the panel
        ax.grid(alpha=0.3)
        if fraction:
            _fraction_axis(ax)
    _legends(axes)
    _suptitle(fig, f"{label}: mean over seeds, bars {100 * stats.CONFIDENCE:.0f} % bootstrap CI")
    return fig


def _against_training(ax, exp, cell, scale):
    """The metric against trials, one series per condition."""
    names = list(exp.conditions)
    for j, name in enumerate(names):
        points = [t for t in exp.trials_points if (name, t) in cell]
        if points:
            _errorbar(ax, points, [cell[(name, t)] for t in points], name if len(names) > 1 else None,
                      _color(j, len(names)), scale)
    _trials_axis(ax, exp.trials_points, ticks_at_points=True)
    ax.set_title("against training", fontsize=9)


def learning_figure(bands: dict, exp: stats.Experiment) -> Figure | None:
    """Learning curves per condition (mean over seeds, band: 95 % bootstrap CI of the mean); None without curves."""
    if not bands:
        return None
    columns = list(dict.fromkeys(c for band in bands.values() for c in band if c not in ("x", "n")))
    labels = {c: CURVE_COLUMNS.get(c, c) for c in columns}
    fig, axes = _grid(len(columns), width=4.6)
    names = [c for c in exp.conditions if c in bands]
    for ax, column in zip(axes, columns):
        scale = 100.0 if column in PERCENT_CURVES else 1.0
        for j, name in enumerate(names):
            band = bands[name]
            if column not in band:
                continue
            mean, low, high = (scale * np.asarray(v, dtype=float) for v in band[column])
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
        if scale != 1.0:
            _fraction_axis(ax)
    # Every panel shows the same conditions: one legend for the figure, beside the panels.
    handles, legend_labels = axes[0].get_legend_handles_labels()
    if len(legend_labels) > 1:
        fig.legend(handles[:MAX_LEGEND], legend_labels[:MAX_LEGEND], fontsize=7, loc="outside right upper")
    _suptitle(fig, f"Learning curves: mean over seeds, band {100 * stats.CONFIDENCE:.0f} % bootstrap CI of the mean")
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
