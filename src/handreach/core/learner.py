"""Temporal-Smoothing actor-critic learning with the Adaptive Slope Method
(paper §2.3), one network for both roles, and the trial loop with its
curriculum of start ranges.

Settings come as one ``Params`` record of named groups (``Config.params``):
``task`` (``core.task.TaskParams``), ``learner``, ``curriculum`` and the
variants' groups, each the record of its config section made from the section
itself (``handreach.config.core_record``), field for field and under the
config's names: a new setting is a config field, read here as ``lp.name``.

Learner state ``ls`` (float64 array; its slots named by ``LEARNER_STATE_NAMES``, indexed by
the constants below) holds everything besides
the weights and the random state that a resumed run needs:
  N_MAX        N_max of eq. (4), in steps
  GAIN         running mean of the relative gain dV / dV_ideal
  RADIUS       current half-width of the start range around the target [m]
  RETRY        1 when the next trial repeats a timed-out one with its target pulled in
  START_X, START_Y, TARGET_X, TARGET_Y   the last trial's start and target [m]
  CUR_TRIALS, CUR_SUCCESS                fresh trials and successes toward the next curriculum decision
  TRIALS, STEPS                          totals so far

Block statistics ``stats`` (float64, named by ``STATS_NAMES``, reset by the caller per block of trials):
  S_TRIALS, S_REACHED, S_PENALTY, S_TIMEOUT, S_STEPS, S_REACH_STEPS, S_AMPLITUDE
"""
from typing import NamedTuple

import numpy as np
from .compile import compiled, compiled_inline, kernel, kernel_inline

from . import arm as arm_core
from . import network
from . import rng as rng_core
from . import sensor
from .task import (CONTINUE, N_APPLIED, PENALTY, REACHED, TIMEOUT, TaskParams, clock_fraction, held_fraction,
                   motion_to_torque, pays_cost, plant_step, sample_start, sample_target, start_reach)

# The names of the learner state's slots, in order: the checkpoint saves each by its name.
LEARNER_STATE_NAMES = ("n_max", "gain", "radius", "retry", "start_x", "start_y", "target_x", "target_y",
                       "block_trials", "block_successes", "trials", "steps")
(N_MAX, GAIN, RADIUS, RETRY, START_X, START_Y, TARGET_X, TARGET_Y,
 CUR_TRIALS, CUR_SUCCESS, TRIALS, STEPS) = range(len(LEARNER_STATE_NAMES))
N_LEARNER_STATE = len(LEARNER_STATE_NAMES)

# The names of the block statistics, in order (saved by name as the learner state is).
STATS_NAMES = ("trials", "reached", "penalty", "timeout", "steps", "reach_steps", "amplitude")
(S_TRIALS, S_REACHED, S_PENALTY, S_TIMEOUT, S_STEPS, S_REACH_STEPS, S_AMPLITUDE) = range(len(STATS_NAMES))
N_STATS = len(STATS_NAMES)

# Indices into LearnerBuffers.flags: a previous step to train, its count of active inputs,
# and the steps taken since the trial's start (the clock input's count, task.clock_seen).
HAS_PREV, N_ACTIVE_PREV, TRIAL_STEP = 0, 1, 2
N_FLAGS = 3

# run_trials status codes.
RUN_OK, RUN_NO_START, RUN_WRONG_INPUTS = 0, 1, 2

# Codes of a choice of strings: its index in the config's choices (learner.actor_rule, critic.rule).
PRINTED, TD_ERROR = 0, 1   # actor rules: m_s = m + zeta rnd dV  |  m + zeta rnd (dV - dV_ideal)
TS, TD0 = 0, 1             # critics: Temporal Smoothing (the paper) | TD(0) with discount gamma
HOLD_TS, HOLD_NONE, HOLD_TD0 = 0, 1, 2   # stopping.hold_learning: as every step | no update | TD(0)


class Params(NamedTuple):
    """Every setting of a learning run, by group: the [task] record, and the records
    ``handreach.config`` makes from its sections (``LearnerParams``, ...)."""
    task: TaskParams
    learner: tuple               # [learner]: learning_rate, eta, zeta, beta, actor_rule (PRINTED or TD_ERROR), ...
    curriculum: tuple            # [curriculum]
    critic: tuple                # [critic]: rule (TS or TD0), gamma, adaptive_slope
    effort: tuple                # [effort]
    actuator: tuple              # [actuator]
    noise: tuple                 # [noise]
    stopping: tuple              # [stopping], and dwell_steps: stopping.dwell in steps of dt (0 = off)


