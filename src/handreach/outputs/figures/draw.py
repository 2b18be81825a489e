"""Drawing of the figures from the data of ``figures.data`` (matplotlib, Agg backend).

Each ``draw_*`` takes the data dict (and ``width``, the figure width in inches;
None: the figure's own size, the height follows the width) and returns a
matplotlib Figure; ``save`` writes it atomically as PNG (and PDF when asked) at
exactly that size, so a figure made for a journal column is the column's width.
Nothing here computes a number the figure shows: that is all in ``figures.data``.

Every drawn line carries a label that a legend of its figure shows: the shared
elements (visual cells, start, target, limits) in one legend per figure or panel.
"""
from __future__ import annotations

import io
from contextlib import contextmanager
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from ...core import sensor as sensor_core  # noqa: E402
from ...runtime.files import atomic_write_bytes  # noqa: E402
from .style import DEFAULT_DPI, STYLES, trials_label  # noqa: E402

COLORS = ("tab:blue", "tab:orange", "tab:green")
ANIMATION_SIZE = (8.0, 3.9)   # in; at ANIMATION_DPI the GIF is 800 x 390 px, readable at its natural size
ANIMATION_DPI = 100
SENSOR_SIDE = sensor_core.FIELD_SIZE   # m, side of the visual field
# Legend labels of the elements many panels share (Fig. 3 shows them once, in a figure legend).
TARGET_LABEL = "target (+) and touch range (square)"
GRID_LABEL = "5 x 5 visual cells"
SPEED_LIMIT_LABEL = "speed limit for the reward"
SHARED_LABELS = ("start", TARGET_LABEL, GRID_LABEL, SPEED_LIMIT_LABEL)


@contextmanager
def style(name: str = "default"):
    """matplotlib settings of a figure style (``figures.STYLES``) while drawing and saving."""
    with plt.rc_context(STYLES[name]):
        yield


def save(fig, path: Path, pdf: bool = False, dpi: int = DEFAULT_DPI) -> list[Path]:
    """Write ``fig`` to ``path`` (PNG) and, if ``pdf``, beside it as PDF; closes the figure.

    The page is the figure's own size (no tight bounding box): constrained layout
    keeps every label inside it, and the PNG is width x dpi pixels wide. The figure is
    laid out once before it is saved: constrained layout makes room for the tick labels
    it sees, and a panel's ticks can change when the layout resizes it (the labels of
    Fig. 3's speed axis gain a decimal at the double width, and its label ran 0.02 in
    off the page); laid out again over the settled ticks, everything fits.
    """
    _lay_out(fig)   # the ticks settle; each savefig lays the figure out again over them
    written = []
    formats = ["png"] + (["pdf"] if pdf else [])
    for fmt in formats:
        target = Path(path).with_suffix("." + fmt)
        buffer = io.BytesIO()
        fig.savefig(buffer, format=fmt, dpi=dpi)
        atomic_write_bytes(target, buffer.getvalue())
        written.append(target)
    plt.close(fig)
    return written


def _lay_out(fig):
    """Constrained layout once, without drawing: the panels take their sizes, and their ticks
    with them (the layout asks every axis for its tick labels' boxes)."""
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)


def draw_as_saved(fig):
    """Draw ``fig`` as ``save`` writes it: laid out once for its ticks to settle, then drawn,
    which lays it out again over them."""
    _lay_out(fig)
    fig.canvas.draw()


NARROW_WIDTH = 5.0   # in: below this, figures with many panels side by side stack them instead


def _narrow(width) -> bool:
    return width is not None and width < NARROW_WIDTH


def _figure(size, width=None, **subplots):
    """A constrained-layout figure of ``size`` (in) or, with ``width``, that width and the same aspect."""
    w, h = size
    if width is not None:
        w, h = float(width), h * float(width) / w
    return plt.subplots(figsize=(w, h), layout="constrained", **subplots)


