"""A plain-numpy implementation of one learning step: the test oracle for the
compiled ``handreach.core.learner.learning_step`` and the baseline of the
speed benchmark (benchmarks/learning_step.py).

This is the one place where the core is re-implemented on purpose, written a
different way so that the two can only agree if both are right:

- observe: the 25 visual cells as outer products of per-axis overlaps, the
  four localised variables from an array of field centres;
- network: dense matrix products over all 65 inputs plus a bias input
  (the core loops over the non-zero inputs only);
- arm: the equations of motion written directly in (theta1, theta2) as
  M(q) qdd = tau - b(q, qd), solved with ``np.linalg.solve`` inside a
  vectorised RK4 over the whole 4-vector (the core works in phi = -theta2
  and inverts the 2x2 matrix by hand).

Units: m, s, rad, N m. State (theta1, theta2, dtheta1, dtheta2); theta2 is the
elbow's clockwise flexion from link 1, tau2 acts in +theta2 (docs/readings.md).

Speed is not a goal here; clarity is.
"""
import numpy as np

from ..core import sensor as sensor_core
from ..core import task as task_core
from ..core.learner import GAIN, N_MAX, PRINTED

# The sensor's sizes are facts of the task, shared with the core; its formulas are written anew here.
N_CELLS = sensor_core.N_CELLS
CELL = sensor_core.CELL_SIZE       # m, side of a visual cell
OBJECT = sensor_core.OBJECT_SIZE   # m, side of the hand and target squares


class Memory:
    """What a learning step keeps of the step before it, for the TS update:
    the inputs, hidden and output activations, and the exploration noise."""

    def __init__(self):
        self.has_prev = False
        self.x = None
        self.hidden = None
        self.out = None
        self.rnd = None

    def clear(self):
        """Forget the previous step (call it at the start of every trial)."""
        self.has_prev = False


def sigmoid(u):
    """Sigmoid with range (-0.5, 0.5)."""
    return 1.0 / (1.0 + np.exp(-u)) - 0.5


# ---- observation ---------------------------------------------------------

def hand_position(q, p):
    """Hand (x, y) [m] from the joint angles."""
    th1, th2 = q[0], q[1]
    return (p.base_x + p.l1 * np.cos(th1) + p.l2 * np.cos(th1 - th2),
            p.base_y + p.l1 * np.sin(th1) + p.l2 * np.sin(th1 - th2))


def hand_velocity(state, p):
    """Hand velocity (vx, vy) [m/s] = J(q) qdot."""
    th1, th2 = state[0], state[1]
    l1, l2 = p.l1, p.l2
    jac = np.array([[-l1 * np.sin(th1) - l2 * np.sin(th1 - th2), l2 * np.sin(th1 - th2)],
                    [l1 * np.cos(th1) + l2 * np.cos(th1 - th2), -l2 * np.cos(th1 - th2)]])
    return jac @ state[2:4]


def visual(hand_xy, target_xy):
    """The 5 x 5 cells, [ix, iy] from the bottom-left: (hand area + target area) / cell area, clipped at 1."""
    lo = CELL * np.arange(N_CELLS)
    hi = CELL * np.arange(1, N_CELLS + 1)

    def cover(centre):
        return np.clip(np.minimum(hi, centre + OBJECT / 2) - np.maximum(lo, centre - OBJECT / 2), 0.0, None)

    area = (np.outer(cover(hand_xy[0]), cover(hand_xy[1]))
            + np.outer(cover(target_xy[0]), cover(target_xy[1])))
    return np.minimum(1.0, area / (CELL * CELL))


def localize(value, low, high, n, shape):
    """``n`` receptive fields with centres evenly spaced on [low, high]; ``value`` clipped to the range."""
    centres = np.linspace(low, high, n)
    spacing = (high - low) / (n - 1)
    d = (np.clip(value, low, high) - centres) / spacing
    if shape == sensor_core.TRIANGLE:
        return np.maximum(0.0, 1.0 - np.abs(d))
    return np.exp(-0.5 * d * d)


