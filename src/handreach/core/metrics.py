"""Compiled movement metrics (numba): the one implementation behind ``handreach.analysis.metrics``.

``movement_kernel`` measures one sampled movement; ``reach_pairs`` reaches many
start/target pairs with the core's greedy rollout and measures each, so that
``handreach evaluate`` stays in compiled code from the arm to the numbers.
Definitions and formulas: docs/metrics.md; the Python wrappers in metrics.py
hold the thresholds. Compiled as the core is (``core.compile``: cached, no
fastmath, so that results are the same on every machine); every division that
could meet a zero is tested first, so a degenerate curve gives NaN by design.
"""
from __future__ import annotations

import math
from collections import namedtuple
from typing import NamedTuple

import numpy as np

from . import arm as arm_core
from .compile import compiled
from . import rollout as rollout_core
from . import task as task_core

# Every continuous metric of one movement, in the order of the per-reach CSV (all floats;
# n_peaks is a count held as a float so that the record is one homogeneous tuple).
MovementMetrics = namedtuple("MovementMetrics", (
    "time_s", "path_length_ratio", "deviation_ratio", "n_peaks", "peak_speed", "time_to_peak_ratio",
    "bell_rmse", "time_to_peak_accel_ratio", "peak_to_mean_speed_ratio", "accel_decel_time_ratio",
    "accel_to_speed_peak_time_ratio", "speed_skewness", "speed_kurtosis", "ldlj", "sparc",
    "initial_direction_error_deg", "endpoint_error_m",
    # The same movement from its onset to its offset (``movement_window``), for the human-like rule:
    "movement_onset_s", "movement_time_s", "movement_end_speed_ratio", "movement_time_to_peak_ratio",
    "movement_time_to_peak_accel_ratio", "movement_peak_to_mean_speed_ratio", "movement_bell_rmse"))
N_METRICS = len(MovementMetrics._fields)


class MetricSettings(NamedTuple):
    """The settings of the metrics at one step (``analysis.metrics.kernel_settings``; docs/metrics.md)."""
    width: int                   # samples of the moving average before peaks are counted
    prominence_fraction: float   # a speed peak's prominence, as a fraction of the curve's maximum
    grid: np.ndarray             # bell durations first tried, as multiples of the movement time
    xatol: float                 # tolerance of the bell fit's bounded search
    padlevel: int                # SPARC's zero padding
    fc: float                    # Hz, SPARC's highest frequency
    amplitude_threshold: float   # SPARC's spectrum cut
    onset_fraction: float        # the movement's onset and offset, as a fraction of peak speed
    bell_start: float            # where the fixed bell template's window starts

# A plateau of constant acceleration (bang-bang) peaks where it starts: values within this
# relative distance of the maximum count as the maximum, so that a rounding error inside
# the plateau does not pick a later sample.
PLATEAU_TOLERANCE = 1e-9

NAN = math.nan


@compiled
def smooth(speed, width):
    """Centred moving average over ``width`` (odd) samples; near the ends the window shrinks
    to the samples that exist. ``width`` 1, or a curve shorter than it, is returned as is."""
    n = speed.size
    out = speed.copy()
    if width == 1 or n < width:
        return out
    half = width // 2
    for k in range(n):
        lo = max(0, k - half)
        hi = min(n - 1, k + half)
        total = 0.0
        for j in range(lo, hi + 1):
            total += speed[j]
        out[k] = total / (hi - lo + 1)
    return out


@compiled
def peak_indices(x, min_prominence):
    """Indices of the local maxima of ``x`` whose prominence is at least ``min_prominence``:
    scipy.signal.find_peaks(x, prominence=min_prominence) (a plateau's peak is its middle
    sample, rounded down; the prominence's bases reach to the ends of the curve)."""
    n = x.size
    peaks = np.empty(n, np.int64)
    count = 0
    i = 1
    while i < n - 1:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < n - 1 and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                peak = (i + ahead - 1) // 2
                left_min = x[peak]
                j = peak
                while j >= 0 and x[j] <= x[peak]:
                    left_min = min(left_min, x[j])
                    j -= 1
                right_min = x[peak]
                j = peak
                while j <= n - 1 and x[j] <= x[peak]:
                    right_min = min(right_min, x[j])
                    j += 1
                if x[peak] - max(left_min, right_min) >= min_prominence:
                    peaks[count] = peak
                    count += 1
                i = ahead
        i += 1
    return peaks[:count]