def _legend(ax, exclude=(), **kwargs):
    """A legend with one entry per label (lines drawn twice under one label, e.g. +-limit, appear once),
    leaving out the labels in ``exclude`` (shown by a figure legend instead)."""
    handles, labels = ax.get_legend_handles_labels()
    unique = {label: handle for handle, label in zip(handles, labels) if label not in exclude}
    legend = ax.legend(list(unique.values()), list(unique), **kwargs)
    legend._handreach_entries = (list(unique.values()), list(unique))   # for a move to a figure legend
    return legend


INSIDE_LOCS = ("upper right", "upper left", "lower right", "lower left", "center right", "center left",
               "upper center", "lower center")
SAMPLE_PX = 2.0   # px between the points sampled along a drawn segment, when checking what a legend covers


def _sampled(xy, step=SAMPLE_PX):
    """Points (display px) every ``step`` px along the polyline ``xy`` (NaN rows break it)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = [xy[np.isfinite(xy).all(axis=1)]]
    for a, b in zip(xy[:-1], xy[1:]):
        if np.isfinite(a).all() and np.isfinite(b).all():
            n = int(np.hypot(*(b - a)) // step)
            if n > 0:
                f = np.linspace(0, 1, n + 2)[1:-1, None]
                out.append(a * (1 - f) + b * f)
    return np.vstack(out)


def drawn_points(ax) -> np.ndarray:
    """Display coordinates (px) of what ``ax`` draws in its data area: every line (its steps and its
    segments sampled every ``SAMPLE_PX``, a marker as its extent) and every patch's outline. What a
    legend inside the panel must not cover. Call after the figure is laid out (``canvas.draw``)."""
    from matplotlib.cbook import STEP_LOOKUP_MAP

    px_per_pt = ax.figure.dpi / 72.0
    points = [np.empty((0, 2))]
    for line in ax.get_lines():
        if not line.get_visible():
            continue
        x, y = (np.asarray(v, dtype=float) for v in line.get_data(orig=False))
        if not len(x):
            continue
        x, y = np.broadcast_arrays(x, y)
        drawstyle = line.get_drawstyle()
        if drawstyle in STEP_LOOKUP_MAP and drawstyle != "default":
            x, y = STEP_LOOKUP_MAP[drawstyle](x, y)
        xy = line.get_transform().transform(np.column_stack([x, y]))
        if line.get_linestyle() not in ("None", "none", " ", ""):
            points.append(_sampled(xy))
        if line.get_marker() not in (None, "None", "none", " ", ""):
            r = line.get_markersize() * px_per_pt / 2
            good = xy[np.isfinite(xy).all(axis=1)]
            points += [good] + [good + d for d in ((r, r), (r, -r), (-r, r), (-r, -r))]
    for patch in ax.patches:
        if patch.get_visible():
            points.append(_sampled(patch.get_transform().transform_path(patch.get_path()).vertices))
    return np.vstack(points)


def _covers(legend, points, renderer, pad=1.0) -> bool:
    box = legend.get_window_extent(renderer)
    return bool(np.any((box.x0 - pad < points[:, 0]) & (points[:, 0] < box.x1 + pad)
                       & (box.y0 - pad < points[:, 1]) & (points[:, 1] < box.y1 + pad)))


def _outside(legend, ax, side):
    """Put ``legend`` outside the data area of ``ax`` (constrained layout makes room): "right" beside
    it, "above" it, or "figure": its entries in a legend of the figure, below every panel."""
    if side == "figure":
        handles, labels = legend._handreach_entries
        legend.remove()
        fig = ax.figure
        fig.legend(handles, labels, loc="outside lower center", ncols=2 if fig.get_figwidth() < NARROW_WIDTH else 3)
        return
    if side == "above":
        spec = ax.get_subplotspec()
        loc, x = (("lower left", 0.0) if spec.is_first_col() else ("lower right", 1.0) if spec.is_last_col()
                  else ("lower center", 0.5))
        legend.set_bbox_to_anchor((x, 1.02), transform=ax.transAxes)
    else:
        loc = "upper left"
        legend.set_bbox_to_anchor((1.02, 1.0), transform=ax.transAxes)
    legend.set_loc(loc)
    legend.borderaxespad = 0.0
    legend._handreach_outside = True


def _free_corner(legend, points, renderer, locs) -> bool:
    """Move ``legend`` to the first of ``locs`` where it covers none of ``points``; False if none."""
    for loc in locs:
        legend.set_loc(loc)
        if not _covers(legend, points, renderer):
            return True
    return False


HEADROOM = (0.1, 0.2, 0.3, 0.45, 0.6)   # fractions of a panel's y-span it may grow by to free a top corner


def _raise_top(ax, legend, renderer) -> bool:
    """Raise the upper y-limit of ``ax`` (by ``HEADROOM``) until a top corner is free for ``legend``;
    False (the limit as it was) if none is."""
    low, high = ax.get_ylim()
    for grow in HEADROOM:
        ax.set_ylim(low, high + grow * (high - low))
        if _free_corner(legend, drawn_points(ax), renderer, ("upper right", "upper left", "upper center")):
            return True
    ax.set_ylim(low, high)
    return False


def place_legends(fig, outside=None, headroom=()):
    """Move every legend inside a panel of ``fig`` to a corner (``INSIDE_LOCS``, in that order) where it
    covers nothing the panel draws (``drawn_points``), or, where there is none, outside the panel
    (``outside``: {axes: "right", "above" or "figure"}, default "right"; see ``_outside``). A panel
    in ``headroom`` (a curve against time) first gets room above its curves (``_raise_top``).
    matplotlib's loc="best" only minimises the overlap, which a panel full of lines never brings to
    zero. Laid out again after each move: a legend put outside shrinks the panels, so the others are
    checked once more."""
    outside = outside or {}
    for _ in range(4):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        moved = False
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is None or getattr(legend, "_handreach_outside", False):
                continue
            points = drawn_points(ax)
            if not _covers(legend, points, renderer):
                continue
            moved = True
            if not (_free_corner(legend, points, renderer, INSIDE_LOCS)
                    or ax in headroom and _raise_top(ax, legend, renderer)):
                _outside(legend, ax, outside.get(ax, "right"))
        if not moved:
            return fig
    return fig


def _figure_legend(fig, ax, ncols=3):
    """The entries of ``ax`` (one per label) in a legend of the figure, below every panel."""
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    return fig.legend(list(unique.values()), list(unique), loc="outside lower center", ncols=ncols)


def _legend_above(ax, exclude=(), ncols=1):
    """A legend just above the panel, outside its data area, so that it covers no curve whatever the
    data (constrained layout makes room for it). Aligned with the panel's outer edge in the first and
    last column, so that a legend wider than a narrow panel spills inward, not off the page."""
    spec = ax.get_subplotspec()
    loc, x = (("lower left", 0.0) if spec.is_first_col() else ("lower right", 1.0) if spec.is_last_col()
              else ("lower center", 0.5))
    return _legend(ax, exclude, loc=loc, bbox_to_anchor=(x, 1.02), borderaxespad=0.0, ncols=ncols, handlelength=1.5)


def _count_axis(axis):
    """A trials or steps axis: short tick labels ('10k', '1.5M', ``trials_label``), at most 6 of them
    on a linear axis, so that they never run together at any width."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    if axis.axes.get_xscale() == "linear":
        axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10], integer=True))
    axis.set_major_formatter(FuncFormatter(lambda v, _: trials_label(v)))


