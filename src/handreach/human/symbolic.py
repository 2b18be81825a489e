"""The arm's equations in CasADi symbols, for the optimal-control solvers.

CasADi needs a symbolic form of the dynamics, so ``accelerations`` below is a
line-by-line transcription of ``handreach.core.arm.accelerations`` (the one
re-implementation the project allows), and ``hand_position`` /
``hand_velocity`` transcribe the core's kinematics for the terminal constraints
of the minimum-time reach. tests/test_torque_change.py checks all three against
the core at random states to 1e-12; every solution is also re-simulated with
the core itself (``simulate.resimulate``), so a slip here could not pass unseen.

Works on any CasADi type (SX, MX, DM) and, for the tests, plain floats.
"""
from __future__ import annotations

from ..errors import HandreachError


def casadi():
    """The casadi module, or a one-line error saying how to install it."""
    try:
        import casadi as ca
    except ImportError:
        raise HandreachError("the human-model solvers need casadi: pip install 'handreach[human]' "
                             "(casadi>=3.6)") from None
    return ca


def accelerations(th2, dth1, dth2, tau1, tau2, p):
    """(ddtheta1, ddtheta2) [rad/s^2]; same equations and sign conventions as the core."""
    ca = casadi()
    c = ca.cos(th2)
    s_phi = -ca.sin(th2)
    dphi = -dth2
    k = p.m2 * p.l1 * p.s2
    m11 = p.i1 + p.i2 + p.m2 * p.l1 * p.l1 + 2.0 * k * c
    m12 = p.i2 + k * c
    m22 = p.i2
    h = k * s_phi
    r1 = tau1 + h * (2.0 * dth1 * dphi + dphi * dphi) - p.b1 * dth1
    r2 = -tau2 - h * dth1 * dth1 - p.b2 * dphi
    det = m11 * m22 - m12 * m12
    ddth1 = (m22 * r1 - m12 * r2) / det
    ddphi = (m11 * r2 - m12 * r1) / det
    return ddth1, -ddphi


def hand_position(th1, th2, p):
    """Hand (x, y) [m], as ``core.arm.hand_position``."""
    ca = casadi()
    return (p.base_x + p.l1 * ca.cos(th1) + p.l2 * ca.cos(th1 - th2),
            p.base_y + p.l1 * ca.sin(th1) + p.l2 * ca.sin(th1 - th2))


def hand_velocity(th1, th2, dth1, dth2, p):
    """Hand velocity (vx, vy) [m/s], as ``core.arm.hand_velocity``."""
    ca = casadi()
    d12 = dth1 - dth2
    return (-p.l1 * ca.sin(th1) * dth1 - p.l2 * ca.sin(th1 - th2) * d12,
            p.l1 * ca.cos(th1) * dth1 + p.l2 * ca.cos(th1 - th2) * d12)


def rk4_step_varying(f, x, tau_start, tau_mid, tau_end, dt):
    """One classical RK4 step of length dt under a torque known at the stage times 0, dt/2
    and dt, as ``core.arm.rk4_step_varying``."""
    k1 = f(x, tau_start)
    k2 = f(x + 0.5 * dt * k1, tau_mid)
    k3 = f(x + 0.5 * dt * k2, tau_mid)
    k4 = f(x + dt * k3, tau_end)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_interval(f, x, u, h, substeps):
    """Classical RK4 over one interval of length h in ``substeps`` equal steps, u held."""
    dt = h / substeps
    for _ in range(substeps):
        x = rk4_step_varying(f, x, u, u, u, dt)
    return x


def lagged_interval(f, x, command, h, substeps, time_constant):
    """The arm through the actuator's first-order lag over one interval of length h,
    the command held, in ``substeps`` steps of ``core.task.actuate`` (without its
    velocity clip): the applied torque (x[4:6]) follows its exact exponential response
    c + (tau0 - c) exp(-s / time_constant), sampled at the RK4 stage times, and the arm
    state (x[0:4]) takes an RK4 step under it. ``f(arm_state, torque)`` is the arm's."""
    ca = casadi()
    dt = h / substeps
    e_mid = ca.exp(-0.5 * dt / time_constant)
    e_end = ca.exp(-dt / time_constant)
    arm, applied = x[:4], x[4:]
    for _ in range(substeps):
        d = applied - command
        arm = rk4_step_varying(f, arm, applied, command + d * e_mid, command + d * e_end, dt)
        applied = command + d * e_end
    return ca.vertcat(arm, applied)


def lag_cascade(torque, activation, command, s, ta, tm):
    """(torque, activation) a time ``s`` after (torque, activation) under a held command,
    as ``core.task.lag_cascade`` (the second-order actuator: activation in ``ta``, then
    force in ``tm``), in the same form: close constants lose no digits, equal ones take
    the limit, tm = 0 makes the torque the activation. ta and tm are numbers, s may be
    symbolic, so the branches are taken once, when the expression is built."""
    ca = casadi()
    e = activation - command
    e_act = ca.exp(-s / ta)
    if tm <= 0.0:
        a = command + e * e_act
        return a, a
    e_force = ca.exp(-s / tm)
    if ta == tm:
        g = s / tm * e_force
    else:
        g = ta / abs(ta - tm) * (e_act if ta > tm else e_force) * -ca.expm1(-s * abs(ta - tm) / (ta * tm))
    return command + (torque - command) * e_force + e * g, command + e * e_act


def cascade_interval(f, x, command, h, substeps, activation_time_constant, time_constant):
    """The arm through the second-order actuator over one interval of length h, the
    command held, in ``substeps`` steps of ``core.task.actuate_cascade`` (without its
    velocity clip): x is the arm state (x[0:4]), then the actuator's state as the core
    keeps it, torques (x[4:6]) then activations (x[6:8]); the torque follows the
    cascade's exact response (``lag_cascade``) sampled at the RK4 stage times, and the
    arm takes an RK4 step under it. ``f(arm_state, torque)`` is the arm's."""
    ca = casadi()
    ta, tm = float(activation_time_constant), float(time_constant)
    dt = h / substeps
    arm, torque, activation = x[:4], x[4:6], x[6:8]
    for _ in range(substeps):
        mid, _ = lag_cascade(torque, activation, command, 0.5 * dt, ta, tm)
        end, activation = lag_cascade(torque, activation, command, dt, ta, tm)
        arm = rk4_step_varying(f, arm, torque, mid, end, dt)
        torque = end
    return ca.vertcat(arm, torque, activation)
