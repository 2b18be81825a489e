"""Minimum-jerk hand trajectory (Flash & Hogan 1985) and the arm that follows it.

The hand moves from x0 to xf in time T along the straight line

    x(t) = x0 + (xf - x0) (10 s^3 - 15 s^4 + 6 s^5),   s = t / T,

at rest with zero acceleration at both ends. Its speed is bell-shaped and
symmetric, peaking at 1.875 D / T at t = T / 2 (D = |xf - x0|).

``minimum_jerk_reach`` maps the path into the joints with the core's inverse
kinematics and Jacobian, and finds the torques with the core's dynamics
(``trajectory.inverse_dynamics``): the arm of Table 1 following the path.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import arm as arm_core
from ..errors import HandreachError
from .trajectory import failed, from_states, inverse_dynamics, torque_change_cost

MODEL = "minimum_jerk"
PEAK_FACTOR = 1.875   # peak speed = PEAK_FACTOR * D / T, at T / 2


def profile(s):
    """Normalised position, velocity and acceleration of the quintic at s = t / T in [0, 1]."""
    s = np.asarray(s, float)
    pos = 10 * s**3 - 15 * s**4 + 6 * s**5
    vel = 30 * s**2 - 60 * s**3 + 30 * s**4
    acc = 60 * s - 180 * s**2 + 120 * s**3
    return pos, vel, acc


def hand_trajectory(x0, xf, duration, t):
    """Hand position [m], velocity [m/s] and acceleration [m/s^2], each (len(t), 2)."""
    if not duration > 0:
        raise HandreachError(f"minimum jerk: duration = {duration!r} s must be > 0")
    x0, xf = np.asarray(x0, float), np.asarray(xf, float)
    s = np.clip(np.asarray(t, float) / duration, 0.0, 1.0)
    pos, vel, acc = profile(s)
    d = xf - x0
    return (x0 + np.outer(pos, d), np.outer(vel / duration, d), np.outer(acc / duration**2, d))


def jacobian(th1, th2, p):
    """2x2 hand Jacobian d(x, y)/d(theta1, theta2), columns read off ``core.arm.hand_velocity``."""
    return np.column_stack([arm_core.hand_velocity(th1, th2, 1.0, 0.0, p),
                            arm_core.hand_velocity(th1, th2, 0.0, 1.0, p)])


def joint_trajectory(pos, vel, acc, p, eps=1e-6):
    """Joint states (n, 4) and accelerations (n, 2) of a hand trajectory.

    theta from the core's inverse kinematics, dtheta = J^-1 v, and
    ddtheta = J^-1 (a - Jdot dtheta), where Jdot dtheta is the derivative of
    J(theta + e dtheta) dtheta at e = 0 (central difference in e). NaN rows where
    the hand is out of reach.
    """
    n = len(pos)
    states = np.full((n, 4), np.nan)
    accels = np.full((n, 2), np.nan)
    for i in range(n):
        th1, th2 = arm_core.joint_angles(pos[i, 0], pos[i, 1], p)
        if math.isnan(th1):
            continue
        j = jacobian(th1, th2, p)
        w = np.linalg.solve(j, vel[i])
        plus = np.array(arm_core.hand_velocity(th1 + eps * w[0], th2 + eps * w[1], w[0], w[1], p))
        minus = np.array(arm_core.hand_velocity(th1 - eps * w[0], th2 - eps * w[1], w[0], w[1], p))
        jdot_w = (plus - minus) / (2 * eps)
        states[i] = (th1, th2, w[0], w[1])
        accels[i] = np.linalg.solve(j, acc[i] - jdot_w)
    return states, accels


def minimum_jerk_reach(start, end, duration, p, samples=1001):
    """The arm of ``p`` following the minimum-jerk path from ``start`` to ``end`` [m] in
    ``duration`` [s]: a ``Trajectory`` with the torques of inverse dynamics and
    info['torque_change_cost'] (integral of |dtau/dt|^2, N^2 m^2/s)."""
    t = np.linspace(0.0, duration, samples)
    pos, vel, acc = hand_trajectory(start, end, duration, t)
    states, accels = joint_trajectory(pos, vel, acc, p)
    if np.isnan(states).any():
        return failed(MODEL, "infeasible: the straight path leaves the arm's reach")
    torques = inverse_dynamics(states, accels, p)
    # Hand samples come back through the core's kinematics: a round trip the tests check.
    return from_states(MODEL, t, states, torques, p, info=dict(
        torque_change_cost=torque_change_cost(t, torques),
        max_torque_ratio=max_torque_ratio(torques, p),
        max_joint_speed=float(np.max(np.abs(states[:, 2:])))))


def max_torque_ratio(torques, p) -> float:
    """max_i max_t |tau_i| / tau_max_i (above 1: beyond the arm's torque limits)."""
    limits = np.array([p.tau_max1, p.tau_max2])
    return float(np.max(np.abs(torques) / limits)) if len(torques) else float("nan")
