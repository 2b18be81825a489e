"""The human-like rule measured on the movement (onset to offset at 5 % of the peak speed):
hand-computed windows, the minimum-jerk bell's closed forms on its window, the curves that must
pass and those that must fail, and the earlier t = 0 rule beside it."""
import math

import numpy as np
import pytest

from handreach.analysis import metrics
from handreach.errors import HandreachError

FRACTION = 0.05
# The bell 16 s^2 (1 - s)^2 crosses 5 %: s (1 - s) = sqrt(0.05) / 4, s0 = (1 - sqrt(1 - sqrt(0.05))) / 2.
S0 = (1 - math.sqrt(1 - math.sqrt(FRACTION))) / 2          # 0.059434
WIDTH = 1 - 2 * S0                                          # sqrt(1 - sqrt(0.05)) = 0.881132
S_ACCEL = (3 - math.sqrt(3)) / 6                            # where the bell's acceleration peaks


def _x(s):
    """The minimum-jerk position 10 s^3 - 15 s^4 + 6 s^5 (distance 1)."""
    return 10 * s**3 - 15 * s**4 + 6 * s**5


# The bell measured from its 5 % onset to its 5 % offset, in closed form: the peak at the middle;
# the acceleration peak (s_a - s0) / W; the mean speed (x(1 - s0) - x(s0)) / W against the peak 1.875.
BELL_ON_ITS_WINDOW = dict(
    movement_time_to_peak_ratio=0.5,
    movement_time_to_peak_accel_ratio=(S_ACCEL - S0) / WIDTH,                # 0.17238
    movement_peak_to_mean_speed_ratio=1.875 * WIDTH / (1 - 2 * _x(S0)),      # 1.65848
    movement_bell_rmse=0.0)


def _template(u):
    """The bell on its own window, written out here: u in [0, 1] from its onset to its offset."""
    s = S0 + np.clip(u, 0, 1) * WIDTH
    return 16 * (s * (1 - s)) ** 2


def _straight(t, speed):
    """A straight path along x whose speed is ``speed`` (trapezoid-integrated)."""
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    return np.column_stack([x, np.zeros_like(x)])


def _measure(t, speed):
    return metrics.movement_metrics(t, _straight(t, speed), speed)


def _failed(m, rule="movement"):
    return sorted(name for name, ok in metrics.human_like_criteria(m, rule).items() if not ok)


def test_the_window_of_a_hand_made_curve():
    # Level 0.05: the first sample at or above it is the third (0.1), crossed at
    # 0.1 + (0.05 - 0.02) / (0.1 - 0.02) * 0.1 = 0.1375 s; the last the fifth (0.5), crossed at
    # 0.4 + (0.5 - 0.05) / (0.5 - 0.04) * 0.1 s.
    t = np.arange(7) * 0.1
    speed = np.array([0.0, 0.02, 0.1, 1.0, 0.5, 0.04, 0.0])
    w = metrics.movement_window(t, speed)
    assert (w["first"], w["last"]) == (2, 4)
    assert w["onset"] == pytest.approx(0.1375, abs=1e-15)
    assert w["offset"] == pytest.approx(0.4 + 0.45 / 0.46 * 0.1, abs=1e-15)
    # A curve that starts or ends at or above the level: its first or last sample.
    w = metrics.movement_window(t, np.array([0.3, 1.0, 0.5, 0.2, 0.1, 0.07, 0.06]))
    assert (w["first"], w["last"], w["onset"], w["offset"]) == (0, 6, 0.0, pytest.approx(0.6))
    w = metrics.movement_window(t, np.zeros(7))
    assert (w["first"], w["last"]) == (-1, -1) and math.isnan(w["onset"]) and math.isnan(w["offset"])