def observe(state, target_x, target_y, shape, p):
    """The 65 network inputs: 25 cells (flattened ix * 5 + iy), then theta1, theta2, dtheta1, dtheta2 localised."""
    hand = hand_position(state, p)
    a_lo, a_hi = sensor_core.ANGLE_LOW, sensor_core.ANGLE_HIGH
    v_lo, v_hi = sensor_core.VELOCITY_LOW, sensor_core.VELOCITY_HIGH
    n = sensor_core.N_LOCAL
    return np.concatenate([visual(hand, (target_x, target_y)).ravel(),
                           localize(state[0], a_lo, a_hi, n, shape),
                           localize(state[1], a_lo, a_hi, n, shape),
                           localize(state[2], v_lo, v_hi, n, shape),
                           localize(state[3], v_lo, v_hi, n, shape)])


# ---- network -------------------------------------------------------------

def forward(x, w_in, w_out):
    """(hidden, out) of the 3-layer network; the last weight row of each layer is the bias."""
    hidden = sigmoid(np.append(x, 1.0) @ w_in)
    return hidden, sigmoid(np.append(hidden, 1.0) @ w_out)


def backprop(x, hidden, out, target, lr, w_in, w_out):
    """One gradient step of rate ``lr`` on E = 0.5 |target - out|^2, in place.

    The sigmoid's derivative is (0.5 + y)(0.5 - y) = 0.25 - y^2.
    """
    d_out = (target - out) * (0.25 - out * out)
    d_hidden = (w_out[:-1] @ d_out) * (0.25 - hidden * hidden)
    w_out += lr * np.outer(np.append(hidden, 1.0), d_out)
    w_in += lr * np.outer(np.append(x, 1.0), d_hidden)


# ---- arm -----------------------------------------------------------------

def mass_matrix_and_bias(state, p):
    """M(q) and b(q, qd) of M qdd = tau - b, in (theta1, theta2).

    Lagrangian of two rods with inertias I_i about their joints, k = M2 l1 s2,
    written with theta2 clockwise (link 2 at angle theta1 - theta2):
      M = [[I1 + I2 + M2 l1^2 + 2k cos th2,  -(I2 + k cos th2)],
           [-(I2 + k cos th2),               I2              ]]
      b = [k sin th2 (dth2^2 - 2 dth1 dth2) + B1 dth1,
           k sin th2 dth1^2 + B2 dth2]
    """
    th2, w1, w2 = state[1], state[2], state[3]
    k = p.m2 * p.l1 * p.s2
    i1, i2 = p.i1, p.i2
    c, s = np.cos(th2), np.sin(th2)
    m = np.array([[i1 + i2 + p.m2 * p.l1 ** 2 + 2.0 * k * c, -(i2 + k * c)],
                  [-(i2 + k * c), i2]])
    b = np.array([k * s * (w2 * w2 - 2.0 * w1 * w2) + p.b1 * w1,
                  k * s * w1 * w1 + p.b2 * w2])
    return m, b


def derivative(state, tau, p):
    """d/dt (q, qd) = (qd, M^-1 (tau - b))."""
    m, b = mass_matrix_and_bias(state, p)
    return np.concatenate([state[2:4], np.linalg.solve(m, tau - b)])


def rk4(state, tau, dt, p):
    """One classical RK4 step under constant torque; no clipping."""
    k1 = derivative(state, tau, p)
    k2 = derivative(state + 0.5 * dt * k1, tau, p)
    k3 = derivative(state + 0.5 * dt * k2, tau, p)
    k4 = derivative(state + dt * k3, tau, p)
    return state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def outcome_of(state, target_x, target_y, hp, p):
    """PENALTY outside 0 <= theta_i <= pi; REACHED when touching and slower than the speed limit."""
    if np.any(state[:2] < 0.0) or np.any(state[:2] > np.pi):
        return task_core.PENALTY
    hand = np.array(hand_position(state, p))
    if np.all(np.abs(hand - (target_x, target_y)) < hp.touch_size):
        if np.linalg.norm(hand_velocity(state, p)) < hp.speed_limit:
            return task_core.REACHED
    return task_core.CONTINUE


