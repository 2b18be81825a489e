"""The fastest reach of the arm of Table 1 under its limits (the task's own limits),
and the same objective with an effort cost and with the actuator's lag.

Problem (docs/human-models.md):

    minimise   J = integral_0^T (1 + w |u|^2) dt   (w = ``effort``; w = 0: minimum time T)
    subject to the arm's dynamics (core.arm, friction B included),
               theta(0) = IK(start), dtheta(0) = 0,
               |u_i| <= tau_max_i                         (Table 1),
               |dtheta_i| <= velocity_limit               (the task clips there),
               0 <= theta_i <= pi                         (the task's joint limits),
    and at T either
      'touch': the paper's reward condition, |x - x_target| and |y - y_target|
               below touch_size and hand speed below speed_limit, or
      'rest':  the hand exactly at the target and the arm at rest.

u is the torque command. Without a lag (``time_constant`` = 0, the paper) it is the
torque on the joints; with one, the joints receive the command through the core's
first-order actuator (``core.task.actuate``): the state carries the applied torque
tau_a, d tau_a / dt = (u - tau_a) / time_constant, tau_a(0) = 0 as at a trial's start,
and 'rest' also asks tau_a(T) = 0 (so that the arm stays at rest with the command off).
With ``activation_time_constant`` = ta > 0 the command passes the core's second-order
actuator instead (``core.task.actuate_cascade``: activation a, da/dt = (u - a) / ta,
then torque, d tau_a / dt = (a - tau_a) / time_constant): the state carries both,
from 0, and 'rest' asks both to be 0 at T.

Torques are held constant over each of N equal intervals of length T/N (the
natural parameterisation of a bang-bang-like control, and the learned
policy's own), so the effort integral is h sum |u_k|^2 exactly; direct multiple
shooting with RK4 in ``substeps`` steps per interval (through the lag: its exact
response at the RK4 stage times, as the core steps it); IPOPT through CasADi
with T a variable. The state and terminal constraints hold at the nodes; the
re-simulation reports what happens between.

Every solution is re-simulated with the core's own physical step
(``trajectory.simulate_commands``: ``core.task.actuate``, the velocity clip off) at
a step of at most ``resim_dt`` under the same piecewise-constant commands, and
must end by the task's own test (``core.task.trial_outcome`` == REACHED for
'touch'; within ``end_tol`` of the target and ``rest_tol`` of rest for 'rest')
without passing a joint limit, or the status says what went wrong.
"""
from __future__ import annotations

import math

import numpy as np

from ..config import ActuatorParams
from ..core import arm as arm_core
from ..core import task as task_core
from . import symbolic
from ..errors import HandreachError
from .trajectory import failed, fine_steps, from_states, simulate_commands, solve_with_ipopt

MODEL = "minimum_time"
EFFORT_MODEL = "time_effort"
ENDS = ("touch", "rest")
MARGIN = 1e-3   # terminal bounds tightened by this fraction, so the strict inequalities of the task hold


def model_name(end="touch", effort=0.0, time_constant=0.0, activation_time_constant=0.0) -> str:
    """'minimum_time' or 'time_effort' (effort > 0), then '_rest' for the 'rest' end,
    '_lag' with a first-order actuator lag and '_lag2' with the second-order actuator."""
    lag = "_lag2" if activation_time_constant > 0 else "_lag" if time_constant > 0 else ""
    return (MODEL if effort == 0 else EFFORT_MODEL) + ("_rest" if end == "rest" else "") + lag


