"""Movement metrics on synthetic curves whose answers are known in closed form."""
import math

import numpy as np
import pytest

from handreach import metrics
from handreach.evaluation import reach_row, summarize


def minimum_jerk(start, end, duration, n=101, t0=0.0):
    """Straight minimum-jerk reach written out here: t, hand (n, 2), speed (n,)."""
    t = np.linspace(0.0, duration, n)
    s = t / duration
    d = np.subtract(end, start)
    hand = np.asarray(start) + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, d)
    speed = np.hypot(*d) / duration * 30 * s**2 * (1 - s) ** 2
    return t + t0, hand, speed


def test_straight_minimum_jerk_reach():
    t, hand, speed = minimum_jerk((0.06, 0.06), (0.24, 0.24), 0.5)
    m = metrics.movement_metrics(t, hand, speed)
    distance = math.hypot(0.18, 0.18)
    assert m["path_length_ratio"] == pytest.approx(1.0, abs=1e-12)
    assert m["deviation_ratio"] == pytest.approx(0.0, abs=1e-12)
    assert m["n_peaks"] == 1
    assert m["time_s"] == pytest.approx(0.5)
    assert m["peak_speed"] == pytest.approx(1.875 * distance / 0.5, rel=1e-12)   # 101 samples: the middle is one
    assert m["time_to_peak_ratio"] == pytest.approx(0.5)
    assert m["bell_rmse"] == pytest.approx(0.0, abs=1e-12)
    assert m["straight"] and m["bell_shaped"]


def test_metrics_do_not_depend_on_the_clock_start():
    t, hand, speed = minimum_jerk((0.0, 0.0), (0.1, 0.0), 0.4, t0=3.0)
    m = metrics.movement_metrics(t, hand, speed)
    assert m["time_s"] == pytest.approx(0.4)
    assert m["time_to_peak_ratio"] == pytest.approx(0.5)
    assert m["bell_rmse"] == pytest.approx(0.0, abs=1e-12)


def test_a_reach_cut_off_while_moving_still_fits_its_bell():
    # The trial ends on touching the target, before the bell is over: the first 70 % of a bell.
    t, hand, speed = minimum_jerk((0.0, 0.0), (0.2, 0.0), 1.0)
    keep = t <= 0.7 + 1e-12
    fit = metrics.bell_fit(t[keep], speed[keep])
    assert fit["rmse"] == pytest.approx(0.0, abs=1e-6)
    assert fit["duration"] == pytest.approx(1.0, rel=1e-5)
    assert fit["duration_ratio"] == pytest.approx(1 / 0.7, rel=1e-5)
    assert metrics.time_to_peak_ratio(t[keep], speed[keep]) == pytest.approx(0.5 / 0.7)


def test_the_bell_is_the_minimum_jerk_velocity_over_its_peak():
    from handreach.human.minimum_jerk import PEAK_FACTOR, profile
    s = np.linspace(0, 1, 57)
    assert np.allclose(metrics.minimum_jerk_bell(s), profile(s)[1] / PEAK_FACTOR, atol=1e-14)
    assert metrics.minimum_jerk_bell(np.array([0.5]))[0] == pytest.approx(1.0)
    assert metrics.minimum_jerk_bell(np.array([-0.1, 1.2])).tolist() == [0.0, 0.0]


def test_two_bumps_have_two_peaks_and_no_bell():
    t = np.linspace(0.0, 1.0, 101)
    s1, s2 = np.clip(t / 0.5, 0, 1), np.clip((t - 0.5) / 0.5, 0, 1)
    speed = 16 * (s1 * (1 - s1)) ** 2 + 0.6 * 16 * (s2 * (1 - s2)) ** 2
    assert metrics.speed_peaks(speed, 0.01).tolist() == [25, 75]
    m = metrics.movement_metrics(t, np.column_stack([np.cumsum(speed) * 0.01, np.zeros_like(t)]), speed)
    assert m["n_peaks"] == 2
    assert m["time_to_peak_ratio"] == pytest.approx(0.25)
    assert m["bell_rmse"] > metrics.BELL_MAX_RMSE
    assert not m["bell_shaped"]


def test_a_small_ripple_is_not_a_peak():
    t = np.linspace(0.0, 1.0, 101)
    s = t
    speed = 16 * (s * (1 - s)) ** 2 + 0.02 * np.sin(2 * np.pi * 8 * t)   # 2 % of the peak, below the 10 % rule
    assert metrics.speed_peaks(speed, 0.01).size == 1


