"""Movement metrics of one reach, shared by ``evaluate``, the figures and the report.

Every function takes plain arrays (times [s], hand positions [m], tangential
speeds [m/s]) so that it measures a learned reach, a human-model trajectory or a
synthetic curve alike. ``movement_metrics`` returns all of them at once. The
computations are compiled (``handreach.core.metrics``); the thresholds and the
parameters live here. Definitions, formulas, sources and thresholds: docs/metrics.md.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import metrics as kernels
from ..errors import HandreachError

SMOOTHING_WINDOW_S = 0.05    # moving-average window applied to the speed before counting peaks
PEAK_PROMINENCE = 0.10       # a peak must stand this fraction of the curve's maximum above its surroundings

BELL_FIT_RANGE = (0.5, 1.5)  # the fitted bell lasts between these multiples of the movement time
BELL_FIT_GRID = 41           # bell durations first tried, log-spaced over BELL_FIT_RANGE (steps of 2.8 %)
BELL_FIT_XATOL = 1e-7        # tolerance of the bounded search on the duration ratio
# The grid, with 1.0 in it so that an uncut bell fits exactly.
BELL_GRID = np.union1d(np.geomspace(*BELL_FIT_RANGE, BELL_FIT_GRID), [1.0])

# SPARC, the reference parameters of Balasubramanian et al. (2015).
SPARC_PADLEVEL = 4           # zero padding to 2^(ceil(log2 n) + 4) points
SPARC_FC = 10.0              # Hz, the highest frequency considered
SPARC_AMPLITUDE_THRESHOLD = 0.05   # the spectrum is cut where it falls below 5 % of its maximum

# Classification thresholds: a reach is "straight" when both straightness numbers
# are at or below theirs; "bell-shaped" when it has one speed peak, the minimum-jerk
# bell fits its speed curve this well, and it speeds up smoothly: its acceleration
# peaks well after the start and well before the peak speed, as a bell's does whether
# the trial cut it off or not, and a bang-bang (triangular) or half-sine profile's,
# at full acceleration from the start, does not (docs/metrics.md derives the band).
STRAIGHT_MAX_RATIO = 1.05       # path length / chord
STRAIGHT_MAX_DEVIATION = 0.10   # max perpendicular deviation / chord
BELL_MAX_RMSE = 0.15            # residual of the fitted bell over the peak speed
BELL_ONSET_RANGE = (0.25, 0.75)  # time to peak acceleration / time to peak speed (bell 0.423, bang-bang 0)

# The movement of a reach, on which the human-like rule measures it: from its onset to its
# offset, where the speed first rises to and last falls below this fraction of its peak (or to
# its last sample where the trial ends faster than that), docs/metrics.md.
MOVEMENT_ONSET_FRACTION = 0.05
# Where the minimum-jerk bell 16 s^2 (1 - s)^2 crosses MOVEMENT_ONSET_FRACTION: its window is
# [BELL_WINDOW_START, 1 - BELL_WINDOW_START] of its duration (0.0594 for 5 %).
BELL_WINDOW_START = (1.0 - math.sqrt(1.0 - math.sqrt(MOVEMENT_ONSET_FRACTION))) / 2.0

# "Human-like" (the goal of docs/findings.md): straight, single-peaked, and its movement's timing
# and shape within bands around the minimum-jerk bell's values measured the same way, from a 5 %
# onset to a 5 % offset: time to peak speed 0.5, time to peak acceleration 0.172, peak/mean
# 1.658, bell rmse 0 (docs/metrics.md derives them and the margins of the bands).
HUMAN_PEAK_TIME_RANGE = (0.4, 0.6)       # movement time to peak speed / movement time
HUMAN_ACCEL_TIME_RANGE = (0.08, 0.30)    # movement time to peak acceleration / movement time
HUMAN_PEAK_TO_MEAN_RANGE = (1.50, 1.86)  # peak speed / mean speed over the movement
HUMAN_MAX_BELL_RMSE = 0.05               # movement_bell_rmse, at most
HUMAN_MAX_PATH_RATIO = 1.05              # path length / chord, at most

# The earlier rule, "t0": the same ideas measured from t = 0 to the end of the trial, around the
# uncut bell's values in that convention (0.5, 0.211, 1.875). A bang-bang command through a
# 20-40 ms actuator lag passes it; kept so that earlier tables can be read beside the new rule.
HUMAN_T0_PEAK_TIME_RANGE = (0.4, 0.6)     # time to peak speed / movement time
HUMAN_T0_MIN_ACCEL_TIME = 0.1             # time to peak acceleration / movement time, at least
HUMAN_T0_PEAK_TO_MEAN_RANGE = (1.7, 2.1)  # peak speed / mean speed

HUMAN_RULES = ("movement", "t0")   # the rules of ``human_like_criteria``; flags human_like, human_like_t0
# The metrics each rule reads (a per-reach CSV needs these columns).
HUMAN_RULE_COLUMNS = {
    "movement": ("n_peaks", "movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio",
                 "movement_peak_to_mean_speed_ratio", "movement_bell_rmse", "path_length_ratio"),
    "t0": ("n_peaks", "time_to_peak_ratio", "time_to_peak_accel_ratio", "peak_to_mean_speed_ratio",
           "path_length_ratio"),
}

METRIC_NAMES = kernels.MovementMetrics._fields   # every continuous metric, the per-reach CSV's order
# the classes of ``classify``; 'ended_at_rest': the hand slower than MOVEMENT_ONSET_FRACTION of its
# peak speed when the trial ended (the movement's own offset reached, not cut off in motion)
FLAG_NAMES = ("straight", "bell_shaped", "human_like", "human_like_t0", "ended_at_rest")


def _floats(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def smoothing_width(dt: float) -> int:
    """Samples in the SMOOTHING_WINDOW_S moving average at step ``dt``: round(0.05 / dt), made odd."""
    width = max(1, int(round(SMOOTHING_WINDOW_S / dt)))
    return width + 1 if width % 2 == 0 else width


def path_length_ratio(hand: np.ndarray) -> float:
    """Length of the hand path over the straight distance from its start to its end (>= 1)."""
    return float(kernels.path_length_ratio(_floats(hand)))


def smooth_speed(speed: np.ndarray, dt: float) -> np.ndarray:
    """Centred moving average over SMOOTHING_WINDOW_S (odd number of samples, edges shrink)."""
    return kernels.smooth(_floats(speed), smoothing_width(dt))


def speed_peaks(speed: np.ndarray, dt: float) -> np.ndarray:
    """Indices of the peaks of the smoothed speed curve.

    The curve is padded with a zero at both ends (the hand starts at rest and a
    curve that is still rising at the end has its maximum there); a peak must
    have a prominence of at least PEAK_PROMINENCE times the curve's maximum
    (the rule of scipy.signal.find_peaks).
    """
    return kernels.speed_peak_indices(_floats(speed), smoothing_width(dt), PEAK_PROMINENCE)


def max_deviation(hand: np.ndarray) -> float:
    """Largest perpendicular distance [m] of the hand path from the straight line
    through its start and end."""
    return float(kernels.max_deviation(_floats(hand)))


def max_deviation_ratio(hand: np.ndarray) -> float:
    """``max_deviation`` over the length of the chord (0 for a straight path)."""
    hand = _floats(hand)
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


def time_to_peak_accel_ratio(t: np.ndarray, speed: np.ndarray) -> float:
    """Time of the largest d speed / dt over the movement time ((3 - sqrt 3) / 6 for the bell)."""
    t = _floats(t)
    duration = t[-1] - t[0]
    return float(kernels.time_to_peak_accel(t, _floats(speed)) / duration) if duration > 0 else float("nan")


def speed_density_moments(t: np.ndarray, speed: np.ndarray) -> tuple[float, float, float]:
    """(peak / mean speed, skewness, kurtosis) of the speed curve as a density over time."""
    return tuple(float(v) for v in kernels.speed_density_moments(_floats(t), _floats(speed)))


def log_dimensionless_jerk(t: np.ndarray, speed: np.ndarray) -> float:
    """LDLJ of the speed curve (-ln 204.8 = -5.32 for the minimum-jerk bell)."""
    return float(kernels.log_dimensionless_jerk(_floats(t), _floats(speed)))


def sparc(speed: np.ndarray, dt: float) -> float:
    """Spectral arc length of a speed curve sampled every ``dt`` s, with the reference parameters."""
    return float(kernels.sparc(_floats(speed), float(dt), SPARC_PADLEVEL, SPARC_FC, SPARC_AMPLITUDE_THRESHOLD))


def bell_fit(t: np.ndarray, speed: np.ndarray) -> dict:
    """Best fit of a minimum-jerk bell a * bell(t / T_fit) to the speed curve, starting at t[0].

    T_fit is free in BELL_FIT_RANGE times the movement time (so a reach that is cut
    off while still moving, as when it touches the target, fits its whole bell);
    for each T_fit the amplitude a is the least-squares one. Returns
    rmse (root-mean-square residual over the curve's maximum), duration (T_fit, s),
    amplitude (m/s) and duration_ratio (T_fit over the movement time).
    """
    t = _floats(t)
    rmse, ratio, amplitude = kernels.bell_fit(t, _floats(speed), BELL_GRID, BELL_FIT_XATOL)
    duration = t[-1] - t[0] if t.size else float("nan")
    return dict(rmse=float(rmse), duration=float(ratio * duration), amplitude=float(amplitude),
                duration_ratio=float(ratio))


def bell_rmse(t: np.ndarray, speed: np.ndarray) -> float:
    """``bell_fit(t, speed)['rmse']``: 0 for a minimum-jerk reach, cut off or not."""
    return bell_fit(t, speed)["rmse"]


def movement_window(t: np.ndarray, speed: np.ndarray) -> dict:
    """The movement of a speed curve: first and last (sample indices at or above
    MOVEMENT_ONSET_FRACTION of the peak speed), onset and offset (times [s] of the crossings,
    interpolated between samples; t[0] / t[-1] where the curve starts / ends above the level).
    first = last = -1 and NaN times for a curve without speed."""
    first, last, onset, offset = kernels.movement_window(_floats(t), _floats(speed), MOVEMENT_ONSET_FRACTION)
    return dict(first=int(first), last=int(last), onset=float(onset), offset=float(offset))


def kernel_settings(dt: float) -> kernels.MetricSettings:
    """The settings ``core.metrics.movement_kernel`` takes after the target, for step ``dt``."""
    width = smoothing_width(dt) if dt > 0 else 1
    return kernels.MetricSettings(width, PEAK_PROMINENCE, BELL_GRID, BELL_FIT_XATOL, SPARC_PADLEVEL, SPARC_FC,
                                  SPARC_AMPLITUDE_THRESHOLD, MOVEMENT_ONSET_FRACTION, BELL_WINDOW_START)


# The metrics each flag of ``classify`` reads.
FLAG_COLUMNS = {
    "straight": ("path_length_ratio", "deviation_ratio"),
    "bell_shaped": ("n_peaks", "bell_rmse", "accel_to_speed_peak_time_ratio"),
    "human_like": HUMAN_RULE_COLUMNS["movement"],
    "human_like_t0": HUMAN_RULE_COLUMNS["t0"],
    "ended_at_rest": ("movement_end_speed_ratio",),
}


def flag(m: dict, name: str):
    """One of the FLAG_NAMES flags of the metrics ``m`` (it reads FLAG_COLUMNS[name] only)."""
    if name == "straight":
        return ((np.asarray(m["path_length_ratio"]) <= STRAIGHT_MAX_RATIO)
                & (np.asarray(m["deviation_ratio"]) <= STRAIGHT_MAX_DEVIATION))
    if name == "bell_shaped":
        onset = np.asarray(m["accel_to_speed_peak_time_ratio"])
        return ((np.asarray(m["n_peaks"]) == 1) & (np.asarray(m["bell_rmse"]) <= BELL_MAX_RMSE)
                & (BELL_ONSET_RANGE[0] <= onset) & (onset <= BELL_ONSET_RANGE[1]))
    if name in ("human_like", "human_like_t0"):
        rule = "movement" if name == "human_like" else "t0"
        return np.logical_and.reduce(list(human_like_criteria(m, rule).values()))
    if name == "ended_at_rest":
        return np.asarray(m["movement_end_speed_ratio"], dtype=float) < MOVEMENT_ONSET_FRACTION
    raise HandreachError(f"flag {name!r}: allowed {', '.join(FLAG_NAMES)}")


def classify(m: dict) -> dict:
    """The FLAG_NAMES flags ('straight', 'bell_shaped', 'human_like', 'human_like_t0', 'ended_at_rest') of
    METRIC_NAMES -> value (floats or arrays of them, elementwise); NaN is none of them."""
    return {name: flag(m, name) for name in FLAG_NAMES}


def with_flag_fractions(summary: dict, reached_rows=None) -> dict:
    """An evaluation summary with the fraction of every FLAG_NAMES flag, for summaries written
    by any version. One written before the movement rule (a 'human_like_fraction' but no
    'human_like_t0_fraction') measured 'human_like' by the t0 rule: that number becomes its
    'human_like_t0_fraction'. A fraction still missing is computed from ``reached_rows`` (the
    per-reach CSV's rows of the reached reaches, as csv.DictReader gives them) where they carry
    the flag's FLAG_COLUMNS, and is None otherwise (re-evaluate the run to get it)."""
    summary = dict(summary)
    if "human_like_fraction" in summary and "human_like_t0_fraction" not in summary:
        summary["human_like_t0_fraction"] = summary.pop("human_like_fraction")
    for name in FLAG_NAMES:
        key = f"{name}_fraction"
        if key in summary:
            continue
        columns = FLAG_COLUMNS[name]
        if not reached_rows or not all(c in reached_rows[0] for c in columns):
            summary[key] = None
        else:
            summary[key] = float(np.mean(flag(reach_values(reached_rows, columns), name)))
    return summary


def reach_values(rows, columns) -> dict:
    """{column: float array} of per-reach CSV rows (as csv.DictReader gives them); '' and 'nan'
    are NaN. The arrays ``flag`` and ``classify`` read."""
    return {c: np.array([float(r[c]) if r[c] not in ("", None) else math.nan for r in rows], dtype=np.float64)
            for c in columns}


def _within(x, band) -> np.ndarray:
    return (band[0] <= x) & (x <= band[1])


def human_like_criteria(m: dict, rule: str = "movement") -> dict:
    """Each criterion of a human-like rule on its own: name -> whether the metrics ``m`` (as
    for ``classify``; the rule reads HUMAN_RULE_COLUMNS[rule]) pass it; the flag is all of them.
    ``rule``: "movement" (the 'human_like' flag: measured from the movement's onset to its
    offset, with a shape criterion) or "t0" (the earlier 'human_like_t0': from t = 0 to the end
    of the trial)."""
    if rule not in HUMAN_RULES:
        raise HandreachError(f"human-like rule {rule!r}: allowed {', '.join(HUMAN_RULES)}")
    v = {name: np.asarray(m[name], dtype=float) for name in HUMAN_RULE_COLUMNS[rule]}
    single = {"single peak": v["n_peaks"] == 1}
    path = {f"path <= {HUMAN_MAX_PATH_RATIO}": v["path_length_ratio"] <= HUMAN_MAX_PATH_RATIO}
    if rule == "t0":
        (t_low, t_high), (r_low, r_high) = HUMAN_T0_PEAK_TIME_RANGE, HUMAN_T0_PEAK_TO_MEAN_RANGE
        return {**single,
                f"peak speed at {t_low}-{t_high}": _within(v["time_to_peak_ratio"], HUMAN_T0_PEAK_TIME_RANGE),
                f"peak accel >= {HUMAN_T0_MIN_ACCEL_TIME}": v["time_to_peak_accel_ratio"] >= HUMAN_T0_MIN_ACCEL_TIME,
                f"peak/mean {r_low}-{r_high}": _within(v["peak_to_mean_speed_ratio"], HUMAN_T0_PEAK_TO_MEAN_RANGE),
                **path}
    (t_low, t_high), (a_low, a_high), (r_low, r_high) = (HUMAN_PEAK_TIME_RANGE, HUMAN_ACCEL_TIME_RANGE,
                                                         HUMAN_PEAK_TO_MEAN_RANGE)
    return {**single,
            f"peak speed at {t_low}-{t_high}": _within(v["movement_time_to_peak_ratio"], HUMAN_PEAK_TIME_RANGE),
            f"peak accel at {a_low}-{a_high}": _within(v["movement_time_to_peak_accel_ratio"], HUMAN_ACCEL_TIME_RANGE),
            f"peak/mean {r_low}-{r_high}": _within(v["movement_peak_to_mean_speed_ratio"], HUMAN_PEAK_TO_MEAN_RANGE),
            f"bell rmse <= {HUMAN_MAX_BELL_RMSE}": v["movement_bell_rmse"] <= HUMAN_MAX_BELL_RMSE,
            **path}


def metrics_dict(values) -> dict:
    """METRIC_NAMES -> value for one row of ``movement_kernel``'s numbers (n_peaks an int),
    with the FLAG_NAMES flags."""
    out = {name: float(v) for name, v in zip(METRIC_NAMES, values)}
    out["n_peaks"] = int(out["n_peaks"])
    out.update((key, bool(flag)) for key, flag in classify(out).items())
    return out


def movement_metrics(t: np.ndarray, hand: np.ndarray, speed: np.ndarray, target=None) -> dict:
    """Every metric of one movement sampled at uniform times ``t`` [s]: hand (n, 2) [m],
    tangential speed (n,) [m/s], and the target (x, y) [m] if there is one (without it,
    initial_direction_error_deg and endpoint_error_m are NaN).
    Keys: METRIC_NAMES, plus FLAG_NAMES."""
    t = _floats(t)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    tx, ty = (float("nan"), float("nan")) if target is None else (float(target[0]), float(target[1]))
    values = kernels.movement_kernel(t, _floats(hand), _floats(speed), tx, ty, kernel_settings(dt))
    return metrics_dict(values)