class LearnerBuffers(NamedTuple):
    """Scratch arrays of one learner: this step's pass and the previous step's,
    kept for the Temporal-Smoothing update of the previous step."""
    x: np.ndarray                # network inputs at s(t), valid at the indices in ``active`` only
    active: np.ndarray           # indices of the non-zero inputs (int64), ascending
    hidden: np.ndarray           # hidden activations
    out: np.ndarray              # (V, m1, m2)
    x_prev: np.ndarray           # the same at s(t - 1) (valid at ``active_prev``)
    active_prev: np.ndarray
    hidden_prev: np.ndarray
    out_prev: np.ndarray
    rnd: np.ndarray              # exploration noise added at t (2)
    rnd_prev: np.ndarray         # and at t - 1
    delta_hidden: np.ndarray     # back-propagation scratch
    target: np.ndarray           # training targets (3)
    scratch: np.ndarray          # RK4 output (4)
    flags: np.ndarray            # int64: [HAS_PREV, N_ACTIVE_PREV, TRIAL_STEP]
    hand: np.ndarray             # (theta1, theta2, hand x, hand y) of the last state integrated, so
                                 # the next step does not compute the same hand position again
    applied: np.ndarray          # the actuator's state, its torques on the joints [N m] first (0 at a trial start)
    cost_prev: np.ndarray        # (1,) effort cost of the previous step's command
    dwell: np.ndarray            # (1,) int64, steps touching at rest so far ([stopping])
    state: np.ndarray            # (4,) the arm's state in ``trials``
    rng_before: np.ndarray       # (4,) uint64, the random state before a trial's draws


def initial_learner_state(n_max_start, radius_start):
    ls = np.zeros(N_LEARNER_STATE)
    ls[N_MAX] = n_max_start
    ls[RADIUS] = radius_start
    return ls


@compiled
def make_buffers(n_inputs, n_hidden):
    """Zeroed ``LearnerBuffers`` for a network of ``n_inputs`` and ``n_hidden``."""
    return LearnerBuffers(np.zeros(n_inputs), np.zeros(n_inputs, np.int64), np.zeros(n_hidden),
                          np.zeros(network.N_OUTPUTS),
                          np.zeros(n_inputs), np.zeros(n_inputs, np.int64), np.zeros(n_hidden),
                          np.zeros(network.N_OUTPUTS),
                          np.zeros(2), np.zeros(2), np.zeros(n_hidden), np.zeros(network.N_OUTPUTS),
                          np.zeros(4), np.zeros(N_FLAGS, np.int64), np.full(4, np.nan),
                          np.zeros(N_APPLIED), np.zeros(1), np.zeros(1, np.int64), np.zeros(4), np.zeros(4, np.uint64))


@compiled_inline
def start_trial(buf):
    """Forget the previous trial: no step to train, the actuator at rest, no dwell, the clock at 0."""
    buf.flags[HAS_PREV] = 0
    buf.flags[TRIAL_STEP] = 0
    start_reach(buf.applied, buf.dwell)


@compiled_inline
def exploration_amplitude(gain, lp):
    """A = clip(A_max (1 - gain), A_min, A_max): large while the value does not
    rise as it should (gain << 1), small once it rises at the ideal slope.
    ``lp`` is a ``LearnerParams``."""
    return min(lp.amplitude_max, max(lp.amplitude_min, lp.amplitude_max * (1.0 - gain)))


@compiled_inline
def _actor_signal(dv, dv_ideal, rule):
    if rule == PRINTED:
        return dv
    return dv - dv_ideal


