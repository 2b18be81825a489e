"""Movement metrics of one reach, shared by ``evaluate``, the figures and the report.

Every function takes plain arrays (times [s], hand positions [m], tangential
speeds [m/s]) so that it measures a learned reach, a human-model trajectory or a
synthetic curve alike. ``movement_metrics`` returns all of them at once.
Definitions, formulas and thresholds: docs/metrics.md.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import find_peaks

SMOOTHING_WINDOW_S = 0.05    # moving-average window applied to the speed before counting peaks
PEAK_PROMINENCE = 0.10       # a peak must stand this fraction of the curve's maximum above its surroundings

BELL_FIT_RANGE = (0.5, 1.5)  # the fitted bell lasts between these multiples of the movement time
BELL_FIT_GRID = 41           # bell durations first tried, log-spaced over BELL_FIT_RANGE (steps of 2.8 %)

# Classification thresholds: a reach is "straight" when both straightness numbers
# are at or below theirs, "bell-shaped" when it has one speed peak and the
# minimum-jerk bell fits its speed curve this well.
STRAIGHT_MAX_RATIO = 1.05       # path length / chord
STRAIGHT_MAX_DEVIATION = 0.10   # max perpendicular deviation / chord
BELL_MAX_RMSE = 0.15            # residual of the fitted bell over the peak speed

METRIC_NAMES = ("time_s", "path_length_ratio", "deviation_ratio", "n_peaks", "peak_speed",
                "time_to_peak_ratio", "bell_rmse")


def path_length_ratio(hand: np.ndarray) -> float:
    """Length of the hand path over the straight distance from its start to its end (>= 1)."""
    steps = np.diff(hand, axis=0)
    length = float(np.sum(np.hypot(steps[:, 0], steps[:, 1])))
    chord = float(np.hypot(*(hand[-1] - hand[0])))
    return length / chord if chord > 0 else float("nan")


def smooth_speed(speed: np.ndarray, dt: float) -> np.ndarray:
    """Centred moving average over SMOOTHING_WINDOW_S (odd number of samples, edges shrink)."""
    width = max(1, int(round(SMOOTHING_WINDOW_S / dt)))
    if width % 2 == 0:
        width += 1
    if width == 1 or speed.size < width:
        return speed.astype(float).copy()
    kernel = np.ones(width)
    summed = np.convolve(speed, kernel, mode="same")
    counts = np.convolve(np.ones_like(speed, dtype=float), kernel, mode="same")
    return summed / counts


def speed_peaks(speed: np.ndarray, dt: float) -> np.ndarray:
    """Indices of the peaks of the smoothed speed curve.

    The curve is padded with a zero at both ends (the hand starts at rest and a
    curve that is still rising at the end has its maximum there); a peak must
    have a prominence of at least PEAK_PROMINENCE times the curve's maximum.
    """
    smooth = smooth_speed(np.asarray(speed, dtype=float), dt)
    top = float(np.max(smooth)) if smooth.size else 0.0
    if top <= 0.0:
        return np.zeros(0, dtype=int)
    padded = np.concatenate([[0.0], smooth, [0.0]])
    peaks, _ = find_peaks(padded, prominence=PEAK_PROMINENCE * top)
    return peaks - 1


def max_deviation(hand: np.ndarray) -> float:
    """Largest perpendicular distance [m] of the hand path from the straight line
    through its start and end."""
    hand = np.asarray(hand, dtype=float)
    chord = hand[-1] - hand[0]
    length = float(np.hypot(*chord))
    if length <= 0:
        return float("nan")
    rel = hand - hand[0]
    cross = rel[:, 0] * chord[1] - rel[:, 1] * chord[0]   # |cross| / length = distance to the line
    return float(np.max(np.abs(cross))) / length


def max_deviation_ratio(hand: np.ndarray) -> float:
    """``max_deviation`` over the length of the chord (0 for a straight path)."""
    hand = np.asarray(hand, dtype=float)
    length = float(np.hypot(*(hand[-1] - hand[0])))
    return max_deviation(hand) / length if length > 0 else float("nan")


def minimum_jerk_bell(s: np.ndarray) -> np.ndarray:
    """Speed of the minimum-jerk reach over its peak, at s = t / T (0 outside [0, 1]):
    16 s^2 (1 - s)^2, i.e. the velocity of ``human.minimum_jerk.profile`` over its
    peak factor 1.875 (tests/test_metrics.py checks that they agree)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return 16.0 * (s * (1.0 - s)) ** 2