def sensor_grid(ax, size=None, cell=sensor_core.CELL_SIZE, n=sensor_core.N_CELLS, label=None):
    """The 5 x 5 visual cells as one light grid line (NaN-separated), the sensor's outline solid."""
    size = n * cell if size is None else size
    label = GRID_LABEL if label is None else label
    xs, ys = [], []
    for k in range(n + 1):
        xs += [k * cell, k * cell, np.nan, 0.0, size, np.nan]
        ys += [0.0, size, np.nan, k * cell, k * cell, np.nan]
    ax.plot(xs, ys, color="0.8", lw=0.6, zorder=0, label=label)
    ax.add_patch(Rectangle((0, 0), size, size, fill=False, ec="0.3", lw=1.2, zorder=1))


def touch_square(ax, target, touch_size, color="0.4", ls="-", label=TARGET_LABEL):
    """The square around the target inside which the hand touches it (|dx|, |dy| < touch_size)."""
    ax.add_patch(Rectangle((target[0] - touch_size, target[1] - touch_size), 2 * touch_size, 2 * touch_size,
                           fill=False, ec=color, lw=1.0, ls=ls, zorder=2))
    ax.plot(*target, marker="+", color=color, ms=8, ls="none", zorder=3, label=label)


def _top(curves, margin=0.05) -> float:
    """An upper y-limit above every value of ``curves`` by ``margin`` of the range from 0."""
    top = max((float(np.nanmax(c)) for c in curves if np.size(c) and np.isfinite(c).any()), default=1.0)
    return top * (1 + margin) if top > 0 else 1.0


