"""Drawing of the figures from the data of ``figures.data`` (matplotlib, Agg backend).

Each ``draw_*`` takes the data dict and returns a matplotlib Figure; ``save``
writes it atomically as PNG (and PDF when asked). Nothing here computes a
number the figure shows: that is all in ``figures.data``.
"""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from ..core import sensor as sensor_core  # noqa: E402
from ..files import atomic_write_bytes  # noqa: E402

COLORS = ("tab:blue", "tab:orange", "tab:green")
DPI = 110


def save(fig, path: Path, pdf: bool = False) -> list[Path]:
    """Write ``fig`` to ``path`` (PNG) and, if ``pdf``, beside it as PDF; closes the figure."""
    written = []
    formats = ["png"] + (["pdf"] if pdf else [])
    for fmt in formats:
        target = Path(path).with_suffix("." + fmt)
        buffer = io.BytesIO()
        fig.savefig(buffer, format=fmt, dpi=DPI, bbox_inches="tight")
        atomic_write_bytes(target, buffer.getvalue())
        written.append(target)
    plt.close(fig)
    return written


def sensor_grid(ax, size=None, cell=sensor_core.CELL_SIZE, n=sensor_core.N_CELLS):
    """The 5 x 5 visual cells as a light grid, the sensor's outline solid."""
    size = n * cell if size is None else size
    for k in range(n + 1):
        ax.plot([k * cell, k * cell], [0, size], color="0.8", lw=0.6, zorder=0)
        ax.plot([0, size], [k * cell, k * cell], color="0.8", lw=0.6, zorder=0)
    ax.add_patch(Rectangle((0, 0), size, size, fill=False, ec="0.3", lw=1.2, zorder=1))


def touch_square(ax, target, touch_size, color="0.4", ls="-"):
    """The square around the target inside which the hand touches it (|dx|, |dy| < touch_size)."""
    ax.add_patch(Rectangle((target[0] - touch_size, target[1] - touch_size), 2 * touch_size, 2 * touch_size,
                           fill=False, ec=color, lw=1.0, ls=ls, zorder=2))
    ax.plot(*target, marker="+", color=color, ms=8, zorder=3)


def _space_axes(ax, low=-0.02, high=0.32):
    ax.set_xlim(low, high)
    ax.set_ylim(low, high)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _outcome_note(reach):
    return "" if reach.reached else f" ({reach.outcome})"


def draw_fig3(data):
    """Two rows of four panels: (a) hand paths, (b) tangential speed, one column per start."""
    points, reaches = data["points"], data["reaches"]
    fig, axes = plt.subplots(2, len(points), figsize=(4 * len(points), 8), gridspec_kw=dict(height_ratios=(1, 0.8)))
    for col, start in enumerate(points):
        ax_path, ax_speed = axes[0, col], axes[1, col]
        sensor_grid(ax_path)
        mine = [r for r in reaches if r.start == tuple(start)]
        for k, reach in enumerate(mine):
            color = COLORS[k % len(COLORS)]
            touch_square(ax_path, reach.target, data["touch_size"], color=color)
            ax_path.plot(reach.hand[:, 0], reach.hand[:, 1], color=color, lw=1.6, label=f"{k + 1}{_outcome_note(reach)}")
            ax_path.annotate(str(k + 1), reach.target, xytext=(4, 4), textcoords="offset points", color=color)
            ax_speed.plot(reach.t, reach.speed, color=color, lw=1.6, label=f"{k + 1} → ({reach.target[0]:.2f}, "
                                                                           f"{reach.target[1]:.2f}){_outcome_note(reach)}")
        ax_path.plot(*start, "ko", ms=5, zorder=4)
        _space_axes(ax_path)
        ax_path.set_title(f"({col + 1}) start ({start[0]:.2f}, {start[1]:.2f})")
        ax_speed.axhline(data["speed_limit"], color="k", ls="--", lw=1.0)
        ax_speed.set_xlabel("time [s]")
        ax_speed.set_ylabel("hand speed [m/s]")
        ax_speed.set_ylim(bottom=0)
        ax_speed.legend(fontsize=8, loc="upper right")
    fig.suptitle("Fig. 3: (a) hand paths and (b) tangential speed for 12 start/target combinations "
                 "(large square: touch range; broken line: speed limit for the reward)")
    fig.tight_layout()
    return fig


def draw_fig4(data):
    fig, ax = plt.subplots(figsize=(6, 5.5))
    sensor_grid(ax)
    bx, by = data["base"]
    for k, (elbow, hand) in enumerate(zip(data["elbows"], data["hands"])):
        th1, th2 = data["angles"][k]
        ax.plot([bx, elbow[0], hand[0]], [by, elbow[1], hand[1]], "-o", color=f"C{k}", lw=2, ms=4,
                label=f"hand ({hand[0]:.2f}, {hand[1]:.2f}): θ1 {th1:.2f}, θ2 {th2:.2f} rad")
    ax.plot(bx, by, "ks", ms=8)
    ax.set_xlim(bx - 0.05, 0.35)
    ax.set_ylim(-0.05, 0.45)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("Fig. 4: arm configuration at the start locations")
    return fig


