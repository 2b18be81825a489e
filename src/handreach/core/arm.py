"""Two-link planar arm (paper §2.2, Table 1): dynamics, RK4 and kinematics.

Convention (docs/readings.md): theta1 is link 1's angle from +x; theta2 is the elbow's
flexion measured clockwise from link 1, so the hand is at

    base + l1 (cos th1, sin th1) + l2 (cos(th1 - th2), sin(th1 - th2)).

The dynamics are derived in the textbook counter-clockwise relative angle
phi = -theta2 and mapped back, which is why joint-2 quantities change sign.

State vector: (theta1 [rad], theta2 [rad], dtheta1 [rad/s], dtheta2 [rad/s]).
Arm parameters: an ``ArmParams`` record (see ``ARM_PARAMS``): masses, lengths,
centres of mass, inertias about the joints, viscous friction and torque limits.
"""
import math
from typing import NamedTuple

import numpy as np
from .compile import compiled_inline, kernel_callee


class ArmParams(NamedTuple):
    """The arm of Table 1, as the compiled core reads it (``make_arm_params`` fills it)."""
    m1: float        # kg, mass of link 1
    m2: float        # kg, mass of link 2
    l1: float        # m, length of link 1
    l2: float        # m, length of link 2
    s1: float        # m, joint to centre of mass of link 1
    s2: float        # m, joint to centre of mass of link 2
    i1: float        # kg m^2, inertia of link 1 about its joint
    i2: float        # kg m^2, inertia of link 2 about its joint
    b1: float        # N m s, viscous friction at the shoulder
    b2: float        # N m s, viscous friction at the elbow
    tau_max1: float  # N m, torque limit of joint 1
    tau_max2: float  # N m, torque limit of joint 2
    base_x: float    # m, shoulder position in sensor coordinates
    base_y: float    # m


def make_arm_params(mass1=2.0, mass2=2.0, length1=0.3, length2=0.3,
                    friction1=0.4, friction2=0.2, tau_max1=8.0, tau_max2=4.0,
                    base_x=-0.12, base_y=0.0):
    """The arm of Table 1: s = l/2, I = M l^2 / 3 (uniform rod about its joint)."""
    return ArmParams(m1=float(mass1), m2=float(mass2), l1=float(length1), l2=float(length2),
                     s1=length1 / 2.0, s2=length2 / 2.0,
                     i1=mass1 * length1 ** 2 / 3.0, i2=mass2 * length2 ** 2 / 3.0,
                     b1=float(friction1), b2=float(friction2),
                     tau_max1=float(tau_max1), tau_max2=float(tau_max2),
                     base_x=float(base_x), base_y=float(base_y))


ARM_PARAMS = make_arm_params()


@compiled_inline
def mass_matrix(th2, p):
    """The mass matrix in (theta1, phi = -theta2), the textbook form, and k = M2 l1 s2:
    (m11, m12, m22, k) with m11 = I1 + I2 + M2 l1^2 + 2 k cos(phi), m12 = I2 + k cos(phi),
    m22 = I2 [kg m^2] (I about the joints; cos(phi) == cos(theta2))."""
    k = p.m2 * p.l1 * p.s2
    c = math.cos(th2)
    return p.i1 + p.i2 + p.m2 * p.l1 * p.l1 + 2.0 * k * c, p.i2 + k * c, p.i2, k


@compiled_inline
def accelerations(th2, dth1, dth2, tau1, tau2, p):
    """Joint accelerations (ddtheta1, ddtheta2) from the equations of motion."""
    # Work in phi = -theta2 (counter-clockwise relative angle), the textbook form.
    s_phi = -math.sin(th2)     # sin(phi) == -sin(theta2)
    dphi = -dth2
    m11, m12, m22, k = mass_matrix(th2, p)
    h = k * s_phi
    # Coriolis/centrifugal, friction and the applied torque (tau2 acts in +theta2 = -phi).
    r1 = tau1 + h * (2.0 * dth1 * dphi + dphi * dphi) - p.b1 * dth1
    r2 = -tau2 - h * dth1 * dth1 - p.b2 * dphi
    det = m11 * m22 - m12 * m12
    ddth1 = (m22 * r1 - m12 * r2) / det
    ddphi = (m11 * r2 - m12 * r1) / det
    return ddth1, -ddphi


@compiled_inline
def rk4_step(state, tau1, tau2, dt, p, out):
    """One classical 4th-order Runge-Kutta step under constant torque, written into ``out``.

    No clipping and no joint limits: those belong to the task, not the arm.
    """
    rk4_step_varying(state, tau1, tau2, tau1, tau2, tau1, tau2, dt, p, out)


@kernel_callee
def rk4_step_varying(state, tau1_start, tau2_start, tau1_mid, tau2_mid, tau1_end, tau2_end, dt, p, out):
    """One RK4 step under a torque known at the step's start, middle and end
    (the RK4 stage times; an actuator's filtered torque), written into ``out``."""
    th1, th2, w1, w2 = state[0], state[1], state[2], state[3]
    a1, b1 = accelerations(th2, w1, w2, tau1_start, tau2_start, p)
    k1 = (w1, w2, a1, b1)
    h = 0.5 * dt
    a2, b2 = accelerations(th2 + h * k1[1], w1 + h * k1[2], w2 + h * k1[3], tau1_mid, tau2_mid, p)
    k2 = (w1 + h * k1[2], w2 + h * k1[3], a2, b2)
    a3, b3 = accelerations(th2 + h * k2[1], w1 + h * k2[2], w2 + h * k2[3], tau1_mid, tau2_mid, p)
    k3 = (w1 + h * k2[2], w2 + h * k2[3], a3, b3)
    a4, b4 = accelerations(th2 + dt * k3[1], w1 + dt * k3[2], w2 + dt * k3[3], tau1_end, tau2_end, p)
    k4 = (w1 + dt * k3[2], w2 + dt * k3[3], a4, b4)
    sixth = dt / 6.0
    out[0] = th1 + sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    out[1] = th2 + sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    out[2] = w1 + sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
    out[3] = w2 + sixth * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])


@compiled_inline
def hand_position(th1, th2, p):
    """Hand (x, y) in sensor coordinates [m]."""
    x = p.base_x + p.l1 * math.cos(th1) + p.l2 * math.cos(th1 - th2)
    y = p.base_y + p.l1 * math.sin(th1) + p.l2 * math.sin(th1 - th2)
    return x, y


@compiled_inline
def hand_velocity(th1, th2, dth1, dth2, p):
    """Hand velocity (vx, vy) [m/s]: the Jacobian times the joint velocities."""
    d12 = dth1 - dth2
    vx = -p.l1 * math.sin(th1) * dth1 - p.l2 * math.sin(th1 - th2) * d12
    vy = p.l1 * math.cos(th1) * dth1 + p.l2 * math.cos(th1 - th2) * d12
    return vx, vy


@compiled_inline
def joint_angles(x, y, p):
    """Inverse kinematics: the unique (theta1, theta2) with theta2 in [0, pi].

    Returns NaNs when (x, y) is out of reach.
    """
    dx = x - p.base_x
    dy = y - p.base_y
    d2 = dx * dx + dy * dy
    l1, l2 = p.l1, p.l2
    c2 = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if c2 > 1.0 or c2 < -1.0:
        return np.nan, np.nan
    th2 = math.acos(c2)
    # Clockwise elbow flexion puts link 1 counter-clockwise of the base-to-hand line.
    th1 = math.atan2(dy, dx) + math.atan2(l2 * math.sin(th2), l1 + l2 * math.cos(th2))
    return th1, th2