def _space_axes(ax, low=-0.02, high=0.32):
    ax.set_xlim(low, high)
    ax.set_ylim(low, high)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _outcome_note(reach):
    return "" if reach.reached else f" ({reach.outcome})"


def draw_fig3(data, width=None):
    """(a) hand paths and (b) tangential speed for each start: two rows of four panels,
    one column per start (a narrow figure: one row per start, path beside speed). The
    speed panels share their y-axis, so the curves compare across starts."""
    points, reaches = data["points"], data["reaches"]
    if _narrow(width):
        fig, axes = _figure((7, 4.0 * len(points)), width, nrows=len(points), ncols=2)
        panels = [(axes[k, 0], axes[k, 1]) for k in range(len(points))]
    else:
        fig, axes = _figure((4 * len(points), 8.4), width, nrows=2, ncols=len(points),
                            gridspec_kw=dict(height_ratios=(1, 0.8)))
        panels = [(axes[0, k], axes[1, k]) for k in range(len(points))]
    first_speed = panels[0][1]
    # One view for every path panel: the visual field, or wider where a path leaves it (an arm early
    # in learning swings out), so that no path runs off its panel.
    hands = np.vstack([r.hand for r in reaches] + [[(0.0, 0.0), (SENSOR_SIDE, SENSOR_SIDE)]])
    view = (min(-0.02, float(hands.min()) - 0.02), max(0.32, float(hands.max()) + 0.02))
    for col, start in enumerate(points):
        ax_path, ax_speed = panels[col]
        if col:
            ax_speed.sharey(first_speed)
            if not _narrow(width):
                ax_speed.tick_params(labelleft=False)
        sensor_grid(ax_path)
        mine = [r for r in reaches if r.start == tuple(start)]
        for k, reach in enumerate(mine):
            color = COLORS[k % len(COLORS)]
            label = f"{k + 1} → ({reach.target[0]:.2f}, {reach.target[1]:.2f}){_outcome_note(reach)}"
            touch_square(ax_path, reach.target, data["touch_size"], color=color)
            ax_path.plot(reach.hand[:, 0], reach.hand[:, 1], color=color, label=label)
            ax_path.annotate(str(k + 1), reach.target, xytext=(4, 4), textcoords="offset points", color=color)
            ax_speed.plot(reach.t, reach.speed, color=color, label=label)
        ax_path.plot(*start, "ko", ms=5, zorder=4, label="start")
        _space_axes(ax_path, *view)
        if col and not _narrow(width):   # one view for the row: its y scale is read off the first panel
            ax_path.tick_params(labelleft=False)
            ax_path.set_ylabel("")
        ax_path.set_title(f"({col + 1}) start ({start[0]:.2f}, {start[1]:.2f})")
        ax_speed.axhline(data["speed_limit"], color="k", ls="--", lw=1.0, label=SPEED_LIMIT_LABEL)
        ax_speed.set_xlabel("time [s]")
        if col == 0 or _narrow(width):
            ax_speed.set_ylabel("hand speed [m/s]")
        _legend_above(ax_speed, exclude=SHARED_LABELS)
    # One scale for the shared speed axes, set once from every curve (a limit set per panel would
    # freeze the scale at the curves drawn so far).
    first_speed.set_ylim(0.0, _top([r.speed for r in reaches] + [[data["speed_limit"]]]))
    # The elements every panel shares, once for the figure.
    shared = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label in SHARED_LABELS:
                shared.setdefault(label, handle)
    fig.legend(list(shared.values()), list(shared), loc="outside lower center",
               ncols=1 if _narrow(width) else len(shared))
    return fig