@kernel_inline
def learning_step(state, target_x, target_y, u1, u2, w_in, w_out, ls, params, p, buf, rng):
    """One step of acting and learning; ``u1``, ``u2`` are uniform [0, 1) draws for
    the exploration, ``params`` a ``Params``, ``p`` the ``arm.ArmParams``, ``buf``
    the ``LearnerBuffers``; ``rng`` (xoshiro state) gives the motor noise, if any.

    Observe and evaluate the network at s(t); train the previous step toward the
    critic's and actor's targets; act with m + rnd; integrate; at a reward or
    penalty train this step toward the final value. Returns (outcome, amplitude).

    Critic targets for the previous step (V = V(t), V_p = V(t-1), c_p = effort
    cost of the previous step's command, 0 without [effort]):
      TS (eq. 5):  V_p - eta (dV_ideal - (V - V_p - c_p)),   actor signal V - V_p - c_p
                   (minus dV_ideal with actor_rule 'td');
      TD(0):       V_p + eta delta, delta = gamma V - c_p - V_p (eta = 1: the TD
                   target gamma V - c_p);                        actor signal delta.
    From a hold state to the next ([stopping] dwell), stopping.hold_learning may skip
    the update ('none') or use TD(0) ('td0'). From trial learner.fixed_amplitude_from on,
    the exploration amplitude is learner.amplitude_min.
    At the end of a trial (c = this step's cost): target final - c, actor signal
    final - c - V (TS 'td': minus dV_ideal). Critic targets are clipped to
    [V_min, V_max] with clip_value_signal.
    """
    tp, lp, cr, ef, sp = params.task, params.learner, params.critic, params.effort, params.stopping
    x, active, out, out_p, target, flags = buf.x, buf.active, buf.out, buf.out_prev, buf.target, buf.flags
    hand = buf.hand
    if state[0] == hand[0] and state[1] == hand[1]:
        hx, hy = hand[2], hand[3]
    else:
        hx, hy = arm_core.hand_position(state[0], state[1], p)
    n_active = sensor.encode_active(state, hx, hy, target_x, target_y, tp.sensor, x, active, buf.applied,
                                    held_fraction(buf.dwell, sp), clock_fraction(flags[TRIAL_STEP], tp.dt, tp))
    network.forward_active(x, active, n_active, w_in, w_out, buf.hidden, out)
    dv_ideal = (tp.value_max - tp.value_min) / ls[N_MAX]
    with_cost = pays_cost(ef)

    # A step from one hold state to the next ([stopping] dwell counting at both; the dwell
    # count includes this state): trained as every step, not at all, or by TD(0).
    rule = cr.rule
    learn = flags[HAS_PREV] != 0
    if learn and sp.hold_learning != HOLD_TS and buf.dwell[0] >= 2:
        if sp.hold_learning == HOLD_NONE:
            learn = False
        else:
            rule = TD0
    if learn:
        dv = out[0] - out_p[0]
        if with_cost:
            dv -= buf.cost_prev[0]
        if rule == TS:
            target[0] = out_p[0] - lp.eta * (dv_ideal - dv)
            a = lp.zeta * _actor_signal(dv, dv_ideal, lp.actor_rule)
        else:
            delta = cr.gamma * out[0] - out_p[0]
            if with_cost:
                delta -= buf.cost_prev[0]
            target[0] = out_p[0] + lp.eta * delta
            a = lp.zeta * delta
        # V_max and V_min are the limits of the value (§2.3): the training signal stays
        # inside them, or a flat value curve would be pushed down into the sigmoid's
        # saturation, where neither critic nor actor can learn any more.
        if lp.clip_value_signal:
            target[0] = min(tp.value_max, max(tp.value_min, target[0]))
        target[1] = out_p[1] + a * buf.rnd_prev[0]
        target[2] = out_p[2] + a * buf.rnd_prev[1]
        network.backprop(buf.x_prev, buf.active_prev, flags[N_ACTIVE_PREV], buf.hidden_prev, out_p, target,
                         lp.learning_rate, w_in, w_out, buf.delta_hidden)
        ls[GAIN] += lp.gain_rate * (dv / dv_ideal - ls[GAIN])

    if lp.fixed_amplitude_from > 0 and ls[TRIALS] >= lp.fixed_amplitude_from:
        amplitude = lp.amplitude_min   # the schedule: exploration no longer follows the gain
    else:
        amplitude = exploration_amplitude(ls[GAIN], lp)
    rnd = buf.rnd
    c1 = 2.0 * u1 - 1.0
    c2 = 2.0 * u2 - 1.0
    rnd[0] = amplitude * c1 * c1 * c1
    rnd[1] = amplitude * c2 * c2 * c2
    tau1 = motion_to_torque(out[1], rnd[0], p.tau_max1)
    tau2 = motion_to_torque(out[2], rnd[1], p.tau_max2)
    mean1, mean2 = motion_to_torque(out[1], 0.0, p.tau_max1), motion_to_torque(out[2], 0.0, p.tau_max2)
    outcome, cost, hx, hy = plant_step(state, tau1, tau2, tp.dt, target_x, target_y, params, p, buf.applied,
                                       buf.dwell, buf.scratch, rng, True, ls[TRIALS], mean1, mean2)
    hand[0], hand[1], hand[2], hand[3] = state[0], state[1], hx, hy
    flags[TRIAL_STEP] += 1

    if outcome != CONTINUE:
        final = tp.value_max if outcome == REACHED else tp.value_min
        if with_cost:
            final_signal = final - cost - out[0]
            target[0] = final - cost
            if lp.clip_value_signal:
                target[0] = min(tp.value_max, max(tp.value_min, target[0]))
        else:
            final_signal = final - out[0]
            target[0] = final
        if cr.rule == TS:
            a = lp.zeta * _actor_signal(final_signal, dv_ideal, lp.actor_rule)
        else:
            a = lp.zeta * final_signal
        target[1] = out[1] + a * rnd[0]
        target[2] = out[2] + a * rnd[1]
        network.backprop(x, active, n_active, buf.hidden, out, target,
                         lp.learning_rate, w_in, w_out, buf.delta_hidden)
        flags[HAS_PREV] = 0
    else:
        x_p, active_p = buf.x_prev, buf.active_prev
        for a_i in range(n_active):     # only the listed inputs are ever read
            i = active[a_i]
            active_p[a_i] = i
            x_p[i] = x[i]
        hidden, hidden_p = buf.hidden, buf.hidden_prev
        for j in range(hidden.shape[0]):    # element loops: no slice views or shape checks per step
            hidden_p[j] = hidden[j]
        out_p[0], out_p[1], out_p[2] = out[0], out[1], out[2]
        buf.rnd_prev[0], buf.rnd_prev[1] = rnd[0], rnd[1]
        buf.cost_prev[0] = cost
        flags[N_ACTIVE_PREV] = n_active
        flags[HAS_PREV] = 1
    return outcome, amplitude


