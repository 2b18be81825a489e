"""Movement metrics on synthetic curves whose answers are known in closed form."""
import math

import numpy as np
import pytest

from handreach.analysis import metrics
from handreach.analysis.evaluation import reach_row, summarize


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


def test_ended_at_rest_is_a_whole_bell_and_not_one_cut_off_while_moving():
    t, hand, speed = minimum_jerk((0.0, 0.0), (0.2, 0.0), 1.0)
    assert metrics.movement_metrics(t, hand, speed)["ended_at_rest"]        # its speed ends at 0
    # cut at 0.8 of the bell: the speed there is 30 * 0.8^2 * 0.2^2 / 1.875 = 0.41 of the peak
    keep = t <= 0.8 + 1e-12
    m = metrics.movement_metrics(t[keep], hand[keep], speed[keep])
    assert m["movement_end_speed_ratio"] == pytest.approx(30 * 0.8**2 * 0.2**2 / 1.875, rel=1e-9)
    assert not m["ended_at_rest"]
    # cut at 0.97, where the bell is at 30 * 0.97^2 * 0.03^2 / 1.875 = 1.35 % of its peak: at rest
    keep = t <= 0.97 + 1e-12
    assert metrics.movement_metrics(t[keep], hand[keep], speed[keep])["ended_at_rest"]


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


# ---- the standard movement metrics, on closed forms ------------------------------------------

def _straight(t, speed):
    """A straight path along x whose speed is ``speed`` (trapezoid-integrated)."""
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    return np.column_stack([x, np.zeros_like(x)])


def _profile(name, n=2001):
    t = np.linspace(0.0, 1.0, n)
    speed = {"bell": 30 * t**2 * (1 - t) ** 2,
             "triangle": np.minimum(2 * t, 2 * (1 - t)),
             "half_sine": 0.5 * math.pi * np.sin(math.pi * t)}[name]
    return t, speed


# (peak / mean, time to peak speed, time to peak acceleration, skewness, kurtosis), derived by hand:
# bell 30 s^2 (1-s)^2 is the Beta(3, 3) density (kurtosis 3 - 2/3); the triangle is the triangular
# density (kurtosis 3 - 0.6) at full acceleration from the start; the half sine (pi/2) sin(pi s) has
# variance 1/4 - 2/pi^2 and fourth moment (pi^4/16 - 3 pi^2 + 24) / pi^4, its acceleration peaks at 0.
CLOSED_FORMS = {
    "bell": (1.875, 0.5, (3 - math.sqrt(3)) / 6, 0.0, 7 / 3),
    "triangle": (2.0, 0.5, 0.0, 0.0, 2.4),
    "half_sine": (math.pi / 2, 0.5, 0.0, 0.0,
                  (math.pi**4 / 16 - 3 * math.pi**2 + 24) / (math.pi**2 / 4 - 2) ** 2),
}


@pytest.mark.parametrize("name", sorted(CLOSED_FORMS))
def test_speed_profile_shape_metrics_match_their_closed_forms(name):
    t, speed = _profile(name)
    m = metrics.movement_metrics(t, _straight(t, speed), speed, target=(1.0, 0.0))
    peak_to_mean, time_to_peak, time_to_accel, skewness, kurtosis = CLOSED_FORMS[name]
    assert m["peak_to_mean_speed_ratio"] == pytest.approx(peak_to_mean, rel=1e-5)
    assert m["time_to_peak_ratio"] == pytest.approx(time_to_peak, abs=1e-12)
    assert m["time_to_peak_accel_ratio"] == pytest.approx(time_to_accel, abs=0.5 / (t.size - 1))   # half a sample
    assert m["accel_decel_time_ratio"] == pytest.approx(1.0)
    assert m["speed_skewness"] == pytest.approx(skewness, abs=1e-9)
    assert m["speed_kurtosis"] == pytest.approx(kurtosis, rel=1e-5)
    assert m["n_peaks"] == 1


