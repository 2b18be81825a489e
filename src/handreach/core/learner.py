"""Temporal-Smoothing actor-critic learning with the Adaptive Slope Method
(paper §2.3), one network for both roles, and the trial loop with its
curriculum of start ranges.

Learner state ``ls`` (float64 array, indices below) holds everything besides
the weights and the random state that a resumed run needs:
  N_MAX        N_max of eq. (4), in steps
  GAIN         running mean of the relative gain dV / dV_ideal
  RADIUS       current half-width of the start range around the target [m]
  RETRY        1 when the next trial repeats a timed-out one with its target pulled in
  START_X, START_Y, TARGET_X, TARGET_Y   the last trial's start and target [m]
  CUR_TRIALS, CUR_SUCCESS                fresh trials and successes toward the next curriculum decision
  TRIALS, STEPS                          totals so far

Block statistics ``stats`` (float64, reset by the caller per block of trials):
  S_TRIALS, S_REACHED, S_PENALTY, S_TIMEOUT, S_STEPS, S_REACH_STEPS, S_AMPLITUDE
"""
import numpy as np
from numba import njit

from . import arm as arm_core
from . import network
from . import rng as rng_core
from . import sensor
from .task import (CONTINUE, PENALTY, PRINTED, REACHED, TIMEOUT, advance,
                   motion_to_torque, sample_start, sample_target, trial_outcome)

(N_MAX, GAIN, RADIUS, RETRY, START_X, START_Y, TARGET_X, TARGET_Y,
 CUR_TRIALS, CUR_SUCCESS, TRIALS, STEPS) = range(12)
N_LEARNER_STATE = 12

(S_TRIALS, S_REACHED, S_PENALTY, S_TIMEOUT, S_STEPS, S_REACH_STEPS, S_AMPLITUDE) = range(7)
N_STATS = 7

HAS_PREV, N_ACTIVE_PREV = 0, 1


def initial_learner_state(n_max_start, radius_start):
    ls = np.zeros(N_LEARNER_STATE)
    ls[N_MAX] = n_max_start
    ls[RADIUS] = radius_start
    return ls


@njit(cache=True)
def make_buffers(n_inputs, n_hidden):
    """Scratch arrays for one learner: this step's and the previous step's pass."""
    return (np.zeros(n_inputs), np.zeros(n_inputs, np.int64), np.zeros(n_hidden),
            np.zeros(network.N_OUTPUTS),
            np.zeros(n_inputs), np.zeros(n_inputs, np.int64), np.zeros(n_hidden),
            np.zeros(network.N_OUTPUTS),
            np.zeros(2), np.zeros(2), np.zeros(n_hidden), np.zeros(network.N_OUTPUTS),
            np.zeros(4), np.zeros(2, np.int64))


@njit(cache=True)
def exploration_amplitude(gain, hp):
    """A = clip(A_max (1 - gain), A_min, A_max): large while the value does not
    rise as it should (gain << 1), small once it rises at the ideal slope."""
    return min(hp.amplitude_max, max(hp.amplitude_min, hp.amplitude_max * (1.0 - gain)))


@njit(cache=True)
def _actor_signal(dv, dv_ideal, rule):
    if rule == PRINTED:
        return dv
    return dv - dv_ideal


@njit(cache=True)
def learning_step(state, target_x, target_y, u1, u2, w_in, w_out, ls, hp, p, buf):
    """One step of acting and learning; ``u1``, ``u2`` are uniform [0, 1) draws.

    Observe and evaluate the network at s(t); train the previous step toward the
    TS targets (eq. 5, 6); act with m + rnd; integrate; at a reward or penalty
    train this step toward +-0.4. Returns (outcome, exploration amplitude).
    """
    (x, active, hidden, out, x_p, active_p, hidden_p, out_p,
     rnd, rnd_p, delta_h, target, scratch, flags) = buf
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    sensor.encode_inputs(state, hx, hy, target_x, target_y, hp.localization, x)
    n_active = network.forward(x, w_in, w_out, active, hidden, out)
    dv_ideal = (hp.value_max - hp.value_min) / ls[N_MAX]

    if flags[HAS_PREV]:
        dv = out[0] - out_p[0]
        # V_max and V_min are the limits of the value (§2.3): the training signal stays
        # inside them, or a flat value curve would be pushed down into the sigmoid's
        # saturation, where neither critic nor actor can learn any more.
        target[0] = out_p[0] - hp.eta * (dv_ideal - dv)
        if hp.clip_value_signal:
            target[0] = min(hp.value_max, max(hp.value_min, target[0]))
        a = hp.zeta * _actor_signal(dv, dv_ideal, hp.actor_rule)
        target[1] = out_p[1] + a * rnd_p[0]
        target[2] = out_p[2] + a * rnd_p[1]
        network.backprop(x_p, active_p, flags[N_ACTIVE_PREV], hidden_p, out_p, target,
                         hp.learning_rate, w_in, w_out, delta_h)
        ls[GAIN] += hp.gain_rate * (dv / dv_ideal - ls[GAIN])

    amplitude = exploration_amplitude(ls[GAIN], hp)
    c1 = 2.0 * u1 - 1.0
    c2 = 2.0 * u2 - 1.0
    rnd[0] = amplitude * c1 * c1 * c1
    rnd[1] = amplitude * c2 * c2 * c2
    tau1 = motion_to_torque(out[1], rnd[0], p[arm_core.TAU_MAX1])
    tau2 = motion_to_torque(out[2], rnd[1], p[arm_core.TAU_MAX2])
    advance(state, tau1, tau2, hp.dt, hp.velocity_limit, p, scratch)
    outcome = trial_outcome(state, target_x, target_y, hp, p)

    if outcome != CONTINUE:
        final = hp.value_max if outcome == REACHED else hp.value_min
        a = hp.zeta * _actor_signal(final - out[0], dv_ideal, hp.actor_rule)
        target[0] = final
        target[1] = out[1] + a * rnd[0]
        target[2] = out[2] + a * rnd[1]
        network.backprop(x, active, n_active, hidden, out, target,
                         hp.learning_rate, w_in, w_out, delta_h)
        flags[HAS_PREV] = 0
    else:
        x_p[:] = x
        active_p[:n_active] = active[:n_active]
        hidden_p[:] = hidden
        out_p[:] = out
        rnd_p[:] = rnd
        flags[N_ACTIVE_PREV] = n_active
        flags[HAS_PREV] = 1
    return outcome, amplitude