@compiled
def call_learning_step(state, target_x, target_y, u1, u2, w_in, w_out, ls, params, p, buf, rng):
    """``learning_step`` called from Python (it has no CPython wrapper: ``compile.kernel_inline``)."""
    return learning_step(state, target_x, target_y, u1, u2, w_in, w_out, ls, params, p, buf, rng)


@compiled_inline
def choose_trial(ls, rng, params, p):
    """Set START_*/TARGET_* for the next trial; returns False, leaving ``ls``
    unchanged, when ``task.sample_start`` found no valid start.

    After a timeout the same start is tried again with the target moved a
    fraction ``target_pull`` of the way toward it (kept in the target range);
    otherwise a fresh target and a start in the current range around it.
    """
    tp, pull = params.task, params.curriculum.target_pull
    if ls[RETRY] == 1.0:
        tx = ls[TARGET_X] + pull * (ls[START_X] - ls[TARGET_X])
        ty = ls[TARGET_Y] + pull * (ls[START_Y] - ls[TARGET_Y])
        ls[TARGET_X] = min(tp.target_high, max(tp.target_low, tx))
        ls[TARGET_Y] = min(tp.target_high, max(tp.target_low, ty))
        return True
    tx, ty = sample_target(rng, tp)
    sx, sy, found = sample_start(tx, ty, ls[RADIUS], rng, tp, p)
    if not found:
        return False
    ls[TARGET_X], ls[TARGET_Y] = tx, ty
    ls[START_X], ls[START_Y] = sx, sy
    return True