def test_log_dimensionless_jerk_of_the_bell():
    # v = 30 s^2 (1-s)^2: v'' = 30 (2 - 12 s + 12 s^2), whose square integrates to 720 over [0, 1];
    # T^3 / v_peak^2 * 720 = 720 / 1.875^2 = 204.8 for any distance and duration.
    for duration, distance in ((1.0, 1.0), (0.4, 0.15)):
        t = np.linspace(0.0, duration, 20001)
        speed = distance / duration * 30 * (t / duration) ** 2 * (1 - t / duration) ** 2
        assert metrics.log_dimensionless_jerk(t, speed) == pytest.approx(-math.log(204.8), abs=2e-3)


def _submovements(count, n=1001, spacing=0.35):
    """``count`` minimum-jerk bells of 1 s each, every ``spacing`` s (they overlap), sampled at 1 kHz."""
    duration = 1.0 + spacing * (count - 1)
    t = np.linspace(0.0, duration, int(round(duration * (n - 1))) + 1)
    speed = np.zeros_like(t)
    for i in range(count):
        s = np.clip(t - i * spacing, 0.0, 1.0)
        speed += 30 * s**2 * (1 - s) ** 2
    return t, speed


def test_sparc_and_ldlj_fall_with_each_added_submovement():
    sparcs, ldljs = [], []
    for count in (1, 2, 3):
        t, speed = _submovements(count)
        sparcs.append(metrics.sparc(speed, t[1] - t[0]))
        ldljs.append(metrics.log_dimensionless_jerk(t, speed))
    assert sparcs[0] > sparcs[1] > sparcs[2]
    assert ldljs[0] > ldljs[1] > ldljs[2]


def _reference_sparc(movement, fs, padlevel=4, fc=10.0, amp_th=0.05):
    """The reference algorithm of Balasubramanian et al. (2015) in numpy, written out here as the oracle."""
    nfft = int(2 ** (np.ceil(np.log2(len(movement))) + padlevel))
    f = np.arange(0, fs, fs / nfft)
    spectrum = np.abs(np.fft.fft(movement, nfft))
    spectrum = spectrum / spectrum.max()
    band = f <= fc
    f_sel, m_sel = f[band], spectrum[band]
    above = np.nonzero(m_sel >= amp_th)[0]
    f_sel, m_sel = f_sel[above[0]:above[-1] + 1], m_sel[above[0]:above[-1] + 1]
    return -np.sum(np.sqrt((np.diff(f_sel) / (f_sel[-1] - f_sel[0])) ** 2 + np.diff(m_sel) ** 2))


def test_sparc_is_the_reference_algorithm_and_near_its_value_for_one_bell():
    rng = np.random.default_rng(5)
    cases = [_submovements(1), _submovements(2), _submovements(3, n=101)]
    for _ in range(5):   # rough curves of many lengths, including powers of two
        n = int(rng.integers(8, 700))
        cases.append((np.arange(n) * 0.01, np.abs(rng.normal(size=n)).cumsum()[::-1] % 3))
    for t, speed in cases:
        dt = t[1] - t[0]
        assert metrics.sparc(speed, dt) == pytest.approx(_reference_sparc(speed, 1 / dt), abs=1e-9)
    # One minimum-jerk bell: about -1.40, whatever its duration and sampling (the amplitude
    # threshold, not fc, ends its spectrum).
    for duration, dt in ((1.0, 0.001), (0.4, 0.01), (0.25, 0.002)):
        t = np.arange(int(round(duration / dt)) + 1) * dt
        s = t / duration
        assert metrics.sparc(30 * s**2 * (1 - s) ** 2, dt) == pytest.approx(-1.40, abs=0.02)


