"""Minimum torque change (Uno, Kawato & Suzuki 1989) for the arm of Table 1.

Problem (docs/human-models.md):

    minimise   J = integral_0^T |dtau/dt|^2 dt            [N^2 m^2 / s]
    subject to the arm's dynamics (core.arm, friction B included),
               theta(0) = IK(start), dtheta(0) = 0,
               theta(T) = IK(end),   dtheta(T) = 0,
               tau(0) = tau(T) = 0  (default: at rest with zero acceleration at
               both ends, the boundary conditions of minimum jerk) or tau free at
               both ends (then optimality makes dtau/dt = 0 there),
               no torque, velocity or joint limits (as Uno et al.; the solution's
               max |tau|/tau_max and max |dtheta| are reported), unless
               ``limits=True``: then |tau_i| <= tau_max_i, |dtheta_i| <=
               velocity_limit and 0 <= theta_i <= pi at the nodes, the task's limits.

State (theta1, theta2, dtheta1, dtheta2, tau1, tau2), control u = dtau/dt held
constant over each of N equal intervals (so tau is piecewise linear and
J = sum h |u_k|^2 exactly). Direct multiple shooting: the state at each node is
a variable and each interval is integrated by RK4 in ``substeps`` steps of the
symbolic dynamics; IPOPT (through CasADi) solves the NLP, started from the
minimum-jerk path through inverse kinematics and dynamics.

Every solution is re-simulated with the core's RK4 (``core.arm.rk4_step``) at a
step of at most ``resim_dt``, the torque at each step's midpoint taken from the
piecewise-linear tau; the re-simulated end must lie within ``end_tol`` of the
end point and ``rest_tol`` of rest, or the status says by how much it missed.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import arm as arm_core
from . import minimum_jerk, symbolic
from .trajectory import failed, fine_steps, from_states, simulate_torques, solve_with_ipopt

MODEL = "minimum_torque_change"
BOUNDARY_TORQUES = ("zero", "free")


def solve(start, end, duration, p, intervals=60, substeps=4, boundary_torque="zero", limits=False,
          velocity_limit=math.pi, tol=1e-8, max_iter=500, resim_dt=1e-4, end_tol=1e-4, rest_tol=1e-3):
    """The minimum-torque-change reach from rest at ``start`` to rest at ``end`` [m]
    in ``duration`` [s]. Returns a ``Trajectory`` (re-simulated by the core) whose
    info holds the cost, the solver's return status, iterations and time, the
    re-simulation errors and the largest torque and joint speed."""
    ca = symbolic.casadi()
    if boundary_torque not in BOUNDARY_TORQUES:
        raise ValueError(f"boundary_torque = {boundary_torque!r}; allowed: {', '.join(BOUNDARY_TORQUES)}")
    th_start = np.array(arm_core.joint_angles(float(start[0]), float(start[1]), p))
    th_end = np.array(arm_core.joint_angles(float(end[0]), float(end[1]), p))
    if np.isnan(th_start).any() or np.isnan(th_end).any():
        return failed(MODEL, "infeasible: start or end out of the arm's reach")
    if not duration > 0:
        return failed(MODEL, f"infeasible: duration {duration!r} s is not positive")
    n = int(intervals)
    h = duration / n
    pv = type(p)(*(float(v) for v in p))   # plain floats for CasADi, same fields

    # Initial guess: the arm following the minimum-jerk path (torque from inverse dynamics).
    guess = minimum_jerk.minimum_jerk_reach(start, end, duration, p, samples=n + 1)
    if not guess.ok:
        x_guess = np.linspace(np.r_[th_start, 0, 0, 0, 0], np.r_[th_end, 0, 0, 0, 0], n + 1)
    else:
        x_guess = np.column_stack([guess.states, guess.torques])
    u_guess = np.diff(x_guess[:, 4:], axis=0) / h
    cost_scale = max(1e-6, float(h * np.sum(u_guess**2)))

    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)

    def f(xx, uu):
        a1, a2 = symbolic.accelerations(xx[1], xx[2], xx[3], xx[4], xx[5], pv)
        return ca.vertcat(xx[2], xx[3], a1, a2, uu[0], uu[1])

    step = ca.Function("step", [x, u], [symbolic.rk4_interval(f, x, u, h, substeps)]).map(n)

    opti = ca.Opti()
    X = opti.variable(6, n + 1)
    U = opti.variable(2, n)
    opti.minimize(h * ca.sumsqr(U) / cost_scale)   # scaled to ~1 for IPOPT
    opti.subject_to(X[:, 1:] == step(X[:, :-1], U))
    opti.subject_to(X[:4, 0] == ca.DM(np.r_[th_start, 0.0, 0.0]))
    opti.subject_to(X[:4, n] == ca.DM(np.r_[th_end, 0.0, 0.0]))
    if boundary_torque == "zero":
        opti.subject_to(X[4:, 0] == 0)
        opti.subject_to(X[4:, n] == 0)
    if limits:
        tau_max = [float(p.tau_max1), float(p.tau_max2)]
        opti.subject_to(opti.bounded(0.0, ca.vec(X[:2, :]), math.pi))
        opti.subject_to(opti.bounded(-velocity_limit, ca.vec(X[2:4, :]), velocity_limit))
        for i in range(2):
            opti.subject_to(opti.bounded(-tau_max[i], X[4 + i, :], tau_max[i]))
    opti.set_initial(X, x_guess.T)
    opti.set_initial(U, u_guess.T)
    failure, stats, solve_s = solve_with_ipopt(opti, MODEL, tol, max_iter)
    if failure is not None:
        return failure
    xs = np.array(opti.value(X)).T            # (n+1, 6) nodes
    us = np.array(opti.value(U)).reshape(2, n).T  # (n, 2)

    # Re-simulate with the core: tau is linear over each interval; each fine step holds its midpoint value.
    k = fine_steps(h, resim_dt)
    dt = h / k
    frac = (np.arange(k) + 0.5) / k
    tau_mid = (xs[:-1, None, 4:] + us[:, None, :] * (frac[None, :, None] * h)).reshape(-1, 2)
    state0 = np.r_[th_start, 0.0, 0.0]
    states = simulate_torques(state0, np.ascontiguousarray(tau_mid), dt, p)
    t = np.arange(n * k + 1) * dt
    traj = from_states(MODEL, t, states, _tau_at_samples(xs, us, h, k), p)
    end_error = float(np.hypot(*(traj.hand[-1] - np.asarray(end, float))))
    end_joint_speed = float(np.max(np.abs(states[-1, 2:])))
    node_error = float(np.max(np.abs(states[::k, :4] - xs[:, :4])))
    tau_limits = np.array([p.tau_max1, p.tau_max2])
    traj.info = dict(
        cost=float(h * np.sum(us**2)), boundary_torque=boundary_torque, limits=bool(limits),
        return_status=stats.get("return_status"), iterations=stats.get("iter_count"), solve_s=solve_s,
        intervals=n, substeps=substeps, tol=tol, resim_dt=dt,
        end_error_m=end_error, end_joint_speed=end_joint_speed, node_error=node_error,
        max_torque_ratio=float(np.max(np.abs(xs[:, 4:]) / tau_limits)),
        max_joint_speed=float(np.max(np.abs(states[:, 2:]))),
        joint_range=[float(np.min(states[:, :2])), float(np.max(states[:, :2]))])
    if end_error > end_tol or end_joint_speed > rest_tol:
        traj.status = (f"failed: re-simulated end misses by {end_error:.2e} m "
                       f"(joint speed {end_joint_speed:.2e} rad/s)")
    return traj


def _tau_at_samples(xs, us, h, k):
    """tau [N m] at every re-simulation sample time: linear within each interval."""
    n = len(us)
    frac = np.arange(k) / k
    inner = (xs[:-1, None, 4:] + us[:, None, :] * (frac[None, :, None] * h)).reshape(n * k, 2)
    return np.vstack([inner, xs[-1:, 4:]])