def test_constant_speed_is_far_from_the_bell():
    t = np.linspace(0.0, 1.0, 101)
    m = metrics.movement_metrics(t, np.column_stack([t, np.zeros_like(t)]), np.ones_like(t))
    assert m["bell_rmse"] > 0.4
    assert not m["bell_shaped"]
    assert m["path_length_ratio"] == pytest.approx(1.0)


def test_half_circle_detour():
    # From (0, 0) to (1, 0) over a half circle of radius 0.5: ratio pi/2, deviation 0.5 of the chord.
    a = np.linspace(math.pi, 0.0, 2001)
    hand = np.column_stack([0.5 + 0.5 * np.cos(a), 0.5 * np.sin(a)])
    assert metrics.path_length_ratio(hand) == pytest.approx(math.pi / 2, rel=1e-6)
    assert metrics.max_deviation_ratio(hand) == pytest.approx(0.5, rel=1e-9)
    t = np.linspace(0, 1, a.size)
    assert not metrics.movement_metrics(t, hand, np.ones_like(t))["straight"]


def test_deviation_is_perpendicular_not_along_the_line():
    # Overshooting along the line and coming back is no perpendicular deviation.
    hand = np.array([[0.0, 0.0], [1.2, 0.0], [1.0, 0.0]])
    assert metrics.max_deviation_ratio(hand) == 0.0
    assert metrics.path_length_ratio(hand) == pytest.approx(1.4)
    # A point 0.1 off a chord of length 2, wherever along it.
    hand = np.array([[0.0, 0.0], [1.7, 0.1], [2.0, 0.0]])
    assert metrics.max_deviation_ratio(hand) == pytest.approx(0.05)


def test_degenerate_curves_give_nan_not_errors():
    hand = np.zeros((5, 2))
    t = np.linspace(0, 0.04, 5)
    m = metrics.movement_metrics(t, hand, np.zeros(5))
    assert math.isnan(m["path_length_ratio"]) and math.isnan(m["deviation_ratio"]) and math.isnan(m["bell_rmse"])
    assert m["n_peaks"] == 0
    assert not m["straight"] and not m["bell_shaped"]


class _Reach:
    """The fields of policy.Reach that reach_row reads."""

    def __init__(self, t, hand, speed, outcome="reached"):
        self.t, self.hand, self.speed, self.outcome = t, hand, speed, outcome
        self.start, self.target = tuple(hand[0]), tuple(hand[-1])
        self.dt = float(t[1] - t[0])

    @property
    def duration(self):
        return float(self.t[-1])


def test_evaluation_rows_and_summary_carry_every_metric():
    rows = []
    for i, duration in enumerate((0.2, 0.3, 0.4)):
        t, hand, speed = minimum_jerk((0.0, 0.0), (0.1, 0.1), duration, n=int(round(duration / 0.01)) + 1)
        rows.append(reach_row(i, _Reach(t, hand, speed)))
    t, hand, speed = minimum_jerk((0.0, 0.0), (0.1, 0.1), 0.5, n=51)
    rows.append(reach_row(3, _Reach(t, hand, np.ones_like(speed), outcome="timeout")))
    for key in ("index", "hand_x", "hand_y", "target_x", "target_y", "outcome", "time_s", "path_length_ratio",
                "n_peaks", "peak_speed", "deviation_ratio", "time_to_peak_ratio", "bell_rmse", "straight",
                "bell_shaped"):
        assert key in rows[0]
    s = summarize(rows, 0.01)
    assert s["success_rate"] == 0.75 and s["timeout_rate"] == 0.25
    # Movement metrics over the three reached ones only.
    assert s["time_s"]["mean"] == pytest.approx(0.3)
    assert s["time_s"]["median"] == pytest.approx(0.3)
    assert s["time_s"]["p90"] == pytest.approx(0.38)        # numpy's linear interpolation: 0.3 + 0.8 * 0.1
    assert s["mean_time_s"] == pytest.approx(0.3)
    assert s["bell_rmse"]["mean"] == pytest.approx(0.0, abs=1e-9)
    assert s["deviation_ratio"]["p90"] == pytest.approx(0.0, abs=1e-12)
    assert s["n_peaks"]["median"] == 1
    assert s["straight_fraction"] == 1.0 and s["bell_shaped_fraction"] == 1.0
    assert s["single_peak_fraction"] == 1.0
