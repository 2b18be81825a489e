"""The fastest reach of the arm of Table 1 under its limits (the task's own limits).

Problem (docs/human-models.md):

    minimise   T                                          [s]
    subject to the arm's dynamics (core.arm, friction B included),
               theta(0) = IK(start), dtheta(0) = 0,
               |tau_i| <= tau_max_i                      (Table 1),
               |dtheta_i| <= velocity_limit               (the task clips there),
               0 <= theta_i <= pi                         (the task's joint limits),
    and at T either
      'touch': the paper's reward condition, |x - x_target| and |y - y_target|
               below touch_size and hand speed below speed_limit, or
      'rest':  the hand exactly at the target and the arm at rest.

Torques are held constant over each of N equal intervals of length T/N (the
natural parameterisation of a bang-bang-like control, and the learned
policy's own); direct multiple shooting with RK4 in ``substeps`` steps per
interval; IPOPT through CasADi with T a variable. The state and terminal
constraints hold at the nodes; the re-simulation reports what happens between.

Every solution is re-simulated with the core's RK4 at a step of at most
``resim_dt`` under the same piecewise-constant torques, and must end by the
task's own test (``core.task.trial_outcome`` == REACHED for 'touch'; within
``end_tol`` of the target and ``rest_tol`` of rest for 'rest') without passing a
joint limit, or the status says what went wrong.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import arm as arm_core
from ..core import task as task_core
from . import symbolic
from .trajectory import failed, fine_steps, from_states, simulate_torques, solve_with_ipopt

MODEL = "minimum_time"
ENDS = ("touch", "rest")
MARGIN = 1e-3   # terminal bounds tightened by this fraction, so the strict inequalities of the task hold


def solve(start, target, p, hp, end="touch", intervals=60, substeps=2, tol=1e-8, max_iter=1000,
          resim_dt=1e-4, end_tol=1e-4, rest_tol=1e-3, duration_guess=0.5, max_duration=5.0):
    """The minimum-time reach from rest at ``start`` [m] to ``target`` [m] for the arm
    ``p`` and task ``hp`` (``core.task.TaskParams``: touch_size, speed_limit,
    velocity_limit). Returns a ``Trajectory`` (re-simulated by the core); info
    holds the minimum time T, the solver's return status and the checks."""
    ca = symbolic.casadi()
    if end not in ENDS:
        raise ValueError(f"end = {end!r}; allowed: {', '.join(ENDS)}")
    model = MODEL if end == "touch" else f"{MODEL}_rest"
    th_start = np.array(arm_core.joint_angles(float(start[0]), float(start[1]), p))
    th_target = np.array(arm_core.joint_angles(float(target[0]), float(target[1]), p))
    if np.isnan(th_start).any() or np.isnan(th_target).any():
        return failed(model, "infeasible: start or target out of the arm's reach")
    n = int(intervals)
    pv = type(p)(*(float(v) for v in p))   # plain floats for CasADi, same fields
    tau_max = np.array([p.tau_max1, p.tau_max2])
    vlim = float(hp.velocity_limit)

    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    h_sym = ca.SX.sym("h")

    def f(xx, uu):
        a1, a2 = symbolic.accelerations(xx[1], xx[2], xx[3], uu[0], uu[1], pv)
        return ca.vertcat(xx[2], xx[3], a1, a2)

    step = ca.Function("step", [x, u, h_sym], [symbolic.rk4_interval(f, x, u, h_sym, substeps)]).map(n)

    opti = ca.Opti()
    X = opti.variable(4, n + 1)
    U = opti.variable(2, n)
    T = opti.variable()
    opti.minimize(T)
    opti.subject_to(X[:, 1:] == step(X[:, :-1], U, ca.repmat(T / n, 1, n)))
    opti.subject_to(X[:, 0] == ca.DM(np.r_[th_start, 0.0, 0.0]))
    opti.subject_to(opti.bounded(0.0, ca.vec(X[:2, 1:]), math.pi))
    opti.subject_to(opti.bounded(-vlim, ca.vec(X[2:, 1:]), vlim))
    opti.subject_to(opti.bounded(-tau_max[0], U[0, :], tau_max[0]))
    opti.subject_to(opti.bounded(-tau_max[1], U[1, :], tau_max[1]))
    opti.subject_to(opti.bounded(1e-3, T, max_duration))
    if end == "touch":
        hx, hy = symbolic.hand_position(X[0, n], X[1, n], pv)
        vx, vy = symbolic.hand_velocity(X[0, n], X[1, n], X[2, n], X[3, n], pv)
        box = hp.touch_size * (1.0 - MARGIN)
        opti.subject_to(opti.bounded(-box, hx - float(target[0]), box))
        opti.subject_to(opti.bounded(-box, hy - float(target[1]), box))
        opti.subject_to(vx * vx + vy * vy <= (hp.speed_limit * (1.0 - MARGIN)) ** 2)
    else:
        opti.subject_to(X[:, n] == ca.DM(np.r_[th_target, 0.0, 0.0]))

    # Guess: a smooth joint-space move to the target in duration_guess, no torque.
    s = np.linspace(0.0, 1.0, n + 1)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_guess
    delta = th_target - th_start
    x_guess = np.column_stack([th_start + np.outer(shape, delta), np.clip(np.outer(rate, delta), -vlim, vlim)])
    opti.set_initial(X, x_guess.T)
    opti.set_initial(U, 0.0)
    opti.set_initial(T, duration_guess)
    failure, stats, solve_s = solve_with_ipopt(opti, model, tol, max_iter)
    if failure is not None:
        return failure
    duration = float(opti.value(T))
    xs = np.array(opti.value(X)).T
    us = np.array(opti.value(U)).reshape(2, n).T

    # Re-simulate with the core under the same piecewise-constant torques.
    h = duration / n
    k = fine_steps(h, resim_dt)
    dt = h / k
    torques = np.ascontiguousarray(np.repeat(us, k, axis=0))
    states = simulate_torques(np.r_[th_start, 0.0, 0.0], torques, dt, p)
    t = np.arange(n * k + 1) * dt
    traj = from_states(model, t, states, np.vstack([torques, torques[-1:]]), p)
    end_error = float(np.hypot(*(traj.hand[-1] - np.asarray(target, float))))
    outcome = task_core.trial_outcome(states[-1], float(target[0]), float(target[1]), hp, p)
    left_limits = bool(np.any(states[:, :2] < 0.0) or np.any(states[:, :2] > math.pi))
    traj.info = dict(
        time_s=duration, end=end, return_status=stats.get("return_status"), iterations=stats.get("iter_count"),
        solve_s=solve_s, intervals=n, substeps=substeps, tol=tol, resim_dt=dt,
        end_error_m=end_error, end_speed=float(traj.speed[-1]),
        end_outcome=task_core.OUTCOME_NAMES[outcome],
        node_error=float(np.max(np.abs(states[::k] - xs))),
        max_torque_ratio=float(np.max(np.abs(us) / tau_max)),
        max_joint_speed=float(np.max(np.abs(states[:, 2:]))),
        joint_range=[float(np.min(states[:, :2])), float(np.max(states[:, :2]))])
    if left_limits:
        traj.status = "failed: re-simulated path leaves the joint limits 0..pi"
    elif end == "touch" and outcome != task_core.REACHED:
        traj.status = (f"failed: re-simulated end does not meet the reward condition "
                       f"(hand {end_error:.3f} m from target, speed {traj.speed[-1]:.3f} m/s)")
    elif end == "rest" and (end_error > end_tol or float(np.max(np.abs(states[-1, 2:]))) > rest_tol):
        traj.status = f"failed: re-simulated end misses by {end_error:.2e} m"
    return traj