def draw_fig5(data):
    reach = data["reach"]
    fig, (ax_tau, ax_w) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True)
    t = data["t"]
    for j in range(2):
        ax_tau.step(t[:-1], data["torques"][:, j], where="post", color=f"C{j}", label=f"joint {j + 1}")
        ax_w.plot(t, data["velocities"][:, j], color=f"C{j}", label=f"joint {j + 1}")
    ax_tau.axhline(0, color="0.6", lw=0.8)
    ax_w.axhline(0, color="0.6", lw=0.8)
    ax_tau.set_ylabel("torque [N m]")
    ax_w.set_ylabel("angular velocity [rad/s]")
    ax_w.set_xlabel("time [s]")
    ax_tau.legend(fontsize=8)
    ax_w.legend(fontsize=8)
    ax_tau.set_title(f"Fig. 5: start ({reach.start[0]:.2f}, {reach.start[1]:.2f}), target "
                     f"({reach.target[0]:.2f}, {reach.target[1]:.2f}){_outcome_note(reach)}")
    fig.tight_layout()
    return fig


def draw_fig6(data):
    fig, ax = plt.subplots(figsize=(7, 6))
    x, y = data["x"], data["y"]
    step = x[1] - x[0]
    image = ax.imshow(data["value"], origin="lower", cmap="viridis",
                      extent=(x[0] - step / 2, x[-1] + step / 2, y[0] - step / 2, y[-1] + step / 2))
    ax.contour(x, y, data["value"], levels=10, colors="w", linewidths=0.5, alpha=0.6)
    fig.colorbar(image, ax=ax, label="value V", shrink=0.85)
    qx, qy = data["qx"], data["qy"]
    accel = data["accel"]
    ax.quiver(qx[None, :].repeat(len(qy), 0), qy[:, None].repeat(len(qx), 1), accel[..., 0], accel[..., 1],
              color="w", angles="xy", pivot="tail", width=0.004)
    ax.add_patch(Rectangle((0, 0), data["sensor_size"], data["sensor_size"], fill=False, ec="r", lw=1.5))
    touch_square(ax, data["target"], data["touch_size"], color="r")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Fig. 6: value and hand motion vector (from the torque output) at rest,\n"
                 f"target ({data['target'][0]:.2f}, {data['target'][1]:.2f}); large square: sensor, "
                 f"small: touch range")
    return fig