def test_the_movement_measures_of_a_hand_made_curve():
    # t = 0..4 s, speed 0, 0.5, 1, 0.5, 0: onset 0.1 s, offset 3.9 s (crossings at 0.05), movement 3.8 s.
    # The peak (symmetric neighbours) stays at t = 2 s, speed 1: time to peak 1.9 / 3.8 = 0.5.
    # Acceleration (numpy.gradient) 0.5, 0.5, 0, -0.5, -0.5: inside the window it first peaks at t = 1 s.
    # Area from onset to offset: 2 trapezoids of 0.75 and two end pieces 0.5 (0.05 + 0.5) 0.9.
    # Bell rmse: the samples at u = 0.5 * 0.9 / 1.9, 0.5, 0.5 + 0.5 / 1.9 against the template.
    t = np.arange(5.0)
    speed = np.array([0.0, 0.5, 1.0, 0.5, 0.0])
    m = _measure(t, speed)
    area = 2 * 0.75 + 2 * 0.5 * 0.55 * 0.9
    u = np.array([0.45 / 1.9, 0.5, 0.5 + 0.5 / 1.9])
    rmse = math.sqrt(np.mean((speed[1:4] - _template(u)) ** 2))
    assert m["movement_onset_s"] == pytest.approx(0.1, abs=1e-15)
    assert m["movement_time_s"] == pytest.approx(3.8, abs=1e-14)
    assert m["movement_end_speed_ratio"] == 0.0
    assert m["movement_time_to_peak_ratio"] == pytest.approx(0.5, abs=1e-14)
    assert m["movement_time_to_peak_accel_ratio"] == pytest.approx(0.9 / 3.8, abs=1e-14)
    assert m["movement_peak_to_mean_speed_ratio"] == pytest.approx(3.8 / area, abs=1e-14)
    assert m["movement_bell_rmse"] == pytest.approx(rmse, abs=1e-14)


def test_a_peak_between_samples_is_refined_on_its_parabola():
    # Samples of 1 - 0.1 (t - 2.3)^2 at t = 1, 2, 3 (0.831, 0.991, 0.951): the vertex is at 2.3 s, speed 1.
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    speed = np.array([0.0, 0.831, 0.991, 0.951, 0.0])
    w = metrics.movement_window(t, speed)
    m = _measure(t, speed)
    assert m["movement_time_to_peak_ratio"] == pytest.approx((2.3 - w["onset"]) / (w["offset"] - w["onset"]),
                                                             abs=1e-12)
    assert m["peak_speed"] == 0.991   # the t = 0 metric keeps the raw sample
    # Peak / mean: the vertex's speed 1 over the mean from onset to offset.
    level = 0.05 * 0.991
    area = (0.5 * (0.831 + 0.991) + 0.5 * (0.991 + 0.951) + 0.5 * (level + 0.831) * (1 - w["onset"])
            + 0.5 * (0.951 + level) * (w["offset"] - 3))
    assert m["movement_peak_to_mean_speed_ratio"] == pytest.approx((w["offset"] - w["onset"]) / area, abs=1e-12)


def test_the_bell_on_its_window_matches_its_closed_forms():
    t = np.linspace(0.0, 1.0, 20001)
    m = _measure(t, 30 * t**2 * (1 - t) ** 2)
    for name, value in BELL_ON_ITS_WINDOW.items():
        assert m[name] == pytest.approx(value, abs=2e-4), name
    assert m["movement_onset_s"] == pytest.approx(S0, abs=1e-8)
    assert m["movement_time_s"] == pytest.approx(WIDTH, abs=1e-8)
    assert BELL_ON_ITS_WINDOW["movement_time_to_peak_accel_ratio"] == pytest.approx(0.1724, abs=1e-4)
    assert BELL_ON_ITS_WINDOW["movement_peak_to_mean_speed_ratio"] == pytest.approx(1.6585, abs=1e-4)
    assert metrics.BELL_WINDOW_START == pytest.approx(S0, abs=1e-15)
    # Each band of the rule holds the bell's value.
    for band, value in ((metrics.HUMAN_PEAK_TIME_RANGE, 0.5),
                        (metrics.HUMAN_ACCEL_TIME_RANGE, BELL_ON_ITS_WINDOW["movement_time_to_peak_accel_ratio"]),
                        (metrics.HUMAN_PEAK_TO_MEAN_RANGE, BELL_ON_ITS_WINDOW["movement_peak_to_mean_speed_ratio"])):
        assert band[0] < value < band[1]


