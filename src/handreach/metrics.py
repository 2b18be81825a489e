"""Movement metrics of one reach, shared by ``evaluate``, the figures and the report.

Definitions and thresholds: docs/metrics.md.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks

SMOOTHING_WINDOW_S = 0.05    # moving-average window applied to the speed before counting peaks
PEAK_PROMINENCE = 0.10       # a peak must stand this fraction of the curve's maximum above its surroundings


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