def draw_fig4(data, width=None):
    """The arm with its hand at each Fig. 3 point; the axes hold every link end with a margin."""
    fig, ax = _figure((6, 4.8), width)
    sensor_grid(ax)
    bx, by = data["base"]
    for k, (elbow, hand) in enumerate(zip(data["elbows"], data["hands"])):
        th1, th2 = data["angles"][k]
        ax.plot([bx, elbow[0], hand[0]], [by, elbow[1], hand[1]], "-o", color=f"C{k}", lw=2, ms=4,
                label=f"hand ({hand[0]:.2f}, {hand[1]:.2f}): θ1 {th1:.2f}, θ2 {th2:.2f} rad")
    ax.plot(bx, by, "ks", ms=8, label="shoulder")
    ends = np.vstack([[data["base"]], data["elbows"], data["hands"], [(0.0, 0.0), (SENSOR_SIDE, SENSOR_SIDE)]])
    margin = 0.04
    ax.set_xlim(ends[:, 0].min() - margin, ends[:, 0].max() + margin)
    ax.set_ylim(ends[:, 1].min() - margin, ends[:, 1].max() + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"arm at the {len(data['hands'])} starts of Fig. 3")
    fig.legend(loc="outside lower center", ncols=1 if _narrow(width) else 2)
    return fig


def draw_fig5(data, width=None):
    """Torques (held over each step) and joint velocities against time, with the +-velocity limit."""
    reach = data["reach"]
    fig, (ax_tau, ax_w) = _figure((6.5, 6.2), width, nrows=2, ncols=1, sharex=True)
    t = data["t"]
    for j in range(2):
        ax_tau.step(t[:-1], data["torques"][:, j], where="post", color=f"C{j}", label=f"joint {j + 1}")
        ax_w.plot(t, data["velocities"][:, j], color=f"C{j}", label=f"joint {j + 1}")
    limit = data["velocity_limit"]
    for sign in (1, -1):
        ax_w.axhline(sign * limit, color="k", ls="--", lw=0.8, label=f"joint-speed limit ±{limit:.2f} rad/s")
    for ax in (ax_tau, ax_w):
        ax.grid(True, lw=0.3)
    ax_tau.set_ylabel("torque [N m]")
    ax_w.set_ylabel("angular velocity [rad/s]")
    ax_w.set_xlabel("time [s]")
    # Both panels draw joint 1 and joint 2 in the same colours: one legend for the figure, below it
    # (in the velocity panel the limits run along the top and bottom and the curves between them, so
    # no corner would be free).
    _figure_legend(fig, ax_w)
    ax_tau.set_title(f"start ({reach.start[0]:.2f}, {reach.start[1]:.2f}), target "
                     f"({reach.target[0]:.2f}, {reach.target[1]:.2f}){_outcome_note(reach)}")
    return fig