@njit(cache=True)
def choose_trial(ls, rng, hp, p):
    """Set START_*/TARGET_* for the next trial.

    After a timeout the same start is tried again with the target moved a
    fraction ``target_pull`` of the way toward it (kept in the target range);
    otherwise a fresh target and a start in the current range around it.
    """
    if ls[RETRY] == 1.0:
        tx = ls[TARGET_X] + hp.target_pull * (ls[START_X] - ls[TARGET_X])
        ty = ls[TARGET_Y] + hp.target_pull * (ls[START_Y] - ls[TARGET_Y])
        ls[TARGET_X] = min(hp.target_high, max(hp.target_low, tx))
        ls[TARGET_Y] = min(hp.target_high, max(hp.target_low, ty))
    else:
        tx, ty = sample_target(rng, hp)
        sx, sy = sample_start(tx, ty, ls[RADIUS], rng, hp, p)
        ls[TARGET_X], ls[TARGET_Y] = tx, ty
        ls[START_X], ls[START_Y] = sx, sy


@njit(cache=True)
def finish_trial(outcome, steps, ls, hp):
    """Eq. (4) on success, the retry rule, and the curriculum of start ranges."""
    fresh = ls[RETRY] == 0.0
    if outcome == REACHED:
        decayed = hp.beta * ls[N_MAX]
        ls[N_MAX] = steps if steps > decayed else decayed
    ls[RETRY] = 1.0 if outcome == TIMEOUT else 0.0
    if fresh:
        ls[CUR_TRIALS] += 1.0
        if outcome == REACHED:
            ls[CUR_SUCCESS] += 1.0
        if ls[CUR_TRIALS] >= hp.curriculum_block:
            if ls[CUR_SUCCESS] >= hp.curriculum_threshold * ls[CUR_TRIALS]:
                ls[RADIUS] = min(hp.radius_max, ls[RADIUS] * hp.radius_growth)
            ls[CUR_TRIALS] = 0.0
            ls[CUR_SUCCESS] = 0.0
    ls[TRIALS] += 1.0
    ls[STEPS] += steps


@njit(cache=True)
def run_trials(n_trials, w_in, w_out, ls, rng, hp, p, stats):
    """Learn for ``n_trials`` trials, updating weights, ``ls``, ``rng`` and ``stats`` in place."""
    buf = make_buffers(w_in.shape[0] - 1, w_in.shape[1])
    flags = buf[13]
    state = np.zeros(4)
    for _ in range(n_trials):
        choose_trial(ls, rng, hp, p)
        th1, th2 = arm_core.joint_angles(ls[START_X], ls[START_Y], p)
        state[0], state[1], state[2], state[3] = th1, th2, 0.0, 0.0
        flags[HAS_PREV] = 0
        outcome = TIMEOUT
        steps = 0
        for _step in range(hp.max_steps):
            u1 = rng_core.uniform(rng)
            u2 = rng_core.uniform(rng)
            result, amplitude = learning_step(state, ls[TARGET_X], ls[TARGET_Y], u1, u2,
                                              w_in, w_out, ls, hp, p, buf)
            stats[S_AMPLITUDE] += amplitude
            steps += 1
            if result != CONTINUE:
                outcome = result
                break
        finish_trial(outcome, steps, ls, hp)
        stats[S_TRIALS] += 1.0
        stats[S_STEPS] += steps
        if outcome == REACHED:
            stats[S_REACHED] += 1.0
            stats[S_REACH_STEPS] += steps
        elif outcome == PENALTY:
            stats[S_PENALTY] += 1.0
        else:
            stats[S_TIMEOUT] += 1.0