@compiled_inline
def finish_trial(outcome, steps, ls, params):
    """Eq. (4) on success (unless critic.adaptive_slope is off), the retry rule,
    and the curriculum of start ranges."""
    cp = params.curriculum
    fresh = ls[RETRY] == 0.0
    if outcome == REACHED and params.critic.adaptive_slope:
        decayed = params.learner.beta * ls[N_MAX]
        ls[N_MAX] = steps if steps > decayed else decayed
    ls[RETRY] = 1.0 if outcome == TIMEOUT else 0.0
    if fresh:
        ls[CUR_TRIALS] += 1.0
        if outcome == REACHED:
            ls[CUR_SUCCESS] += 1.0
        if ls[CUR_TRIALS] >= cp.block:
            if ls[CUR_SUCCESS] >= cp.threshold * ls[CUR_TRIALS]:
                ls[RADIUS] = min(cp.radius_max, ls[RADIUS] * cp.radius_growth)
            ls[CUR_TRIALS] = 0.0
            ls[CUR_SUCCESS] = 0.0
    ls[TRIALS] += 1.0
    ls[STEPS] += steps


@compiled_inline
def trial_steps(state, w_in, w_out, ls, rng, params, p, buf, stats):
    """The learning steps of one trial from ``state`` toward the target in ``ls``,
    until an outcome or ``task.max_steps``; adds the exploration amplitudes to
    ``stats``. Returns (outcome, steps)."""
    for step in range(params.task.max_steps):
        u1 = rng_core.uniform(rng)
        u2 = rng_core.uniform(rng)
        result, amplitude = learning_step(state, ls[TARGET_X], ls[TARGET_Y], u1, u2,
                                          w_in, w_out, ls, params, p, buf, rng)
        stats[S_AMPLITUDE] += amplitude
        if result != CONTINUE:
            return result, step + 1
    return TIMEOUT, params.task.max_steps


@kernel
def trials(n_trials, w_in, w_out, ls, rng, params, p, stats, buf):
    """``run_trials`` with its scratch ``buf`` (``make_buffers``) given: the learner's hot
    loop, a ``kernel``, so that the arrays it hands around cost no reference counting.

    Called from Python (``run_trials``), not from compiled code: numba links a callee's
    machine code into its caller and optimises and emits it again there, so a compiled
    caller would compile the whole learning step a second time on a cold start."""
    if w_in.shape[0] - 1 != sensor.n_inputs(params.task.sensor):
        return RUN_WRONG_INPUTS
    state = buf.state
    rng_before = buf.rng_before
    for _ in range(n_trials):
        for k in range(4):
            rng_before[k] = rng[k]
        if not choose_trial(ls, rng, params, p):
            for k in range(4):
                rng[k] = rng_before[k]     # the failed draws leave no trace
            return RUN_NO_START
        th1, th2 = arm_core.joint_angles(ls[START_X], ls[START_Y], p)
        state[0], state[1], state[2], state[3] = th1, th2, 0.0, 0.0
        start_trial(buf)
        outcome, steps = trial_steps(state, w_in, w_out, ls, rng, params, p, buf, stats)
        finish_trial(outcome, steps, ls, params)
        stats[S_TRIALS] += 1.0
        stats[S_STEPS] += steps
        if outcome == REACHED:
            stats[S_REACHED] += 1.0
            stats[S_REACH_STEPS] += steps
        elif outcome == PENALTY:
            stats[S_PENALTY] += 1.0
        else:
            stats[S_TIMEOUT] += 1.0
    return RUN_OK


def run_trials(n_trials, w_in, w_out, ls, rng, params, p, stats):
    """Learn for ``n_trials`` trials, updating weights, ``ls``, ``rng`` and ``stats`` in place
    (``params``: ``Params``; ``p``: ``arm.ArmParams``).

    Returns a status: ``RUN_OK`` (0) after all ``n_trials`` trials, or
    ``RUN_NO_START`` (1) when the start sampler gave up (``task.sample_start``:
    no valid start around the drawn target within the current start radius
    ``ls[RADIUS]``). It then stops before that trial, with the weights, ``ls``,
    ``rng`` and ``stats`` exactly as after the last whole trial (``ls[TRIALS]``
    counts the trials done), so the caller can report and save a consistent state.
    ``RUN_WRONG_INPUTS`` (2), before any trial, when the network's inputs
    (``w_in.shape[0] - 1``) are not the sensor's (``sensor.n_inputs``, i.e.
    ``Config.n_inputs``).
    """
    # The buffers made by numpy (``make_buffers``'s Python body, the same arrays): the
    # command compiles no array constructors for them.
    buf = make_buffers.py_func(w_in.shape[0] - 1, w_in.shape[1])
    return trials(n_trials, w_in, w_out, ls, rng, params, p, stats, buf)