def draw_fig6(data, width=None):
    """Value map with the hand motion vectors at rest and a key for the arrow scale."""
    fig, ax = _figure((7, 6.4), width)
    x, y = data["x"], data["y"]
    step = x[1] - x[0]
    image = ax.imshow(data["value"], origin="lower", cmap="viridis",
                      extent=(x[0] - step / 2, x[-1] + step / 2, y[0] - step / 2, y[-1] + step / 2))
    ax.contour(x, y, data["value"], levels=10, colors="w", linewidths=0.5, alpha=0.6)
    fig.colorbar(image, ax=ax, label="value V", shrink=0.85)
    qx, qy = data["qx"], data["qy"]
    accel = data["accel"]
    arrows = ax.quiver(qx[None, :].repeat(len(qy), 0), qy[:, None].repeat(len(qx), 1), accel[..., 0],
                       accel[..., 1], color="w", angles="xy", pivot="tail", width=0.004)
    key = data["arrow_key"]
    ax.quiverkey(arrows, 0.80, 1.03, key, f"{key:g} m/s²", labelpos="E", coordinates="axes", color="k")
    ax.add_patch(Rectangle((0, 0), data["sensor_size"], data["sensor_size"], fill=False, ec="r", lw=1.5,
                           label="visual field"))
    touch_square(ax, data["target"], data["touch_size"], color="r")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"target ({data['target'][0]:.2f}, {data['target'][1]:.2f})", loc="left")
    fig.legend(loc="outside lower center", ncols=1 if _narrow(width) else 2)
    return fig


def _path_and_speed(data, title_lines, width=None, peaks=None, smooth=None):
    """Hand path beside its speed curve (a narrow figure: path above speed); the path
    panel's title is ``title_lines`` on one line each."""
    reach = data["reach"]
    if _narrow(width):
        fig, (ax_path, ax_speed) = _figure((5.5, 9.5), width, nrows=2, ncols=1, height_ratios=(1.2, 0.8))
    else:
        fig, (ax_path, ax_speed) = _figure((11, 5.8), width, nrows=1, ncols=2, width_ratios=(1, 1.1))
    title = "\n".join(title_lines)
    sensor_grid(ax_path)
    touch_square(ax_path, reach.target, data["touch_size"])
    if "arm" in data:
        arm = data["arm"]
        ax_path.plot(arm[:, 0], arm[:, 1], "-o", color="0.5", lw=2, ms=3, label="arm at start")
    ax_path.plot(reach.hand[:, 0], reach.hand[:, 1], color="C0", label="hand path")
    ax_path.plot([reach.hand[0, 0], reach.hand[-1, 0]], [reach.hand[0, 1], reach.hand[-1, 1]], ":", color="0.4",
                 lw=1, label="straight line")
    ax_path.plot(*reach.start, "ko", ms=5, label="start")
    # A square view that holds the visual field, the path, the touch square and the arm, with a margin.
    half = data["touch_size"]
    held = [reach.hand, [(0.0, 0.0), (SENSOR_SIDE, SENSOR_SIDE)],
            [(reach.target[0] - half, reach.target[1] - half), (reach.target[0] + half, reach.target[1] + half)]]
    if "arm" in data:
        held.append(data["arm"])
    held = np.vstack(held)
    _space_axes(ax_path, float(held.min()) - 0.03, float(held.max()) + 0.03)
    ax_path.set_title(title)
    _legend(ax_path)
    ax_speed.plot(reach.t, reach.speed, color="C0", label="hand speed")
    if smooth is not None:
        ax_speed.plot(reach.t, smooth, color="C1", lw=1.2, label="smoothed (peak counting)")
    if peaks is not None and len(peaks):
        ax_speed.plot(reach.t[peaks], smooth[peaks], "v", color="C3", ms=8, ls="none",
                      label=f"{len(peaks)} speed peaks")
    ax_speed.axhline(data["speed_limit"], color="k", ls="--", lw=1.0, label=SPEED_LIMIT_LABEL)
    _legend(ax_speed)
    ax_speed.set_xlabel("time [s]")
    ax_speed.set_ylabel("hand speed [m/s]")
    ax_speed.set_ylim(0.0, _top([reach.speed, [data["speed_limit"]]] + ([] if smooth is None else [smooth])))
    m = data["metrics"]
    ax_speed.set_title(f"path ratio {m['path_length_ratio']:.3f}, deviation {m['deviation_ratio']:.3f}, "
                       f"{m['n_peaks']} peak(s)")
    return place_legends(fig, outside={ax_path: "figure"}, headroom=(ax_speed,))