# ---- one learning step ---------------------------------------------------

def learning_step(state, target_x, target_y, u1, u2, w_in, w_out, ls, params, p, memory):
    """One step of acting and learning, with the inputs and effects of
    ``core.learner.learning_step`` (``params`` a ``core.learner.Params``,
    ``memory`` a ``Memory`` in place of the core's buffers). ``state``, ``w_in``, ``w_out``, ``ls`` and ``memory`` are
    updated in place. Returns (outcome, exploration amplitude).

    1. observe s(t), forward: V(t), m(t);
    2. if a step came before in this trial, train it toward
         V_s(t-1) = V(t-1) - eta (dV_ideal - dV(t))              (eq. 5)
                    (clipped to [V_min, V_max] if ``clip_value_signal``)
         m_s(t-1) = m(t-1) + zeta rnd(t-1) dV(t)                  (eq. 6, 'printed')
                    (dV(t) - dV_ideal in place of dV(t) for 'td'),
       dV_ideal = (V_max - V_min) / N_max, dV(t) = V(t) - V(t-1);
       then the running gain g += gain_rate (dV / dV_ideal - g);
    3. A = clip(A_max (1 - g), A_min, A_max), rnd = A u^3 with u = 2 draw - 1;
       tau_i = tau_max_i 2 clip(m_i + rnd_i, -0.5, 0.5);
    4. RK4 for dt, joint velocities clipped to +-velocity_limit;
    5. at a reward (penalty) train this step toward V = V_max (V_min) and
       m + zeta rnd (final - V(t)) (minus dV_ideal for 'td'); the trial ends.
    """
    tp, lp = params.task, params.learner
    x = observe(state, target_x, target_y, tp.sensor.localization, p)
    hidden, out = forward(x, w_in, w_out)
    dv_ideal = (tp.value_max - tp.value_min) / ls[N_MAX]

    def actor_signal(dv):
        return dv if lp.actor_rule == PRINTED else dv - dv_ideal

    if memory.has_prev:
        dv = out[0] - memory.out[0]
        critic = memory.out[0] - lp.eta * (dv_ideal - dv)
        if lp.clip_value_signal:
            critic = float(np.clip(critic, tp.value_min, tp.value_max))
        target = np.concatenate([[critic], memory.out[1:] + lp.zeta * actor_signal(dv) * memory.rnd])
        backprop(memory.x, memory.hidden, memory.out, target, lp.learning_rate, w_in, w_out)
        ls[GAIN] += lp.gain_rate * (dv / dv_ideal - ls[GAIN])

    amplitude = float(np.clip(lp.amplitude_max * (1.0 - ls[GAIN]), lp.amplitude_min, lp.amplitude_max))
    rnd = amplitude * (2.0 * np.array([u1, u2]) - 1.0) ** 3
    tau = np.array([p.tau_max1, p.tau_max2]) * 2.0 * np.clip(out[1:] + rnd, -0.5, 0.5)
    new = rk4(state, tau, tp.dt, p)
    new[2:4] = np.clip(new[2:4], -tp.velocity_limit, tp.velocity_limit)
    state[:] = new
    outcome = outcome_of(state, target_x, target_y, tp, p)

    if outcome != task_core.CONTINUE:
        final = tp.value_max if outcome == task_core.REACHED else tp.value_min
        target = np.concatenate([[final], out[1:] + lp.zeta * actor_signal(final - out[0]) * rnd])
        backprop(x, hidden, out, target, lp.learning_rate, w_in, w_out)
        memory.has_prev = False
    else:
        memory.has_prev = True
        memory.x, memory.hidden, memory.out, memory.rnd = x, hidden, out, rnd
    return outcome, amplitude

