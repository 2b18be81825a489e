"""The arm (handreach.model.arm) against facts derived here from first principles.

Geometry and Table 1 only: two uniform rods of mass 2 kg and length 0.3 m,
centre of mass at mid-length, base at (-0.12, 0), theta2 the clockwise
elbow flexion (link 2 points at angle theta1 - theta2), tau2 acting in +theta2.
The reference dynamics below are Lagrange's equations built from the centre-
of-mass Jacobians, with the derivatives of the mass matrix taken by complex
step, so nothing here reuses the code's equations of motion.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from handreach.model import arm

MASS, LENGTH = 2.0, 0.3
COM = LENGTH / 2
I_JOINT = MASS * LENGTH ** 2 / 3.0          # about the joint
I_COM = MASS * LENGTH ** 2 / 12.0           # about the centre of mass
BASE = np.array([-0.12, 0.0])
B1, B2 = 0.4, 0.2


def com_jacobians(q):
    """Linear-velocity Jacobians (2x2) of the two centres of mass and the
    angular-velocity rows of the two links."""
    t1, t12 = q[0], q[0] - q[1]
    j1 = np.array([[-COM * np.sin(t1), 0.0 * t1], [COM * np.cos(t1), 0.0 * t1]])
    j2 = np.array([[-LENGTH * np.sin(t1) - COM * np.sin(t12), COM * np.sin(t12)],
                   [LENGTH * np.cos(t1) + COM * np.cos(t12), -COM * np.cos(t12)]])
    return j1, j2, np.array([1.0, 0.0]), np.array([1.0, -1.0])


def mass_matrix(q):
    """M(q) with T = 1/2 qd^T M qd, from sum of m |v_com|^2 + I_com w^2 (works on complex q)."""
    j1, j2, a1, a2 = com_jacobians(q)
    return (MASS * j1.T @ j1 + MASS * j2.T @ j2
            + I_COM * np.outer(a1, a1) + I_COM * np.outer(a2, a2))


def kinetic_energy(state):
    qd = np.asarray(state[2:4])
    return 0.5 * qd @ mass_matrix(state[:2]) @ qd


def lagrange_rhs(friction, tau):
    """d/dt (q, qd) from M qdd + Mdot qd - 1/2 d/dq (qd^T M qd) + B qd = tau."""
    b = np.array(friction)
    tau = np.asarray(tau, dtype=float)
    h = 1e-30

    def rhs(_t, s):
        q, qd = s[:2], s[2:]
        dm = [mass_matrix(q + 1j * h * e).imag / h for e in np.eye(2)]   # complex-step dM/dq_k
        m_dot = dm[0] * qd[0] + dm[1] * qd[1]
        grad_t = 0.5 * np.array([qd @ dm[0] @ qd, qd @ dm[1] @ qd])
        qdd = np.linalg.solve(mass_matrix(q), tau - m_dot @ qd + grad_t - b * qd)
        return np.concatenate([qd, qdd])
    return rhs


def integrate(state, torque, dt, n, params=None):
    s = np.asarray(state, dtype=float)
    for _ in range(n):
        s = arm.step(s, torque, dt, params)
    return s


FRICTIONLESS = arm.make_arm_params(friction1=0.0, friction2=0.0)

STATES = [
    (0.3, 2.5, 0.0, 0.0),
    (1.2, 0.7, 2.0, -1.5),
    (2.4, 1.9, -2.5, 3.0),
    (0.8, 0.05, 1.0, 2.5),
]


def test_parameters_are_table_1():
    p = arm.ARM_PARAMS
    from handreach.core import arm as core
    assert p.m1 == p.m2 == MASS
    assert p.l1 == p.l2 == LENGTH
    assert p.s1 == p.s2 == COM
    assert p.i1 == pytest.approx(0.06, abs=1e-15) and p.i2 == pytest.approx(0.06, abs=1e-15)
    assert (p.b1, p.b2) == (B1, B2)
    assert (p.tau_max1, p.tau_max2) == (8.0, 4.0)
    assert (p.base_x, p.base_y) == (-0.12, 0.0)


@pytest.mark.parametrize("state", STATES[1:])
def test_energy_is_conserved_without_friction_and_torque(state):
    e0 = kinetic_energy(state)
    s = integrate(state, (0.0, 0.0), 1e-3, 2000, FRICTIONLESS)
    assert abs(kinetic_energy(s) - e0) / e0 < 1e-8


@pytest.mark.parametrize("state", STATES[1:])
def test_power_balance_with_friction_and_torque(state):
    """dT/dt = tau . qd - B1 dth1^2 - B2 dth2^2: fixes the sign of tau2 and of friction."""
    tau = np.array([3.0, -1.5])
    dt = 1e-5
    rate = (kinetic_energy(arm.step(state, tau, dt)) - kinetic_energy(arm.step(state, tau, -dt))) / (2 * dt)
    w = np.array(state[2:])
    assert rate == pytest.approx(tau @ w - B1 * w[0] ** 2 - B2 * w[1] ** 2, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("th2", np.linspace(0.0, math.pi, 7))
def test_zero_torque_at_rest_stays_at_rest(th2):
    state = np.array([1.0, th2, 0.0, 0.0])
    np.testing.assert_array_equal(arm.step(state, (0.0, 0.0), 0.02), state)
    from handreach.core import arm as core
    assert core.accelerations(th2, 0.0, 0.0, 0.0, 0.0, arm.ARM_PARAMS) == (0.0, 0.0)


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("params", ["table1", "frictionless"])
def test_agrees_with_solve_ivp(state, params):
    p = arm.ARM_PARAMS if params == "table1" else FRICTIONLESS
    friction = (B1, B2) if params == "table1" else (0.0, 0.0)
    tau = (2.0, -1.0)
    ref = solve_ivp(lagrange_rhs(friction, tau), (0.0, 0.4), np.array(state, float),
                    method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(integrate(state, tau, 1e-3, 400, p), ref, rtol=0, atol=1e-9)


def test_rk4_is_fourth_order():
    """Halving dt cuts the error after a fixed time about 16-fold."""
    state, tau = STATES[2], (4.0, 2.0)
    ref = solve_ivp(lagrange_rhs((B1, B2), tau), (0.0, 0.4), np.array(state, float),
                    method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
    e1 = np.abs(integrate(state, tau, 0.02, 20) - ref).max()
    e2 = np.abs(integrate(state, tau, 0.01, 40) - ref).max()
    assert 12.0 < e1 / e2 < 20.0


def test_straight_arm_accelerations_by_hand():
    """theta2 = 0 at rest: the arm is one rod of 4 kg and 0.6 m, I = 4 * 0.6^2 / 3 = 0.48 about the shoulder.

    Link 2 about the elbow (elbow momentarily still, link 1 accelerating at a1,
    link 2 turning at a1 - a2 counter-clockwise): the motor's counter-clockwise
    torque -tau2 equals I_com (a1 - a2) + M s (l1 a1 + s (a1 - a2))
    = 0.06 (a1 - a2) + 0.09 a1 = 0.15 a1 - 0.06 a2.
    Elbow held rigid (a2 = 0): a1 = tau1 / 0.48 and tau2 = -0.15 a1.
    Elbow free (tau2 = 0): a2 = 2.5 a1, and the shoulder equation
    0.48 a1 - 0.15 a2 = tau1 gives a1 = tau1 / (0.48 - 0.375).
    """
    from handreach.core import arm as core
    tau1 = 1.2
    a = tau1 / 0.48
    a1, a2 = core.accelerations(0.0, 0.0, 0.0, tau1, -0.15 * a, arm.ARM_PARAMS)
    assert a1 == pytest.approx(a, rel=1e-12)
    assert a2 == pytest.approx(0.0, abs=1e-12)
    a1, a2 = core.accelerations(0.0, 0.0, 0.0, tau1, 0.0, arm.ARM_PARAMS)
    assert a1 == pytest.approx(tau1 / 0.105, rel=1e-12)
    assert a2 == pytest.approx(2.5 * tau1 / 0.105, rel=1e-12)


def test_torque_signs():
    state = np.array([1.0, 1.5, 0.0, 0.0])
    s = arm.step(state, (0.0, 1.0), 0.02)
    assert s[1] > state[1] and s[3] > 0.0
    s = arm.step(state, (1.0, 0.0), 0.02)
    assert s[0] > state[0] and s[2] > 0.0
    # A positive shoulder torque with the elbow free swings link 2 back: theta2 grows.
    assert s[1] > state[1]


def test_no_clipping_and_no_limits():
    state = np.array([3.1, 3.1, 4.0, 4.0])
    s = arm.step(state, (0.0, 0.0), 0.1)
    assert s[0] > math.pi and s[1] > math.pi
    assert np.abs(s[2:]).max() > math.pi


def test_forward_kinematics_by_hand():
    assert arm.hand_position((0.0, 0.0, 0, 0)) == pytest.approx((0.48, 0.0), abs=1e-15)
    assert arm.hand_position((math.pi / 2, math.pi / 2, 0, 0)) == pytest.approx((0.18, 0.3), abs=1e-15)
    # Elbow bent by 60 degrees from a horizontal link 1: link 2 at -60 degrees.
    x, y = arm.hand_position((0.0, math.pi / 3, 0, 0))
    assert (x, y) == pytest.approx((-0.12 + 0.3 + 0.15, -0.3 * math.sqrt(3) / 2), abs=1e-15)


def test_hand_velocity_is_the_derivative_of_position():
    for state in STATES:
        h = 1e-6
        q, w = np.array(state[:2]), np.array(state[2:])
        numeric = (np.array(arm.hand_position(q + h * w)) - np.array(arm.hand_position(q - h * w))) / (2 * h)
        assert arm.hand_velocity(state) == pytest.approx(numeric, abs=1e-8)


def test_inverse_kinematics_round_trip_over_the_start_range():
    """Every reachable point of -0.09 <= x, y <= 0.39 maps to one (theta1, theta2), theta2 in [0, pi], and back."""
    n_checked = 0
    for x in np.linspace(-0.09, 0.39, 25):
        for y in np.linspace(-0.09, 0.39, 25):
            if (x + 0.12) ** 2 + y ** 2 > 0.6 ** 2:
                assert np.isnan(arm.joint_angles(x, y)).all()
                continue
            th1, th2 = arm.joint_angles(x, y)
            assert 0.0 <= th2 <= math.pi
            assert arm.hand_position((th1, th2, 0, 0)) == pytest.approx((x, y), abs=1e-12)
            n_checked += 1
    assert n_checked > 400


def test_angles_to_hand_to_angles():
    for th1 in np.linspace(0.05, math.pi - 0.05, 12):
        for th2 in np.linspace(0.05, math.pi - 0.05, 12):
            x, y = arm.hand_position((th1, th2, 0, 0))
            assert arm.joint_angles(x, y) == pytest.approx((th1, th2), abs=1e-9)