def test_time_to_peak_acceleration_and_the_acceleration_deceleration_ratio_of_a_cut_bell():
    # The first 70 % of a bell: peak speed at 0.5 of 0.7 s, so acceleration 0.5 s / deceleration 0.2 s.
    t = np.linspace(0.0, 0.7, 701)
    speed = 30 * t**2 * (1 - t) ** 2
    m = metrics.movement_metrics(t, _straight(t, speed), speed)
    assert m["accel_decel_time_ratio"] == pytest.approx(2.5)
    assert m["time_to_peak_accel_ratio"] == pytest.approx((3 - math.sqrt(3)) / 6 / 0.7, abs=1e-3)
    assert m["accel_to_speed_peak_time_ratio"] == pytest.approx((3 - math.sqrt(3)) / 3, abs=2e-3)
    # Still a bell: peak / mean = 1.875 * 0.7 / x(0.7), x the minimum-jerk position 10s^3 - 15s^4 + 6s^5.
    x = 10 * 0.7**3 - 15 * 0.7**4 + 6 * 0.7**5
    assert m["peak_to_mean_speed_ratio"] == pytest.approx(1.875 * 0.7 / x, rel=1e-5)
    assert m["bell_shaped"]
    # A speed still rising at the end has no deceleration.
    rising = metrics.movement_metrics(t, _straight(t, t), t)
    assert rising["accel_decel_time_ratio"] == math.inf and not rising["bell_shaped"]


def test_the_bell_rule_tells_a_triangle_and_a_half_sine_from_the_bell():
    for name, bell in (("bell", True), ("triangle", False), ("half_sine", False)):
        t, speed = _profile(name, n=101)
        m = metrics.movement_metrics(t, _straight(t, speed), speed)
        assert m["n_peaks"] == 1 and m["bell_rmse"] < metrics.BELL_MAX_RMSE   # the old rule passed all three
        assert m["bell_shaped"] is bell, name


def test_the_human_like_rule_on_closed_forms_and_a_curved_bell():
    """The bell passes (0.5, 0.211, 1.875, straight); the triangle fails on time to peak
    acceleration (0), the half sine on it and on peak/mean (pi/2 < 1.7); a bell along a
    detour of path ratio pi/2 fails on straightness."""
    for name, human in (("bell", True), ("triangle", False), ("half_sine", False)):
        t, speed = _profile(name, n=201)
        assert metrics.movement_metrics(t, _straight(t, speed), speed)["human_like"] is human, name
    t, speed = _profile("bell", n=201)
    s = _straight(t, speed)[:, 0] / _straight(t, speed)[-1, 0]           # 0 -> 1 along the way
    half_circle = np.column_stack([0.5 - 0.5 * np.cos(math.pi * s), 0.5 * np.sin(math.pi * s)])
    assert metrics.movement_metrics(t, half_circle, speed)["human_like"] is False


def test_initial_direction_error_and_endpoint_error():
    # Start (0, 0), target (1, 0). At peak speed (the middle sample) the hand is at (0.3, 0.3): 45 degrees
    # off the chord; it ends at (0.9, 0.05), 0.05 * sqrt(5) from the target.
    t, speed = _profile("bell", n=101)
    hand = np.column_stack([np.interp(t, [0, 0.5, 1], [0.0, 0.3, 0.9]), np.interp(t, [0, 0.5, 1], [0.0, 0.3, 0.05])])
    m = metrics.movement_metrics(t, hand, speed, target=(1.0, 0.0))
    assert m["initial_direction_error_deg"] == pytest.approx(45.0)
    assert m["endpoint_error_m"] == pytest.approx(0.05 * math.sqrt(5))
    mirrored = metrics.movement_metrics(t, hand * [1, -1], speed, target=(1.0, 0.0))   # unsigned
    assert mirrored["initial_direction_error_deg"] == pytest.approx(45.0)
    no_target = metrics.movement_metrics(t, hand, speed)
    assert math.isnan(no_target["initial_direction_error_deg"]) and math.isnan(no_target["endpoint_error_m"])


# ---- the compiled peaks and bell fit against scipy, written out here as oracles -------------------

def _scipy_peaks(speed, dt):
    from scipy.signal import find_peaks
    width = metrics.smoothing_width(dt)
    if width == 1 or speed.size < width:
        smooth = speed.copy()
    else:
        smooth = np.convolve(speed, np.ones(width), "same") / np.convolve(np.ones_like(speed), np.ones(width), "same")
    if not smooth.max() > 0:
        return np.zeros(0, int)
    return find_peaks(np.concatenate([[0.0], smooth, [0.0]]), prominence=metrics.PEAK_PROMINENCE * smooth.max())[0] - 1


