"""Minimum jerk (Flash & Hogan 1985): the closed form and the arm that follows it."""
import numpy as np
import pytest

from handreach.core.arm import ARM_PARAMS as P
from handreach.human import minimum_jerk
from handreach.analysis.metrics import max_deviation
from handreach.human.trajectory import simulate_torques
from handreach.analysis.metrics import path_length_ratio

START, END, T = (0.06, 0.06), (0.24, 0.24), 0.8
D = float(np.hypot(0.18, 0.18))


def test_closed_form_peaks_at_1875_d_over_t_at_half_time():
    t = np.linspace(0.0, T, 801)           # includes T/2 exactly
    _, vel, _ = minimum_jerk.hand_trajectory(START, END, T, t)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    i = int(np.argmax(speed))
    assert t[i] == pytest.approx(T / 2, abs=1e-12)
    assert speed[i] == pytest.approx(1.875 * D / T, rel=1e-12)
    # Symmetric bell: v(t) = v(T - t).
    assert np.allclose(speed, speed[::-1], atol=1e-12)


def test_closed_form_boundary_conditions_and_jerk_cost():
    t = np.linspace(0.0, 1.0, 20001)
    pos, vel, acc = minimum_jerk.hand_trajectory((0.0, 0.0), (1.0, 0.0), 1.0, t)
    assert np.allclose(pos[[0, -1]], [[0, 0], [1, 0]], atol=1e-15)
    assert np.allclose(vel[[0, -1]], 0.0, atol=1e-15) and np.allclose(acc[[0, -1]], 0.0, atol=1e-12)
    # The integral of squared jerk of the quintic is 720 D^2 / T^5 (here D = T = 1).
    jerk = np.gradient(acc[:, 0], t)
    assert np.trapezoid(jerk ** 2, t) == pytest.approx(720.0, rel=1e-4)
    # Any other profile with the same boundary conditions has more jerk: add c s^3 (1 - s)^3.
    for c in (-2.0, 0.5, 3.0):
        other = acc[:, 0] + c * np.gradient(np.gradient(t**3 * (1 - t) ** 3, t), t)
        assert np.trapezoid(np.gradient(other, t) ** 2, t) > 720.0


def test_arm_following_the_path_is_straight_and_peaks_at_half_time():
    reach = minimum_jerk.minimum_jerk_reach(START, END, T, P, samples=801)
    assert reach.ok
    # Through the core's inverse and forward kinematics and back: still the straight quintic.
    assert max_deviation(reach.hand) < 1e-12
    assert path_length_ratio(reach.hand) == pytest.approx(1.0, abs=1e-12)
    i = int(np.argmax(reach.speed))
    assert reach.t[i] == pytest.approx(T / 2, abs=1e-12)
    assert reach.speed[i] == pytest.approx(1.875 * D / T, rel=1e-9)
    assert reach.states[0, 2:] == pytest.approx([0, 0], abs=1e-15)


def test_inverse_dynamics_torques_drive_the_core_arm_along_the_path():
    """Simulated forward by the core's RK4 (torque at each step's midpoint), the
    inverse-dynamics torques reproduce the minimum-jerk path."""
    n = 4000
    reach = minimum_jerk.minimum_jerk_reach(START, END, T, P, samples=2 * n + 1)
    mid = reach.torques[1::2]                  # torque at the midpoint of each step of T / n
    states = simulate_torques(reach.states[0], np.ascontiguousarray(mid), T / n, P)
    assert np.max(np.abs(states - reach.states[::2])) < 1e-6


def test_unreachable_path_is_reported_not_computed():
    # (0.8, 0.5) is 1.05 m from the shoulder; the arm reaches 0.6 m.
    reach = minimum_jerk.minimum_jerk_reach((0.1, 0.1), (0.8, 0.5), 1.0, P)
    assert not reach.ok and reach.status.startswith("infeasible")
    assert reach.t.size == 0


def test_bad_duration_is_a_clear_error():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match="duration"):
        minimum_jerk.hand_trajectory(START, END, 0.0, [0.0])