def solve(start, target, p, hp, end="touch", intervals=60, substeps=2, tol=1e-8, max_iter=1000,
          resim_dt=1e-4, end_tol=1e-4, rest_tol=1e-3, duration_guess=0.5, max_duration=5.0,
          effort=0.0, time_constant=0.0, activation_time_constant=0.0):
    """The optimal reach from rest at ``start`` [m] to ``target`` [m] for the arm
    ``p`` and task ``hp`` (``core.task.TaskParams``: touch_size, speed_limit,
    velocity_limit): minimum time, plus ``effort`` [1/(N^2 m^2)] times the integral of
    the squared torque command, through an actuator lag of ``time_constant`` [s]
    (0: none), after an activation lag of ``activation_time_constant`` [s] (0: none;
    > 0: the core's second-order actuator, equal constants included). Returns a ``Trajectory`` (re-simulated by the core; its torques are
    those on the joints); info holds T, the effort, the cost, the solver's return
    status and the checks."""
    ca = symbolic.casadi()
    if end not in ENDS:
        raise HandreachError(f"end = {end!r}; allowed: {', '.join(ENDS)}")
    if not (effort >= 0 and math.isfinite(effort)):
        raise HandreachError(f"effort = {effort!r}; allowed: a finite number >= 0")
    if not (time_constant >= 0 and math.isfinite(time_constant)):
        raise HandreachError(f"time_constant = {time_constant!r} s; allowed: a finite number >= 0 (0: no lag)")
    if not (activation_time_constant >= 0 and math.isfinite(activation_time_constant)):
        raise HandreachError(f"activation_time_constant = {activation_time_constant!r} s; allowed: a finite "
                             f"number >= 0 (0: no activation lag)")
    model = model_name(end, effort, time_constant, activation_time_constant)
    cascade = activation_time_constant > 0
    lag = cascade or time_constant > 0
    th_start = np.array(arm_core.joint_angles(float(start[0]), float(start[1]), p))
    th_target = np.array(arm_core.joint_angles(float(target[0]), float(target[1]), p))
    if np.isnan(th_start).any() or np.isnan(th_target).any():
        return failed(model, "infeasible: start or target out of the arm's reach")
    n = int(intervals)
    pv = type(p)(*(float(v) for v in p))   # plain floats for CasADi, same fields
    tau_max = np.array([p.tau_max1, p.tau_max2])
    vlim = float(hp.velocity_limit)
    nx = 4 + task_core.N_ACTUATOR if cascade else 6 if lag else 4

    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", 2)
    h_sym = ca.SX.sym("h")

    def f(xx, uu):
        a1, a2 = symbolic.accelerations(xx[1], xx[2], xx[3], uu[0], uu[1], pv)
        return ca.vertcat(xx[2], xx[3], a1, a2)

    if cascade:
        interval = symbolic.cascade_interval(f, x, u, h_sym, substeps, float(activation_time_constant),
                                             float(time_constant))
    elif lag:
        interval = symbolic.lagged_interval(f, x, u, h_sym, substeps, float(time_constant))
    else:
        interval = symbolic.rk4_interval(f, x, u, h_sym, substeps)
    step = ca.Function("step", [x, u, h_sym], [interval]).map(n)

    opti = ca.Opti()
    X = opti.variable(nx, n + 1)
    U = opti.variable(2, n)
    T = opti.variable()
    opti.minimize(T + float(effort) * (T / n) * ca.sumsqr(U) if effort > 0 else T)
    opti.subject_to(X[:, 1:] == step(X[:, :-1], U, ca.repmat(T / n, 1, n)))
    opti.subject_to(X[:, 0] == ca.DM(np.r_[th_start, np.zeros(nx - 2)]))
    opti.subject_to(opti.bounded(0.0, ca.vec(X[:2, 1:]), math.pi))
    opti.subject_to(opti.bounded(-vlim, ca.vec(X[2:4, 1:]), vlim))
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
        opti.subject_to(X[:, n] == ca.DM(np.r_[th_target, np.zeros(nx - 2)]))

    # Guess: a smooth joint-space move to the target in duration_guess, no torque.
    s = np.linspace(0.0, 1.0, n + 1)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_guess
    delta = th_target - th_start
    x_guess = np.column_stack([th_start + np.outer(shape, delta), np.clip(np.outer(rate, delta), -vlim, vlim),
                               np.zeros((n + 1, nx - 4))])
    opti.set_initial(X, x_guess.T)
    opti.set_initial(U, 0.0)
    opti.set_initial(T, duration_guess)
    failure, stats, solve_s = solve_with_ipopt(opti, model, tol, max_iter)
    if failure is not None:
        return failure
    duration = float(opti.value(T))
    xs = np.array(opti.value(X)).T
    us = np.array(opti.value(U)).reshape(2, n).T

    # Re-simulate with the core's physical step under the same piecewise-constant commands.
    h = duration / n
    k = fine_steps(h, resim_dt)
    dt = h / k
    commands = np.ascontiguousarray(np.repeat(us, k, axis=0))
    unclipped = hp._replace(velocity_limit=math.inf)
    actuator = ActuatorParams(time_constant=float(time_constant),
                              activation_time_constant=float(activation_time_constant))
    states, actuator_states = simulate_commands(np.r_[th_start, 0.0, 0.0], commands, dt, unclipped, actuator, p,
                                                full=True)
    applied = actuator_states[:, :2]
    t = np.arange(n * k + 1) * dt
    traj = from_states(model, t, states, applied if lag else np.vstack([commands, commands[-1:]]), p)
    end_error = float(np.hypot(*(traj.hand[-1] - np.asarray(target, float))))
    outcome = task_core.trial_outcome(states[-1], float(target[0]), float(target[1]), hp, p)
    left_limits = bool(np.any(states[:, :2] < 0.0) or np.any(states[:, :2] > math.pi))
    node_states = np.column_stack([states, actuator_states])[::k, :nx]
    effort_integral = float(h * np.sum(us * us))
    traj.info = dict(
        time_s=duration, end=end, effort_weight=float(effort), time_constant=float(time_constant),
        activation_time_constant=float(activation_time_constant),
        effort=effort_integral, cost=duration + float(effort) * effort_integral,
        return_status=stats.get("return_status"), iterations=stats.get("iter_count"),
        solve_s=solve_s, intervals=n, substeps=substeps, tol=tol, resim_dt=dt,
        end_error_m=end_error, end_speed=float(traj.speed[-1]),
        end_outcome=task_core.OUTCOME_NAMES[outcome],
        node_error=float(np.max(np.abs(node_states - xs))),
        max_torque_ratio=float(np.max(np.abs(us) / tau_max)),
        max_joint_speed=float(np.max(np.abs(states[:, 2:]))),
        joint_range=[float(np.min(states[:, :2])), float(np.max(states[:, :2]))])
    end_rest = float(np.max(np.abs(states[-1, 2:])))
    if lag:
        end_rest = max(end_rest, float(np.max(np.abs(actuator_states[-1, :nx - 4]))))
    if left_limits:
        traj.status = "failed: re-simulated path leaves the joint limits 0..pi"
    elif end == "touch" and outcome != task_core.REACHED:
        traj.status = (f"failed: re-simulated end does not meet the reward condition "
                       f"(hand {end_error:.3f} m from target, speed {traj.speed[-1]:.3f} m/s)")
    elif end == "rest" and (end_error > end_tol or end_rest > rest_tol):
        traj.status = f"failed: re-simulated end misses by {end_error:.2e} m"
    return traj