def _scipy_bell_rmse(t, speed):
    from scipy.optimize import minimize_scalar
    rel, duration, top = t - t[0], t[-1] - t[0], speed.max()

    def residual(ratio):
        bell = metrics.minimum_jerk_bell(rel / (ratio * duration))
        amplitude = bell @ speed / (bell @ bell)
        return np.sqrt(np.mean((speed - amplitude * bell) ** 2)) / top

    grid = metrics.BELL_GRID
    errors = [residual(r) for r in grid]
    i = int(np.argmin(errors))
    refined = minimize_scalar(residual, bounds=(grid[max(0, i - 1)], grid[min(grid.size - 1, i + 1)]),
                              method="bounded", options=dict(xatol=metrics.BELL_FIT_XATOL))
    return min(errors[i], refined.fun)


def test_compiled_peaks_and_bell_fit_equal_scipy():
    rng = np.random.default_rng(11)
    curves = [_profile(name, n=n) for name in CLOSED_FORMS for n in (31, 101)]
    for _ in range(30):
        n = int(rng.integers(5, 400))
        t = np.arange(n) * 0.01
        bumps = sum(rng.uniform(0.2, 1) * np.exp(-((t - rng.uniform(0, t[-1])) / rng.uniform(0.02, 0.3)) ** 2)
                    for _ in range(int(rng.integers(1, 4))))
        curves.append((t, bumps + 0.05 * rng.random(n) * (rng.random() < 0.5)))
    plateau = np.array([0, 1, 2, 2, 2, 1, 0, 0, 3, 3, 0.0])
    curves.append((np.arange(plateau.size) * 0.02, plateau))
    for t, speed in curves:
        dt = t[1] - t[0]
        assert metrics.speed_peaks(speed, dt).tolist() == _scipy_peaks(speed, dt).tolist()
        assert metrics.bell_rmse(t, speed) == pytest.approx(_scipy_bell_rmse(t, speed), abs=1e-9)


def test_a_reach_of_one_step_and_odd_sampling_give_nan_not_errors():
    # A trial that ends after one step (start already touching the target): speed 0 then v.
    t, speed = np.array([0.0, 0.01]), np.array([0.0, 0.148])
    hand = np.array([[0.21, 0.26], [0.2115, 0.2615]])
    m = metrics.movement_metrics(t, hand, speed, target=(0.205, 0.203))
    assert math.isnan(m["speed_skewness"]) and math.isnan(m["speed_kurtosis"]) and math.isnan(m["ldlj"])
    assert m["peak_to_mean_speed_ratio"] == pytest.approx(2.0)     # mean of a ramp from 0 is half its top
    assert m["accel_decel_time_ratio"] == math.inf and not m["bell_shaped"]
    assert math.isnan(metrics.sparc(speed, 0.0))
    # Repeated times (not a uniform clock): undefined derivatives are NaN.
    m = metrics.movement_metrics(np.array([0.0, 0.0, 1.0]), np.array([[0, 0], [0, 0], [1, 0.0]]), np.array([0, 1, 0.0]))
    assert math.isnan(m["time_to_peak_accel_ratio"]) and math.isnan(m["ldlj"])


def test_ldlj_is_the_reference_code_with_the_movement_time_t_n_minus_t_0():
    # The published code (Balasubramanian et al. 2015) takes the duration as n * dt; this one as
    # (n - 1) * dt, the time from the first sample to the last: a difference of 3 ln(n / (n - 1)).
    def reference_ldlj(movement, fs):
        dt = 1.0 / fs
        scale = (len(movement) * dt) ** 3 / np.max(np.abs(movement)) ** 2
        return -np.log(abs(-scale * np.sum((np.diff(movement, 2) / dt**2) ** 2) * dt))

    rng = np.random.default_rng(3)
    for n in (5, 31, 400):
        speed = np.abs(rng.normal(size=n))
        t = np.arange(n) * 0.01
        assert metrics.log_dimensionless_jerk(t, speed) == pytest.approx(
            reference_ldlj(speed, 100.0) + 3 * math.log(n / (n - 1)), abs=1e-9)