def _bell(duration, dt, phase=0.0):
    """A minimum-jerk reach of ``duration`` s ended at rest, sampled every ``dt`` from phase * dt."""
    t = (np.arange(int(round(duration / dt)) + 1) + phase) * dt
    t = t[t <= duration + 1e-12]
    s = t / duration
    return t, 0.15 / duration * 30 * s**2 * (1 - s) ** 2


@pytest.mark.parametrize("duration", (0.3, 0.5, 0.8))
@pytest.mark.parametrize("dt", (0.01, 0.02))
@pytest.mark.parametrize("phase", (0.0, 0.5))
def test_the_minimum_jerk_bell_passes_both_rules(duration, dt, phase):
    # Sampled from t = 0, or from half a step later (the samples straddle its peak and its crossings).
    m = _measure(*_bell(duration, dt, phase))
    assert m["human_like"], (_failed(m), m)
    assert m["human_like_t0"], _failed(m, "t0")
    # With room: the worst of these, 0.3 s at 0.02 s, is within a fifth of the shape threshold.
    assert m["movement_bell_rmse"] < metrics.HUMAN_MAX_BELL_RMSE / 4


@pytest.mark.parametrize("a", (2.6, 2.8, 3.2, 3.4))
def test_a_skewed_bell_within_the_time_band_passes(a):
    # Human reaches peak a little early or late: the Beta(a, 6 - a) density, peaking at
    # (a - 1) / 4 (0.40 to 0.60 of its duration; 0.43 to 0.57 of its movement), passes, because the
    # shape criterion aligns the peaks and leaves the skew to the time-to-peak band.
    t = np.linspace(0.0, 1.0, 101)
    m = _measure(t, t ** (a - 1) * (1 - t) ** (5 - a))
    assert m["human_like"], _failed(m)
    assert 0.4 < m["movement_time_to_peak_ratio"] < 0.6


def _lagged_bang_bang(duration, tau, dt, rest_after=8.0):
    """Speed of a point mass under +1 for duration / 2, then -1 until ``duration``, then 0,
    through a first-order lag tau f' = u - f, in closed form, until rest_after * tau after the
    command ends: in each phase f = u + (f_0 - u) e^(-(t - t_0) / tau) and
    v = v_0 + u (t - t_0) + tau (f_0 - u) (1 - e^(-(t - t_0) / tau))."""
    t = np.arange(int(round((duration + rest_after * tau) / dt)) + 1) * dt
    v = np.empty_like(t)
    f0, v0 = 0.0, 0.0
    for start, end, u in ((0.0, duration / 2, 1.0), (duration / 2, duration, -1.0), (duration, math.inf, 0.0)):
        inside = (t >= start) & (t < end)
        decay = np.exp(-(t[inside] - start) / tau)
        v[inside] = v0 + u * (t[inside] - start) + tau * (f0 - u) * (1 - decay)
        if math.isfinite(end):
            decay_end = math.exp(-(end - start) / tau)
            v0 += u * (end - start) + tau * (f0 - u) * (1 - decay_end)
            f0 = u + (f0 - u) * decay_end
    return t, np.abs(v)


def test_the_lagged_bang_bang_closed_form_integrates_the_lag():
    h = 1e-5
    t, speed = _lagged_bang_bang(0.3, 0.02, h)
    u = np.where(t < 0.15, 1.0, np.where(t < 0.3, -1.0, 0.0))
    f = np.zeros_like(t)
    for k in range(t.size - 1):   # the lag, exact over each step of a piecewise-constant u
        f[k + 1] = u[k] + (f[k] - u[k]) * math.exp(-h / 0.02)
    v = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * h)])
    assert np.max(np.abs(v - speed)) < 1e-6


