"""Figures of ``handreach compare``: the learned path and speed curve with the three
models, per pair, and one summary figure. Matplotlib's Agg canvas directly (no
pyplot state), written atomically as PNG."""
from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ..core.sensor import FIELD_SIZE as SENSOR   # m, side of the visual field
from ..runtime.files import atomic_write_bytes
from .minimum_jerk import profile

STYLES = dict(mj=dict(color="tab:orange", ls="--", label="minimum jerk"),
              mtc=dict(color="tab:green", ls="-.", label="min. torque change"),
              mt=dict(color="tab:red", ls=":", label="minimum time"))


def save_png(fig: Figure, path, dpi=120):
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    atomic_write_bytes(path, buffer.getvalue())


def _field(ax, touch_size):
    ax.add_patch(Rectangle((0, 0), SENSOR, SENSOR, fill=False, color="0.6", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _legend(ax, **kwargs):
    """One legend entry per label (many curves drawn under one label appear once)."""
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(list(unique.values()), list(unique), **kwargs)


def pair_figure(path, reach, models, speed_limit, touch_size, title=""):
    """Write ``draw_pair`` as PNG."""
    save_png(draw_pair(reach, models, speed_limit, touch_size, title), path)


def draw_pair(reach, models, speed_limit, touch_size, title=""):
    """Hand path (left) and tangential speed against time (right): the learned reach and each model."""
    fig = Figure(figsize=(10, 4.2))
    ax_path, ax_speed = fig.subplots(1, 2)
    _field(ax_path, touch_size)
    tx, ty = reach.target
    ax_path.add_patch(Rectangle((tx - touch_size, ty - touch_size), 2 * touch_size, 2 * touch_size,
                                fill=False, color="0.3", lw=0.8, ls="--"))
    ax_path.plot(reach.hand[:, 0], reach.hand[:, 1], color="tab:blue", lw=2, label=f"learned ({reach.outcome})")
    ax_speed.plot(reach.t, reach.speed, color="tab:blue", lw=2, label="learned")
    for prefix, style in STYLES.items():
        traj = models.get(prefix)
        if traj is None or not traj.ok:
            continue
        ax_path.plot(traj.hand[:, 0], traj.hand[:, 1], lw=1.5, **style)
        ax_speed.plot(traj.t, traj.speed, lw=1.5, **style)
    ax_path.plot([reach.start[0]], [reach.start[1]], "ko", ms=4, label="start")
    ax_path.plot([tx], [ty], "k+", ms=8, label="target (touch range dashed)")
    _legend(ax_path, fontsize=7, loc="best")
    ax_speed.axhline(speed_limit, color="0.5", ls="--", lw=0.8, label="speed limit for the reward")
    ax_speed.set_xlabel("t [s]")
    ax_speed.set_ylabel("hand speed [m/s]")
    _legend(ax_speed, fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def summary_figure(path, reaches, all_models, rows, touch_size):
    """Write ``draw_summary`` as PNG."""
    save_png(draw_summary(reaches, all_models, rows, touch_size), path)


def draw_summary(reaches, all_models, rows, touch_size):
    """(a) learned and minimum-torque-change paths; (b) learned speed curves, each
    over its own duration and peak, with the minimum-jerk profile; (c) learned T
    over minimum time, per pair."""
    fig = Figure(figsize=(14, 4.5))
    ax_path, ax_speed, ax_time = fig.subplots(1, 3)
    _field(ax_path, touch_size)
    for reach, models in zip(reaches, all_models):
        ax_path.plot(reach.hand[:, 0], reach.hand[:, 1], color="tab:blue", lw=1.2, label="learned")
        mtc = models.get("mtc")
        if mtc is not None and mtc.ok:
            ax_path.plot(mtc.hand[:, 0], mtc.hand[:, 1], **STYLES["mtc"], lw=1)
        if reach.reached and reach.speed.max() > 0:
            ax_speed.plot(reach.t / reach.duration, reach.speed / reach.speed.max(), color="tab:blue",
                          lw=0.8, alpha=0.7, label="learned (reached pairs)")
    ax_path.set_title("hand paths", fontsize=9)
    _legend(ax_path, fontsize=7, loc="best")
    s = np.linspace(0, 1, 201)
    _, vel, _ = profile(s)
    ax_speed.plot(s, vel / vel.max(), color="k", lw=2, label="minimum jerk")
    ax_speed.set_xlabel("t / T")
    ax_speed.set_ylabel("speed / peak speed")
    ax_speed.set_title("speed curves, normalised", fontsize=9)
    _legend(ax_speed, fontsize=7)
    ratios = [r["mt_time_over_min"] for r in rows]
    ax_time.bar(np.arange(len(rows)), [np.nan if v is None else v for v in ratios], color="tab:red")
    ax_time.axhline(1.0, color="k", lw=0.8, label="as fast as possible")
    _legend(ax_time, fontsize=7)
    ax_time.set_xticks(np.arange(len(rows)), [str(r["index"]) for r in rows], fontsize=7)
    ax_time.set_xlabel("pair")
    ax_time.set_ylabel("learned T / minimum time")
    ax_time.set_title("time over minimum time (reward condition)", fontsize=9)
    fig.tight_layout()
    return fig