@compiled
def speed_peak_indices(speed, width, prominence_fraction):
    """Peaks of the smoothed speed, padded with a zero at both ends (the hand starts at rest; a
    curve still rising at its end has its maximum there), prominence at least
    ``prominence_fraction`` of the smoothed maximum. Indices into ``speed``."""
    smoothed = smooth(speed, width)
    if smoothed.size == 0:
        return np.zeros(0, np.int64)
    top = np.max(smoothed)
    if not top > 0.0:
        return np.zeros(0, np.int64)
    padded = np.zeros(smoothed.size + 2)
    # element by element: a slice assignment compiles numba's shape-mismatch message (~3 s)
    for k in range(smoothed.size):
        padded[k + 1] = smoothed[k]
    return peak_indices(padded, prominence_fraction * top) - 1


@compiled
def _bell_residual(rel, speed, top, duration, ratio, bell):
    """(residual over ``top``, least-squares amplitude) of the bell lasting ``ratio * duration``;
    ``bell`` is scratch space for its samples."""
    scale = 1.0 / (ratio * duration)    # one division, then products: the loop runs ~60 times per fit
    bb = 0.0
    bv = 0.0
    for k in range(rel.size):
        s = min(max(rel[k] * scale, 0.0), 1.0)
        b = 16.0 * (s * (1.0 - s)) ** 2
        bell[k] = b
        bb += b * b
        bv += b * speed[k]
    amplitude = bv / bb if bb > 0.0 else 0.0
    squares = 0.0
    for k in range(rel.size):
        r = speed[k] - amplitude * bell[k]
        squares += r * r
    return math.sqrt(squares / rel.size) / top, amplitude


@compiled
def _bounded_minimum(rel, speed, top, duration, low, high, xatol, maxiter, bell):
    """(x, f(x)) minimising the bell residual over ratio in [low, high]: Brent's bounded
    method, step for step scipy.optimize.minimize_scalar(method='bounded')."""
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = low, high
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = 0.0
    e = 0.0
    x = xf
    fx = _bell_residual(rel, speed, top, duration, x, bell)[0]
    num = 1
    ffulc = fx
    fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    si = np.sign(xm - xf) + (1.0 if xm - xf == 0 else 0.0)
                    rat = tol1 * si
            else:
                golden = True
        if golden:
            if xf >= xm:
                e = a - xf
            else:
                e = b - xf
            rat = golden_mean * e
        si = np.sign(rat) + (1.0 if rat == 0 else 0.0)
        x = xf + si * max(abs(rat), tol1)
        fu = _bell_residual(rel, speed, top, duration, x, bell)[0]
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf, fx


@compiled
def bell_fit(t, speed, grid, xatol):
    """(rmse, duration ratio, amplitude [m/s]) of the minimum-jerk bell that fits best:
    the grid of duration ratios first, then Brent's bounded search between the best grid
    point's neighbours. NaNs when the movement has no duration or no speed."""
    n = t.size
    if n == 0:
        return NAN, NAN, NAN
    duration = t[n - 1] - t[0]
    top = np.max(speed)
    if not (duration > 0.0 and top > 0.0):
        return NAN, NAN, NAN
    rel = t - t[0]
    bell = np.empty(n)
    best_i = 0
    best_error = math.inf
    for i in range(grid.size):
        error = _bell_residual(rel, speed, top, duration, grid[i], bell)[0]
        if error < best_error:
            best_error = error
            best_i = i
    best = grid[best_i]
    low = grid[max(0, best_i - 1)]
    high = grid[min(grid.size - 1, best_i + 1)]
    x, fx = _bounded_minimum(rel, speed, top, duration, low, high, xatol, 500, bell)
    if fx < best_error:
        best = x
    rmse, amplitude = _bell_residual(rel, speed, top, duration, best, bell)
    return rmse, best, amplitude


@compiled
def _dft_magnitude(x, nfft, bins):
    """|X_k| for k = 0 .. bins - 1 of ``x`` zero-padded to ``nfft`` points, X_k = sum_j x_j e^(-2 pi i jk / nfft):
    numpy.fft.fft's values at those bins, by a direct sum (only the bins below the cut-off are
    needed). Each bin's phase advances by complex multiplication, all bins at once per sample."""
    step_re = np.empty(bins)
    step_im = np.empty(bins)
    for k in range(bins):
        step_re[k] = math.cos(-2.0 * math.pi * k / nfft)
        step_im[k] = math.sin(-2.0 * math.pi * k / nfft)
    w_re = np.ones(bins)
    w_im = np.zeros(bins)
    total_re = np.zeros(bins)
    total_im = np.zeros(bins)
    for j in range(x.size):
        xj = x[j]
        for k in range(bins):
            total_re[k] += xj * w_re[k]
            total_im[k] += xj * w_im[k]
            a = w_re[k] * step_re[k] - w_im[k] * step_im[k]
            w_im[k] = w_re[k] * step_im[k] + w_im[k] * step_re[k]
            w_re[k] = a
    out = np.empty(bins)
    for k in range(bins):
        out[k] = math.hypot(total_re[k], total_im[k])
    return out