def draw_fig7(data, width=None):
    reach = data["reach"]
    status = [] if data["reached"] else [f"NOT reached ({reach.outcome}) from any of {data['tried']} candidates"]
    return _path_and_speed(data, [f"start ({reach.start[0]:.2f}, {reach.start[1]:.2f}) outside the visual field,",
                                  f"target ({reach.target[0]:.2f}, {reach.target[1]:.2f})", *status], width)


def draw_fig8(data, width=None):
    if not data["found"]:
        fig, ax = _figure((7, 2.5), width)
        ax.axis("off")
        ax.text(0.5, 0.5, f"Fig. 8: none found among {data['n_pairs']} pairs\n(no reached pair with two or "
                          f"more speed peaks; random pairs, seed {data['seed']})", ha="center", va="center")
        return fig
    reach = data["reach"]
    return _path_and_speed(data, [f"start ({reach.start[0]:.2f}, {reach.start[1]:.2f}), target "
                                  f"({reach.target[0]:.2f}, {reach.target[1]:.2f}):",
                                  f"the least straight of {data['n_pairs']} random pairs"],
                           width, peaks=data["peaks"], smooth=data["smooth_speed"])


def draw_learning(data, width=None, log_x=False):
    """Five panels of the learning log against trials, 2 x 3 (narrow: 3 x 2). ``log_x``: trials on a
    log axis, which spreads out the first tens of thousands of trials where most of the learning happens."""
    if data.get("kind") == "baseline":
        return _draw_baseline_learning(data, width, log_x)
    trials = data["trial_end"]
    if _narrow(width):
        fig, axes = _figure((7, 10.5), width, nrows=3, ncols=2, sharex=True)
        a, b, c, d, e, f = axes.flat
    else:
        fig, axes = _figure((14, 7), width, nrows=2, ncols=3, sharex=True)
        (a, b, c), (d, e, f) = axes
    for key, color in (("success", "C2"), ("penalty", "C3"), ("timeout", "C7")):
        a.plot(trials, data[key], color=color, label=key)
    a.set_ylabel("fraction of trials")
    a.set_ylim(-0.02, 1.02)
    b.plot(trials, data["mean_steps"], label="all trials")
    b.plot(trials, data["mean_steps_success"], label="successful trials")
    b.set_ylabel("mean steps per trial")
    c.plot(trials, data["n_max"], color="C4", label="step limit N_max")
    c.set_ylabel("N_max [steps]")
    d.plot(trials, data["amplitude"], color="C1", label="exploration amplitude")
    d.set_ylabel("amplitude A")
    e.plot(trials, data["start_radius"], color="C5", label="start range half-width")
    e.set_ylabel("half-width [m]")
    for ax in (a, b, c, d, e):
        _legend_above(ax, ncols=3 if ax is a and not _narrow(width) else 1)
        if log_x:
            ax.set_xscale("log")
        _count_axis(ax.xaxis)
    f.axis("off")
    for ax in (d, e) + ((c,) if not _narrow(width) else ()):   # the panels with no panel below them
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlabel("trials")
    return fig


def _draw_baseline_learning(data, width=None, log_x=False):
    """A baseline's curve: outcomes and steps per reach, without exploration, against environment steps."""
    steps = data["env_steps"]
    fig, (a, b) = _figure((10, 4), width, nrows=2 if _narrow(width) else 1, ncols=1 if _narrow(width) else 2,
                          sharex=True)
    for key, color in (("success", "C2"), ("penalty", "C3"), ("timeout", "C7")):
        a.plot(steps, data[key], color=color, label=key)
    a.set_ylabel("fraction of evaluation reaches")
    a.set_ylim(-0.02, 1.02)
    b.plot(steps, data["mean_steps"], color="C0", label="mean steps per reach")
    b.set_ylabel("mean steps per reach")
    for ax in (a, b):
        _legend_above(ax, ncols=3 if ax is a else 1)
        if log_x:
            ax.set_xscale("log")
        ax.xaxis.set_tick_params(labelbottom=True)
        _count_axis(ax.xaxis)
        ax.set_xlabel("environment steps")
    return fig