def _wobbling_tail(amplitude=0.08):
    """A 0.5 s bell, then three speed bumps of ``amplitude`` times its peak over 0.3 s (each below
    the 10 % prominence that makes a peak), at dt = 0.01."""
    t = np.arange(81) * 0.01
    s = np.clip(t / 0.5, 0, 1)
    speed = 16 * (s * (1 - s)) ** 2
    tail = t > 0.5
    speed[tail] += amplitude * np.sin(np.pi * (t[tail] - 0.5) / 0.1) ** 2
    return t, speed


def _must_fail():
    t = np.linspace(0.0, 1.0, 101)
    curves = {"triangle": (t, np.minimum(2 * t, 2 * (1 - t))),
              "half sine": (t, np.sin(np.pi * t)),
              "Gaussian": (t, np.exp(-0.5 * ((t - 0.5) / (1 / 6)) ** 2)),
              "wobbling tail": _wobbling_tail()}
    for duration in (0.3, 0.5, 0.8):
        for tau in (0.02, 0.04):
            curves[f"bang-bang {duration} s, {1000 * tau:.0f} ms lag"] = _lagged_bang_bang(duration, tau, 0.01)
    return curves


# What each must-fail curve fails (docs/metrics.md tabulates the numbers).
MUST_FAIL = {
    "triangle": ["bell rmse <= 0.05", "peak accel at 0.08-0.3", "peak/mean 1.5-1.86"],
    "half sine": ["bell rmse <= 0.05", "peak accel at 0.08-0.3"],
    "Gaussian": ["bell rmse <= 0.05", "peak/mean 1.5-1.86"],
    "wobbling tail": ["bell rmse <= 0.05", "peak speed at 0.4-0.6", "peak/mean 1.5-1.86"],
}


@pytest.mark.parametrize("name", sorted(_must_fail()))
def test_curves_that_are_not_bells_fail_the_rule(name):
    m = _measure(*_must_fail()[name])
    assert not m["human_like"]
    failed = _failed(m)
    if name in MUST_FAIL:
        assert failed == MUST_FAIL[name], failed
    else:   # a bang-bang through a lag: its acceleration peaks at the switch, and its shape is not a bell
        assert {"bell rmse <= 0.05", "peak accel at 0.08-0.3"} <= set(failed), failed
    assert m["n_peaks"] == 1   # one peak each: the old single-peak test would not see it


@pytest.mark.parametrize("duration", (0.3, 0.5, 0.8))
@pytest.mark.parametrize("tau", (0.02, 0.04))
def test_the_t0_rule_passes_a_lagged_bang_bang_ended_at_the_touch(duration, tau):
    # Measured from t = 0 to the paper's touch (the first sample after the peak below 0.17 m/s, here
    # 17 % of the peak), the lagged bang-bang passes every criterion of the t0 rule: the lag's rise
    # is read as a smooth start and the cut brings peak/mean into its band. The movement rule fails it.
    t, speed = _lagged_bang_bang(duration, tau, 0.01)
    k_peak = int(np.argmax(speed))
    end = k_peak + int(np.flatnonzero(speed[k_peak:] < 0.17 * speed.max())[0])
    m = _measure(t[:end + 1], speed[:end + 1])
    assert m["human_like_t0"] and _failed(m, "t0") == []
    assert not m["human_like"]


def test_the_t0_rule_fails_a_perfect_bell_measured_from_its_onset():
    # The t0 bands fit only the t = 0 convention: the bell from its 5 % onset to its 5 % offset
    # has peak/mean 1.658, below 1.7; the movement rule reads the same samples as the bell.
    t, speed = _bell(0.5, 0.001)
    w = metrics.movement_window(t, speed)
    keep = slice(w["first"], w["last"] + 1)
    m = _measure(t[keep], speed[keep])
    assert _failed(m, "t0") == ["peak/mean 1.7-2.1"]
    assert m["human_like"]


def test_the_rules_are_named_and_an_unknown_one_is_refused():
    m = _measure(*_bell(0.5, 0.01))
    assert list(metrics.human_like_criteria(m)) == list(metrics.human_like_criteria(m, "movement"))
    assert set(metrics.HUMAN_RULES) == {"movement", "t0"}
    with pytest.raises(HandreachError, match="'t=0'.*allowed movement, t0"):
        metrics.human_like_criteria(m, "t=0")