@compiled
def sparc(speed, dt, padlevel, fc, amplitude_threshold):
    """Spectral arc length of the speed profile: the reference algorithm of Balasubramanian,
    Melendez-Calderon, Roby-Brami & Burdet (2015), step for step. The speed is not negative,
    so its magnitude spectrum peaks at 0 Hz (|V(f)| <= sum |v| = V(0)) and only the bins up
    to ``fc`` are computed. NaN for a zero curve."""
    n = speed.size
    if n == 0 or not dt > 0.0:
        return NAN
    power = 0
    while (1 << power) < n:
        power += 1
    nfft = 1 << (power + padlevel)
    df = (1.0 / dt) / nfft
    bins = 1               # the bins at or below the cut-off frequency fc (numpy.arange's k * df)
    while bins < nfft and bins * df <= fc:
        bins += 1
    magnitude = _dft_magnitude(speed, nfft, bins)
    top = magnitude[0]
    if not top > 0.0:
        return NAN
    first = -1
    last = -1
    for k in range(bins):
        if magnitude[k] / top >= amplitude_threshold:
            if first < 0:
                first = k
            last = k
    span = (last - first) * df
    arc = 0.0
    for k in range(first, last):
        arc += math.sqrt((df / span) ** 2 + (magnitude[k + 1] / top - magnitude[k] / top) ** 2)
    return -arc


@compiled
def path_length_ratio(hand):
    """Length of the hand path over the chord from its start to its end (NaN for no chord)."""
    n = hand.shape[0]
    length = 0.0
    for k in range(n - 1):
        length += math.hypot(hand[k + 1, 0] - hand[k, 0], hand[k + 1, 1] - hand[k, 1])
    chord = math.hypot(hand[n - 1, 0] - hand[0, 0], hand[n - 1, 1] - hand[0, 1])
    return length / chord if chord > 0.0 else NAN


@compiled
def max_deviation(hand):
    """Largest perpendicular distance [m] of the path from the line through its start and end."""
    n = hand.shape[0]
    cx = hand[n - 1, 0] - hand[0, 0]
    cy = hand[n - 1, 1] - hand[0, 1]
    chord = math.hypot(cx, cy)
    if not chord > 0.0:
        return NAN
    largest = 0.0
    for k in range(n):
        largest = max(largest, abs((hand[k, 0] - hand[0, 0]) * cy - (hand[k, 1] - hand[0, 1]) * cx))
    return largest / chord   # |cross| / chord is the distance to the line


@compiled
def acceleration(t, speed):
    """d speed / dt at every sample (numpy.gradient: central differences inside, one-sided at the
    ends); the caller has checked that there are two samples and a positive step."""
    n = t.size
    dt = t[1] - t[0]
    accel = np.empty(n)
    accel[0] = (speed[1] - speed[0]) / dt
    accel[n - 1] = (speed[n - 1] - speed[n - 2]) / dt
    for k in range(1, n - 1):
        accel[k] = (speed[k + 1] - speed[k - 1]) / (2.0 * dt)
    return accel


@compiled
def first_maximum(x, lo, hi):
    """Index of the first sample of x[lo:hi + 1] within PLATEAU_TOLERANCE of its maximum (a
    plateau counts from its start)."""
    top = x[lo]
    for k in range(lo, hi + 1):
        top = max(top, x[k])
    k = lo
    while x[k] < top - PLATEAU_TOLERANCE * abs(top):
        k += 1
    return k


@compiled
def time_to_peak_accel(t, speed):
    """Time [s] from t[0] of the largest tangential acceleration d speed / dt (``acceleration``);
    a plateau counts from its start."""
    n = t.size
    if n < 2 or not t[1] - t[0] > 0.0:
        return NAN
    return t[first_maximum(acceleration(t, speed), 0, n - 1)] - t[0]