def save_animation(data, path: Path, fps=15) -> Path:
    """Arm and sensor image side by side, one frame per entry of data['frames'], as a GIF.

    Frames are drawn on the Agg canvas and encoded by Pillow with one shared
    palette: each frame is drawn once (matplotlib's animation writers draw it
    twice), which halves the time.
    """
    from PIL import Image

    frames = data["frames"]
    fig, (ax_arm, ax_eye) = plt.subplots(1, 2, figsize=ANIMATION_SIZE, dpi=ANIMATION_DPI, layout="constrained",
                                         gridspec_kw=dict(width_ratios=(1.3, 1)))
    sensor_grid(ax_arm, data["sensor_size"], data["cell"])
    ax_arm.set_xlim(-0.15, 0.45)
    ax_arm.set_ylim(-0.12, 0.48)
    ax_arm.set_aspect("equal")
    ax_arm.set_xticks([])
    ax_arm.set_yticks([])
    (arm_line,) = ax_arm.plot([], [], "-o", color="0.3", lw=3, ms=4)
    (trail,) = ax_arm.plot([], [], color="C0", lw=1)
    half = data["object_size"] / 2
    hand_box = Rectangle((0, 0), 2 * half, 2 * half, fc="C0", alpha=0.6)
    target_box = Rectangle((0, 0), 2 * half, 2 * half, fc="C3", alpha=0.6)
    ax_arm.add_patch(hand_box)
    ax_arm.add_patch(target_box)
    title = ax_arm.set_title("")
    image = ax_eye.imshow(frames[0]["visual"].T, origin="lower", cmap="gray_r", vmin=0, vmax=1,
                          extent=(0, data["sensor_size"], 0, data["sensor_size"]))
    ax_eye.set_title("5 x 5 visual sensor")
    ax_eye.set_xticks([])
    ax_eye.set_yticks([])
    title.set_text("reach 1, t = 0.00 s (blue: hand, red: target)")   # the longest title, for the layout
    fig.canvas.draw()
    fig.set_layout_engine("none")   # lay out once: every frame has the same panels (5x faster)

    pictures = []
    for k, frame in enumerate(frames):
        arm = frame["arm"]
        arm_line.set_data(arm[:, 0], arm[:, 1])
        same = [f["hand"] for f in frames[:k + 1] if f["reach"] == frame["reach"]]
        trail.set_data([h[0] for h in same], [h[1] for h in same])
        hand_box.set_xy((frame["hand"][0] - half, frame["hand"][1] - half))
        target_box.set_xy((frame["target"][0] - half, frame["target"][1] - half))
        image.set_data(frame["visual"].T)   # visual is [ix, iy]; imshow wants rows = y
        title.set_text(f"reach {frame['reach'] + 1}, t = {frame['t']:.2f} s (blue: hand, red: target)")
        fig.canvas.draw()
        rgb = Image.frombuffer("RGBA", fig.canvas.get_width_height(), fig.canvas.buffer_rgba()).convert("RGB")
        pictures.append(rgb)
    plt.close(fig)
    palette = pictures[0].quantize(colors=64)
    pictures = [p.quantize(palette=palette, dither=Image.Dither.NONE) for p in pictures]   # flat colours: no dither
    buffer = io.BytesIO()
    pictures[0].save(buffer, format="GIF", save_all=True, append_images=pictures[1:],
                     duration=int(1000 / fps), loop=0)
    atomic_write_bytes(path, buffer.getvalue())
    return Path(path)