def time_to_peak_ratio(t: np.ndarray, speed: np.ndarray) -> float:
    """Time of the (raw) speed maximum over the movement time t[-1] - t[0] (0.5 for the bell)."""
    t = np.asarray(t, dtype=float)
    duration = t[-1] - t[0]
    return float((t[int(np.argmax(speed))] - t[0]) / duration) if duration > 0 else float("nan")


def bell_fit(t: np.ndarray, speed: np.ndarray) -> dict:
    """Best fit of a minimum-jerk bell a * bell(t / T_fit) to the speed curve, starting at t[0].

    T_fit is free in BELL_FIT_RANGE times the movement time (so a reach that is cut
    off while still moving, as when it touches the target, fits its whole bell);
    for each T_fit the amplitude a is the least-squares one. Returns
    rmse (root-mean-square residual over the curve's maximum), duration (T_fit, s),
    amplitude (m/s) and duration_ratio (T_fit over the movement time).
    """
    t = np.asarray(t, dtype=float)
    speed = np.asarray(speed, dtype=float)
    duration = t[-1] - t[0] if t.size else 0.0
    top = float(np.max(speed)) if speed.size else 0.0
    if duration <= 0 or top <= 0:
        return dict(rmse=float("nan"), duration=float("nan"), amplitude=float("nan"), duration_ratio=float("nan"))
    rel = t - t[0]

    def residual(ratios):
        """Residual over the maximum and least-squares amplitude for each duration ratio."""
        bells = minimum_jerk_bell(rel[None, :] / (np.atleast_1d(ratios)[:, None] * duration))
        norms = np.einsum("ij,ij->i", bells, bells)
        amplitudes = np.where(norms > 0, bells @ speed / np.where(norms > 0, norms, 1.0), 0.0)
        errors = np.sqrt(np.mean((speed[None, :] - amplitudes[:, None] * bells) ** 2, axis=1)) / top
        return errors, amplitudes

    # A coarse grid (with 1.0 in it, so that an uncut bell fits exactly), then a
    # bounded search between the best point's neighbours.
    grid = np.union1d(np.geomspace(*BELL_FIT_RANGE, BELL_FIT_GRID), [1.0])
    errors = residual(grid)[0]
    i = int(np.argmin(errors))
    best = float(grid[i])
    low, high = grid[max(0, i - 1)], grid[min(grid.size - 1, i + 1)]
    refined = minimize_scalar(lambda r: residual(r)[0][0], bounds=(low, high), method="bounded",
                              options=dict(xatol=1e-7))
    if refined.fun < errors[i]:
        best = float(refined.x)
    rmse, amplitude = (float(v[0]) for v in residual(best))
    return dict(rmse=rmse, duration=float(best * duration), amplitude=amplitude, duration_ratio=best)


def bell_rmse(t: np.ndarray, speed: np.ndarray) -> float:
    """``bell_fit(t, speed)['rmse']``: 0 for a minimum-jerk reach, cut off or not."""
    return bell_fit(t, speed)["rmse"]


def movement_metrics(t: np.ndarray, hand: np.ndarray, speed: np.ndarray) -> dict:
    """Every metric of one movement sampled at uniform times ``t`` [s]: hand (n, 2) [m],
    tangential speed (n,) [m/s]. Keys: METRIC_NAMES, plus 'straight' and 'bell_shaped'."""
    t = np.asarray(t, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    peaks = speed_peaks(speed, dt) if dt > 0 else np.zeros(0, dtype=int)
    out = dict(
        time_s=float(t[-1] - t[0]),
        path_length_ratio=path_length_ratio(np.asarray(hand, dtype=float)),
        deviation_ratio=max_deviation_ratio(hand),
        n_peaks=int(peaks.size),
        peak_speed=float(np.max(speed)),
        time_to_peak_ratio=time_to_peak_ratio(t, speed),
        bell_rmse=bell_rmse(t, speed),
    )
    out["straight"] = bool(out["path_length_ratio"] <= STRAIGHT_MAX_RATIO
                           and out["deviation_ratio"] <= STRAIGHT_MAX_DEVIATION)
    out["bell_shaped"] = bool(out["n_peaks"] == 1 and out["bell_rmse"] <= BELL_MAX_RMSE)
    return out