@compiled
def movement_window(t, speed, fraction):
    """(first, last, onset, offset) of the movement: the first and the last sample at or above
    ``fraction`` of the largest speed, and the times [s] at which the speed crosses that level,
    linearly interpolated between the first sample and the one before it, and between the last
    and the one after it (so that the normalised times do not jump by a whole sample with the
    sampling phase); t[0] or t[-1] where the curve starts or ends at or above the level.
    (-1, -1, NaN, NaN) for a curve without speed."""
    n = t.size
    if n == 0:
        return -1, -1, NAN, NAN
    level = fraction * np.max(speed)
    if not level > 0.0:
        return -1, -1, NAN, NAN
    first = 0
    while speed[first] < level:
        first += 1
    last = n - 1
    while speed[last] < level:
        last -= 1
    onset = t[first]
    if first > 0:   # speed[first - 1] < level <= speed[first]
        onset = t[first - 1] + (level - speed[first - 1]) / (speed[first] - speed[first - 1]) * (t[first] - t[first - 1])
    offset = t[last]
    if last < n - 1:   # speed[last] >= level > speed[last + 1]
        offset = t[last] + (speed[last] - level) / (speed[last] - speed[last + 1]) * (t[last + 1] - t[last])
    return first, last, onset, offset


@compiled
def refined_peak(t, speed, k):
    """(time [s], speed) of the vertex of the parabola through samples k - 1, k, k + 1, with k the
    speed's maximum: the peak between the samples, so that a bell sampled off its centre is not
    read as skewed or lower. The sample itself at an end of the curve or where the three are not
    strictly concave."""
    if k == 0 or k == t.size - 1:
        return t[k], speed[k]
    curvature = speed[k - 1] - 2.0 * speed[k] + speed[k + 1]
    if not curvature < 0.0:
        return t[k], speed[k]
    shift = 0.5 * (speed[k - 1] - speed[k + 1]) / curvature   # in samples, within [-1/2, 1/2]
    return t[k] + shift * (t[k + 1] - t[k]), speed[k] - 0.25 * (speed[k - 1] - speed[k + 1]) * shift


@compiled
def windowed_bell(u, bell_start):
    """The minimum-jerk bell over its peak, 16 s^2 (1 - s)^2, on its own movement window:
    u in [0, 1] is the normalised time from its onset (s = bell_start) to its offset
    (s = 1 - bell_start)."""
    s = bell_start + min(max(u, 0.0), 1.0) * (1.0 - 2.0 * bell_start)
    return 16.0 * (s * (1.0 - s)) ** 2


@compiled
def movement_bell_rmse(t, speed, first, last, onset, offset, peak_time, peak_speed, bell_start):
    """Root-mean-square distance of the speed over its peak, v_k / peak_speed, from the bell
    measured the same way (``windowed_bell``), over the samples first..last, on a time normalised
    piecewise: onset -> 0, peak_time -> 1/2, offset -> 1. Aligning the peaks leaves the skew to the
    time-to-peak criterion and measures the shape of the rise and of the fall alone. NaN where
    the rise or the fall has no duration."""
    if not (peak_time > onset and offset > peak_time and peak_speed > 0.0):
        return NAN
    squares = 0.0
    for k in range(first, last + 1):
        if t[k] <= peak_time:
            u = 0.5 * (t[k] - onset) / (peak_time - onset)
        else:
            u = 0.5 + 0.5 * (t[k] - peak_time) / (offset - peak_time)
        r = speed[k] / peak_speed - windowed_bell(u, bell_start)
        squares += r * r
    return math.sqrt(squares / (last - first + 1))


@compiled
def movement_measures(t, speed, fraction, bell_start):
    """(onset [s from t[0]], movement time [s], end speed / peak speed, time to peak speed,
    time to peak acceleration, peak / mean speed, bell rmse) of the movement from its onset to its
    offset (``movement_window``): the times over the movement time offset - onset, the peak's time
    and speed refined (``refined_peak``), the acceleration the curve's (``acceleration``) at the
    window's samples, the mean speed the integral from onset to offset (trapezoids; the speed is
    ``fraction`` of the peak at a crossing) over the movement time. NaNs for no movement."""
    n = t.size
    if n < 2 or not t[1] - t[0] > 0.0:
        return NAN, NAN, NAN, NAN, NAN, NAN, NAN
    first, last, onset, offset = movement_window(t, speed, fraction)
    if first < 0:
        return NAN, NAN, NAN, NAN, NAN, NAN, NAN
    duration = offset - onset
    k_peak = int(np.argmax(speed))
    top = speed[k_peak]
    end_ratio = speed[n - 1] / top
    if not duration > 0.0:
        return onset - t[0], duration, end_ratio, NAN, NAN, NAN, NAN
    peak_time, peak_speed = refined_peak(t, speed, k_peak)
    level = fraction * top
    area = 0.0
    for k in range(first, last):
        area += 0.5 * (speed[k] + speed[k + 1]) * (t[k + 1] - t[k])
    if first > 0:
        area += 0.5 * (level + speed[first]) * (t[first] - onset)
    if last < n - 1:
        area += 0.5 * (speed[last] + level) * (offset - t[last])
    k_accel = first_maximum(acceleration(t, speed), first, last)
    return (onset - t[0], duration, end_ratio, (peak_time - onset) / duration, (t[k_accel] - onset) / duration,
            peak_speed / (area / duration),
            movement_bell_rmse(t, speed, first, last, onset, offset, peak_time, peak_speed, bell_start))