def test_the_rules_on_whole_columns_equal_the_rules_on_each_reach():
    curves = [_bell(0.5, 0.01), *_must_fail().values()]
    each = [_measure(t, v) for t, v in curves]
    columns = {name: np.array([m[name] for m in each]) for name in metrics.METRIC_NAMES}
    flags = metrics.classify(columns)
    for flag in ("human_like", "human_like_t0"):
        assert flags[flag].tolist() == [m[flag] for m in each]
    assert flags["human_like"].tolist() == [True] + [False] * (len(curves) - 1)


def test_summaries_of_every_version_get_both_fractions():
    # Written before the movement rule: 'human_like_fraction' was the t0 rule; the movement
    # rule cannot be had from rows without its columns.
    old = dict(n=4, success_rate=1.0, straight_fraction=1.0, bell_shaped_fraction=0.0, human_like_fraction=0.25)
    t0_rows = [dict(n_peaks="1", time_to_peak_ratio="0.5", time_to_peak_accel_ratio="0.2",
                    peak_to_mean_speed_ratio="1.8", path_length_ratio="1.0")] * 2
    upgraded = metrics.with_flag_fractions(old, t0_rows)
    assert upgraded["human_like_t0_fraction"] == 0.25 and upgraded["human_like_fraction"] is None
    assert old["human_like_fraction"] == 0.25   # the caller's dict is left alone
    # Written before either rule: the t0 rule from the rows (one of two passes), no movement rule.
    older = dict(n=4, success_rate=1.0, straight_fraction=1.0, bell_shaped_fraction=0.0)
    rows = [t0_rows[0], dict(t0_rows[0], time_to_peak_accel_ratio="0.0")]
    upgraded = metrics.with_flag_fractions(older, rows)
    assert upgraded["human_like_t0_fraction"] == 0.5 and upgraded["human_like_fraction"] is None
    assert metrics.with_flag_fractions(older)["human_like_t0_fraction"] is None   # no rows at hand
    # Written now: unchanged.
    new = dict(old, human_like_fraction=0.1, human_like_t0_fraction=0.3, ended_at_rest_fraction=0.5)
    assert metrics.with_flag_fractions(new, rows) == new
    # Written before 'ended_at_rest': computed from the rows' movement_end_speed_ratio (1 of 2 below 0.05).
    ended = [dict(movement_end_speed_ratio="0.01"), dict(movement_end_speed_ratio="0.3")]
    del new["ended_at_rest_fraction"]
    assert metrics.with_flag_fractions(new, ended)["ended_at_rest_fraction"] == 0.5
    with pytest.raises(HandreachError, match="'curved'.*allowed straight, bell_shaped, human_like, human_like_t0, ended_at_rest"):
        metrics.flag({}, "curved")


def test_the_experiment_engine_reads_an_evaluation_point_from_before_both_rules(tmp_path):
    # An evaluation point of an early run: no human-like fraction in its summary, and a per-reach
    # CSV without the movement columns. The t0 rule comes from the rows; the movement rule is empty.
    from handreach.experiment.engine import _with_late_flags
    rows_csv = tmp_path / "trials-100000.csv"
    rows_csv.write_text("index,outcome,n_peaks,time_to_peak_ratio,time_to_peak_accel_ratio,"
                        "peak_to_mean_speed_ratio,path_length_ratio\n"
                        "0,reached,1,0.5,0.2,1.8,1.0\n1,reached,1,0.5,0.0,1.8,1.0\n2,timeout,1,0.5,0.2,1.8,1.0\n")
    summary = dict(n=3, success_rate=2 / 3, straight_fraction=1.0, bell_shaped_fraction=0.0)
    out = _with_late_flags(summary, rows_csv)
    assert out["human_like_t0_fraction"] == 0.5 and out["human_like_fraction"] is None