def _path_and_speed(data, title, peaks=None, smooth=None):
    reach = data["reach"]
    fig, (ax_path, ax_speed) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw=dict(width_ratios=(1, 1.1)))
    sensor_grid(ax_path)
    touch_square(ax_path, reach.target, data["touch_size"])
    if "arm" in data:
        arm = data["arm"]
        ax_path.plot(arm[:, 0], arm[:, 1], "-o", color="0.5", lw=2, ms=3, label="arm at start")
    ax_path.plot(reach.hand[:, 0], reach.hand[:, 1], color="C0", lw=1.8, label="hand path")
    ax_path.plot([reach.hand[0, 0], reach.hand[-1, 0]], [reach.hand[0, 1], reach.hand[-1, 1]], ":", color="0.4",
                 lw=1, label="straight line")
    ax_path.plot(*reach.start, "ko", ms=5)
    xs = [reach.hand[:, 0].min(), reach.target[0] - data["touch_size"], 0.0]
    ys = [reach.hand[:, 1].min(), reach.target[1] - data["touch_size"], 0.0]
    lo = min(xs + ys) - 0.03
    hi = max(reach.hand[:, 0].max(), reach.hand[:, 1].max(), 0.3) + 0.03
    if "arm" in data:
        lo = min(lo, data["arm"][:, 0].min() - 0.02)
    _space_axes(ax_path, lo, hi)
    ax_path.legend(fontsize=8, loc="upper left")
    ax_speed.plot(reach.t, reach.speed, color="C0", lw=1.8)
    if smooth is not None:
        ax_speed.plot(reach.t, smooth, color="C1", lw=1.2, label="smoothed (peak counting)")
    if peaks is not None and len(peaks):
        ax_speed.plot(reach.t[peaks], smooth[peaks], "v", color="C3", ms=8, label=f"{len(peaks)} speed peaks")
    if smooth is not None or peaks is not None:
        ax_speed.legend(fontsize=8)
    ax_speed.axhline(data["speed_limit"], color="k", ls="--", lw=1.0)
    ax_speed.set_xlabel("time [s]")
    ax_speed.set_ylabel("hand speed [m/s]")
    ax_speed.set_ylim(bottom=0)
    m = data["metrics"]
    ax_speed.set_title(f"path ratio {m['path_length_ratio']:.3f}, deviation {m['deviation_ratio']:.3f}, "
                       f"{m['n_peaks']} peak(s)", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def draw_fig7(data):
    reach = data["reach"]
    status = "" if data["reached"] else f" — NOT reached ({reach.outcome}) from any of {data['tried']} candidates"
    return _path_and_speed(data, f"Fig. 7: start ({reach.start[0]:.2f}, {reach.start[1]:.2f}) outside the visual "
                                 f"field, target ({reach.target[0]:.2f}, {reach.target[1]:.2f}){status}")


def draw_fig8(data):
    if not data["found"]:
        fig, ax = plt.subplots(figsize=(7, 2.5))
        ax.axis("off")
        ax.text(0.5, 0.5, f"Fig. 8: none found among {data['n_pairs']} pairs\n(no reached pair with two or "
                          f"more speed peaks; random pairs, seed {data['seed']})", ha="center", va="center",
                fontsize=12)
        return fig
    reach = data["reach"]
    return _path_and_speed(data, f"Fig. 8: a reach that is not straight, with several speed peaks: start "
                                 f"({reach.start[0]:.2f}, {reach.start[1]:.2f}), target ({reach.target[0]:.2f}, "
                                 f"{reach.target[1]:.2f}); the worst of {data['n_pairs']} random pairs",
                           peaks=data["peaks"], smooth=data["smooth_speed"])


def draw_learning(data):
    trials = data["trial_end"]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7), sharex=True)
    (a, b, c), (d, e, f) = axes
    for key, color in (("success", "C2"), ("penalty", "C3"), ("timeout", "C7")):
        a.plot(trials, data[key], color=color, label=key)
    a.set_ylabel("fraction of trials")
    a.set_ylim(-0.02, 1.02)
    a.legend(fontsize=8)
    b.plot(trials, data["mean_steps"], label="all trials")
    b.plot(trials, data["mean_steps_success"], label="successful trials")
    b.set_ylabel("mean steps per trial")
    b.legend(fontsize=8)
    c.plot(trials, data["n_max"], color="C4")
    c.set_ylabel("N_max [steps]")
    d.plot(trials, data["amplitude"], color="C1")
    d.set_ylabel("exploration amplitude A")
    e.plot(trials, data["start_radius"], color="C5")
    e.set_ylabel("start range half-width [m]")
    f.axis("off")
    for ax in (d, e):
        ax.set_xlabel("trials")
    c.xaxis.set_tick_params(labelbottom=True)
    c.set_xlabel("trials")
    fig.suptitle("Learning curves (one point per block of trials, learning.csv)")
    fig.tight_layout()
    return fig


def save_animation(data, path: Path, fps=15) -> Path:
    """Arm and sensor image side by side, one frame per entry of data['frames'], as a GIF.

    Frames are drawn on the Agg canvas and encoded by Pillow with one shared
    palette: each frame is drawn once (matplotlib's animation writers draw it
    twice), which halves the time.
    """
    from PIL import Image

    frames = data["frames"]
    fig, (ax_arm, ax_eye) = plt.subplots(1, 2, figsize=(7.5, 3.6), dpi=60,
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

    pictures = []
    for k, frame in enumerate(frames):
        arm = frame["arm"]
        arm_line.set_data(arm[:, 0], arm[:, 1])
        same = [f["hand"] for f in frames[:k + 1] if f["reach"] == frame["reach"]]
        trail.set_data([h[0] for h in same], [h[1] for h in same])
        hand_box.set_xy((frame["hand"][0] - half, frame["hand"][1] - half))
        target_box.set_xy((frame["target"][0] - half, frame["target"][1] - half))
        image.set_data(frame["visual"].T)   # visual is [ix, iy]; imshow wants rows = y
        title.set_text(f"reach {frame['reach'] + 1}, t = {frame['t']:.2f} s")
        fig.canvas.draw()
        rgb = Image.frombuffer("RGBA", fig.canvas.get_width_height(), fig.canvas.buffer_rgba()).convert("RGB")
        pictures.append(rgb)
    plt.close(fig)
    palette = pictures[0].quantize(colors=64)
    pictures = [p.quantize(palette=palette) for p in pictures]
    buffer = io.BytesIO()
    pictures[0].save(buffer, format="GIF", save_all=True, append_images=pictures[1:],
                     duration=int(1000 / fps), loop=0)
    atomic_write_bytes(path, buffer.getvalue())
    return Path(path)