@compiled
def speed_density_moments(t, speed):
    """(peak over mean speed, skewness, kurtosis) of the speed curve taken as a density over
    normalised time s = (t - t0) / T: f(s) = v / integral v ds; skewness = m3 / m2^1.5 and
    kurtosis = m4 / m2^2 (Pearson's, 3 for a normal density) from the central moments m_k of s
    under f. Integrals by the trapezoid rule. NaNs for no duration or no speed."""
    n = t.size
    if n < 2:
        return NAN, NAN, NAN
    duration = t[n - 1] - t[0]
    peak = np.max(speed)
    if not (duration > 0.0 and peak > 0.0):
        return NAN, NAN, NAN
    mass = 0.0
    first = 0.0
    for k in range(n):
        w = 0.5 * (t[min(k + 1, n - 1)] - t[max(k - 1, 0)]) * speed[k]
        mass += w
        first += w * (t[k] - t[0]) / duration
    if not mass > 0.0:
        return NAN, NAN, NAN
    mean = first / mass
    m2 = 0.0
    m3 = 0.0
    m4 = 0.0
    for k in range(n):
        w = 0.5 * (t[min(k + 1, n - 1)] - t[max(k - 1, 0)]) * speed[k] / mass
        d = (t[k] - t[0]) / duration - mean
        m2 += w * d * d
        m3 += w * d * d * d
        m4 += w * d * d * d * d
    if not m2 > 0.0:   # all of the distance covered at one instant (a reach of one step): no spread
        return peak / (mass / duration), NAN, NAN
    return peak / (mass / duration), m3 / m2 ** 1.5, m4 / (m2 * m2)


@compiled
def log_dimensionless_jerk(t, speed):
    """-ln(T^3 / v_peak^2 * integral (d^2 v / dt^2)^2 dt), speed-based (Balasubramanian et al.
    2015's LDLJ of Hogan & Sternad 2009's dimensionless jerk); second differences, summed over
    the inner samples times dt. NaN when it is undefined (fewer than 3 samples, no jerk)."""
    n = t.size
    if n < 3 or not t[1] - t[0] > 0.0:
        return NAN
    dt = t[1] - t[0]
    duration = t[n - 1] - t[0]
    peak = np.max(speed)
    squares = 0.0
    for k in range(1, n - 1):
        jerk = (speed[k + 1] - 2.0 * speed[k] + speed[k - 1]) / (dt * dt)
        squares += jerk * jerk * dt
    if not (squares > 0.0 and peak > 0.0):
        return NAN
    return -math.log(duration ** 3 / (peak * peak) * squares)


@compiled
def direction_error_deg(hand, k, target_x, target_y):
    """Angle [deg] between the chord from the start to the target and the hand's displacement
    from the start to sample ``k`` (NaN if either is zero)."""
    ax = target_x - hand[0, 0]
    ay = target_y - hand[0, 1]
    bx = hand[k, 0] - hand[0, 0]
    by = hand[k, 1] - hand[0, 1]
    if not (math.hypot(ax, ay) > 0.0 and math.hypot(bx, by) > 0.0):
        return NAN
    return math.degrees(math.atan2(abs(ax * by - ay * bx), ax * bx + ay * by))


