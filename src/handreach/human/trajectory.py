"""What every model returns, and the core-based tools they share: simulation
of a torque history with the core's RK4, and inverse dynamics.

A model that fails (no convergence, an infeasible pair, a re-simulation that
misses the target) returns a ``Trajectory`` whose ``status`` says why; its
arrays are empty, or kept for diagnosis when the re-simulation missed, and the
comparison takes no number from a trajectory whose status is not 'ok'.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import time

import numpy as np

from ..model.arm import hand_kinematics
from ..core import arm as arm_core
from ..core import task as task_core
from ..core.compile import compiled

OK = "ok"


@dataclass
class Trajectory:
    """One model reach. Arrays have one row per sample time ``t`` [s]."""
    model: str                  # 'minimum_jerk', 'minimum_torque_change', 'minimum_time', ...
    status: str                 # 'ok', or the reason there is no trajectory
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))            # (n,) s
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (n, 4) rad, rad/s
    hand: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))    # (n, 2) m
    hand_velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (n, 2) m/s
    torques: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (n, 2) N m at t (last row repeats)
    info: dict = field(default_factory=dict)  # solver and check numbers (JSON-ready)

    @property
    def ok(self) -> bool:
        return self.status == OK

    @property
    def speed(self) -> np.ndarray:
        """Tangential hand speed [m/s]."""
        return np.hypot(self.hand_velocity[:, 0], self.hand_velocity[:, 1])

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else float("nan")

    @property
    def dt(self) -> float:
        """Sample step [s] (the samples are evenly spaced)."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")


def failed(model: str, reason: str, **info) -> Trajectory:
    return Trajectory(model=model, status=reason, info=dict(info))


INFEASIBLE_STATUSES = ("Infeasible_Problem_Detected", "Restoration_Failed")


def solver_failure(model, stats, solve_s) -> Trajectory:
    """The failed Trajectory for an IPOPT run that did not succeed, named by its return status."""
    status = stats.get("return_status", "solver error")
    kind = "infeasible" if status in INFEASIBLE_STATUSES else "no convergence"
    return failed(model, f"{kind} (IPOPT: {status})", return_status=status,
                  iterations=stats.get("iter_count"), solve_s=solve_s)


def solve_with_ipopt(opti, model, tol, max_iter):
    """Run IPOPT on a CasADi Opti problem, quietly.

    Returns (failure, stats, solve_s): ``failure`` is the failed Trajectory named by
    IPOPT's status when it did not succeed, else None.
    """
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "tol": tol, "max_iter": int(max_iter)})
    t0 = time.perf_counter()
    try:
        opti.solve()
    except RuntimeError:
        solve_s = time.perf_counter() - t0
        return solver_failure(model, opti.stats(), solve_s), opti.stats(), solve_s
    return None, opti.stats(), time.perf_counter() - t0


def from_states(model, t, states, torques, p, info=None) -> Trajectory:
    """A Trajectory with hand position and velocity from the core's kinematics."""
    hand, vel = hand_kinematics(states, p)
    return Trajectory(model=model, status=OK, t=np.asarray(t, float), states=np.asarray(states, float),
                      hand=hand, hand_velocity=vel, torques=np.asarray(torques, float), info=dict(info or {}))


@compiled
def simulate_torques(state0, torques, dt, p):
    """States (n+1, 4) of the bare arm (core RK4, no clipping) under torques (n, 2),
    each held for one step ``dt`` [s]."""
    n = torques.shape[0]
    states = np.empty((n + 1, 4))
    for j in range(4):      # element by element: a slice assignment compiles numba's shape-mismatch message
        states[0, j] = state0[j]
    out = np.empty(4)
    for k in range(n):
        arm_core.rk4_step(states[k], torques[k, 0], torques[k, 1], dt, p, out)
        for j in range(4):
            states[k + 1, j] = out[j]
    return states


@compiled
def simulate_commands(state0, commands, dt, hp, ap, p, full=False):
    """States (n+1, 4) and applied torques (n+1, 2) of the arm driven by the task's own
    physical step (``core.task.actuate``: the actuator lag ``ap`` when its time constant
    is > 0, then RK4 and the velocity clip at ``hp.velocity_limit``) under torque
    commands (n, 2), each held for one step ``dt`` [s], from rest with no applied torque
    (as a trial starts). Without a lag the command acts directly and the applied
    torques returned stay 0. ``full``: the whole actuator state (n+1, N_ACTUATOR),
    torques then activations, instead of the torques."""
    n = commands.shape[0]
    states = np.empty((n + 1, 4))
    width = task_core.N_ACTUATOR if full else 2
    applied_hist = np.empty((n + 1, width))
    state = state0.copy()
    applied = np.zeros(task_core.N_APPLIED)
    scratch = np.empty(4)
    for j in range(4):      # element by element: a slice assignment compiles numba's shape-mismatch message
        states[0, j] = state[j]
    for j in range(width):
        applied_hist[0, j] = applied[j]
    for k in range(n):
        task_core.actuate(state, commands[k, 0], commands[k, 1], dt, hp, ap, p, applied, scratch)
        for j in range(4):
            states[k + 1, j] = state[j]
        for j in range(width):
            applied_hist[k + 1, j] = applied[j]
    return states, applied_hist


def fine_steps(interval, max_dt):
    """Sub-steps per solver interval so that the re-simulation step is at most ``max_dt``."""
    return max(1, int(math.ceil(interval / max_dt - 1e-9)))


def inverse_dynamics(states, accelerations, p):
    """Torques (n, 2) [N m] that give ``accelerations`` (n, 2) [rad/s^2] at ``states`` (n, 4).

    The core's forward dynamics are affine in the torque, a(tau) = a(0) + M^-1 tau,
    so M^-1 is read off the core with unit torques and inverted: no second copy
    of the equations of motion.
    """
    taus = np.empty((len(states), 2))
    for i, (s, acc) in enumerate(zip(states, accelerations)):
        a0 = np.array(arm_core.accelerations(s[1], s[2], s[3], 0.0, 0.0, p))
        m_inv = np.column_stack([np.array(arm_core.accelerations(s[1], s[2], s[3], 1.0, 0.0, p)) - a0,
                                 np.array(arm_core.accelerations(s[1], s[2], s[3], 0.0, 1.0, p)) - a0])
        taus[i] = np.linalg.solve(m_inv, np.asarray(acc) - a0)
    return taus


def torque_change_cost(t, torques) -> float:
    """Uno et al.'s cost, integral of |dtau/dt|^2 dt [N^2 m^2 / s], from sampled torques
    (second-order finite differences, trapezoidal rule)."""
    t = np.asarray(t, float)
    rate = np.gradient(np.asarray(torques, float), t, axis=0, edge_order=2)
    return float(np.trapezoid(np.sum(rate * rate, axis=1), t))


def resample(traj, step):
    """(t, hand, speed) of a trajectory on a uniform grid from 0 to its end, at the
    step nearest ``step`` [s] that divides its duration (at least 2 intervals), by
    linear interpolation: a model measured at the evaluation's sampling, both ends kept."""
    n = max(2, int(round(traj.duration / step)))
    t = np.linspace(0.0, traj.duration, n + 1)
    hand = np.column_stack([np.interp(t, traj.t, traj.hand[:, i]) for i in range(2)])
    return t, hand, np.interp(t, traj.t, traj.speed)