@compiled
def movement_kernel(t, hand, speed, target_x, target_y, ms):
    """Every metric of one movement sampled at uniform times ``t`` [s] (docs/metrics.md):
    hand (n, 2) [m], speed (n,) [m/s], target [m] (NaN: no target, its two metrics NaN);
    ``ms`` the ``MetricSettings`` of its step (``analysis.metrics.kernel_settings``)."""
    width, prominence_fraction, grid, xatol = ms.width, ms.prominence_fraction, ms.grid, ms.xatol
    padlevel, fc, amplitude_threshold = ms.padlevel, ms.fc, ms.amplitude_threshold
    onset_fraction, bell_start = ms.onset_fraction, ms.bell_start
    n = t.size
    duration = t[n - 1] - t[0]
    dt = t[1] - t[0] if n > 1 else 0.0
    path_ratio = path_length_ratio(hand)
    deviation = max_deviation(hand)
    if not math.isnan(deviation):
        deviation /= math.hypot(hand[n - 1, 0] - hand[0, 0], hand[n - 1, 1] - hand[0, 1])
    n_peaks = float(speed_peak_indices(speed, width, prominence_fraction).size) if dt > 0.0 else 0.0
    k_peak = int(np.argmax(speed))
    time_to_peak = NAN
    accel_decel = NAN
    time_to_accel = NAN
    onset = NAN
    if duration > 0.0:
        time_to_peak = (t[k_peak] - t[0]) / duration
        decel_time = t[n - 1] - t[k_peak]
        accel_decel = (t[k_peak] - t[0]) / decel_time if decel_time > 0.0 else math.inf
        time_to_accel = time_to_peak_accel(t, speed) / duration
        if time_to_peak > 0.0:
            onset = time_to_accel / time_to_peak
    peak_to_mean, skewness, kurtosis = speed_density_moments(t, speed)
    smoothness = sparc(speed, dt, padlevel, fc, amplitude_threshold) if dt > 0.0 else NAN
    endpoint_error = NAN
    direction_error = NAN
    if not (math.isnan(target_x) or math.isnan(target_y)):
        endpoint_error = math.hypot(hand[n - 1, 0] - target_x, hand[n - 1, 1] - target_y)
        direction_error = direction_error_deg(hand, k_peak, target_x, target_y)
    m = movement_measures(t, speed, onset_fraction, bell_start)
    return MovementMetrics(duration, path_ratio, deviation, n_peaks, speed[k_peak], time_to_peak,
                           bell_fit(t, speed, grid, xatol)[0], time_to_accel, peak_to_mean, accel_decel, onset,
                           skewness, kurtosis, log_dimensionless_jerk(t, speed), smoothness, direction_error,
                           endpoint_error, m[0], m[1], m[2], m[3], m[4], m[5], m[6])


@compiled
def reach_pairs(pairs, dt, max_steps, w_in, w_out, params, p, ms, metrics_out, outcomes_out, noise_rngs):
    """Reach every (hand_x, hand_y, target_x, target_y) row of ``pairs`` greedily
    (``core.rollout.rollout``, as ``Policy.reach``) and measure it: fills
    ``metrics_out`` (n, N_METRICS) and ``outcomes_out`` (n,) with the core's outcome codes.
    ``params``: what ``Policy.reach`` hands the rollout (``Config.rollout_params(dt)``);
    ``ms`` the ``MetricSettings`` of ``dt``; ``noise_rngs`` (n, 4) uint64: each pair's noise stream (``analysis.evaluation.noise_stream``), or (0, 4)
    for reaches without noise (an array either way: one compiled specialisation)."""
    states = np.zeros((max_steps + 1, 4))
    torques = np.zeros((max_steps, 2))
    values = np.zeros(max_steps)
    hand = np.zeros((max_steps + 1, 2))
    speed = np.zeros(max_steps + 1)
    t = np.zeros(max_steps + 1)
    no_noise = np.empty(0, np.uint64)
    for i in range(pairs.shape[0]):
        noise_rng = noise_rngs[i] if noise_rngs.shape[0] != 0 else no_noise
        outcome, n = rollout_core.rollout(pairs[i, 0], pairs[i, 1], pairs[i, 2], pairs[i, 3], dt, max_steps,
                                          w_in, w_out, params, p, states, torques, values, noise_rng)
        for k in range(n + 1):
            hand[k, 0], hand[k, 1] = arm_core.hand_position(states[k, 0], states[k, 1], p)
            vx, vy = arm_core.hand_velocity(states[k, 0], states[k, 1], states[k, 2], states[k, 3], p)
            speed[k] = math.hypot(vx, vy)
            t[k] = k * dt
        k = task_core.movement_samples(outcome, n, params.stopping.dwell_steps)
        m = movement_kernel(t[:k], hand[:k], speed[:k], pairs[i, 2], pairs[i, 3], ms)
        for j in range(N_METRICS):
            metrics_out[i, j] = m[j]
        outcomes_out[i] = outcome
