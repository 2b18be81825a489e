"""The reaching task (paper §2.1): torque mapping, the one plant/task step, the
end of a trial, and the choice of start and target.

``plant_step`` is the one step from a commanded torque to the next state and
outcome: effort cost, motor noise, actuator, RK4, joint-speed clip, the stop.
The learner (``core.learner.learning_step``), the greedy rollout
(``core.rollout.rollout``) and the Gymnasium environments (``core.env_step``)
all call it, so every variant runs alike in each of them.

``TaskParams`` carries the task's settings the compiled code needs (config
section [task]); ``handreach.config`` builds it from the typed, validated config,
and the records of the other sections from the sections themselves.
"""
import math
from typing import NamedTuple

import numpy as np

from .compile import compiled, compiled_inline, kernel_callee

from . import arm as arm_core
from . import rng as rng_core
from .sensor import SensorParams

CONTINUE, REACHED, PENALTY, TIMEOUT = 0, 1, 2, 3
OUTCOME_NAMES = ("continue", "reached", "penalty", "timeout")


class TaskParams(NamedTuple):
    """Config section [task] as the compiled core reads it (same names where the
    config has them; ``Config.task_params`` fills it)."""
    dt: float                    # s, integration step while learning
    max_steps: int               # steps before a trial times out (``step_count(max_time, dt)``)
    max_time: float              # s, a trial's time limit (task.max_time), at any dt: the clock input's scale
    touch_size: float            # m, hand and target touch when |dx|, |dy| < this
    speed_limit: float           # m/s, the hand must be slower than this to be rewarded
    velocity_limit: float        # rad/s, joint velocities are clipped to +-this (inf: task.velocity_clip off)
    value_max: float             # reward and V_max (task.reward)
    value_min: float             # penalty and V_min (task.penalty)
    target_low: float            # m, targets are uniform in (target_low, target_high)^2
    target_high: float
    start_low: float             # m, the widest start range is [start_low, start_high]^2
    start_high: float            #    inside the reach circle
    sensor: SensorParams         # what the network sees (``core.sensor``)


# The records of the variant sections ([actuator], [noise], [stopping], [effort]) are
# made from the config's sections, field for field (``handreach.config.core_record``):
# a kernel reads ``ap.time_constant`` as the config names it.

# Floats of plant state per arm besides the arm's (``applied``): the torques on the two
# joints, the two activations of the second-order actuator, then the two torques last
# commanded (the torque-change cost's previous command; 0 at a start, from rest).
N_ACTUATOR = 4                    # the actuator's own floats: torques, then activations
PREVIOUS_COMMAND = N_ACTUATOR     # index of the first of the last commanded torques in ``applied``
N_APPLIED = N_ACTUATOR + 2
CHARGED_COMMAND, CHARGED_MEAN = 0, 1   # effort.charged_on: the noisy command | the network's mean command


@compiled_inline
def motion_to_torque(m, rnd, tau_max):
    """tau = tau_max * 2 * clip(m + rnd, -0.5, 0.5): the sigmoid's range onto +-tau_max."""
    return tau_max * 2.0 * min(0.5, max(-0.5, m + rnd))


@compiled_inline
def action_torque(a, tau_max):
    """tau = clip(a, -1, 1) * tau_max: an action in [-1, 1] (the environment's) onto +-tau_max.
    a = 2 clip(m + rnd, -0.5, 0.5) gives ``motion_to_torque``'s torque to the last bit
    (doubling is exact in floating point)."""
    return min(1.0, max(-1.0, a)) * tau_max


@compiled_inline
def effort_cost(tau1, tau2, dt, ef, p):
    """c = w ((tau1 / tau_max1)^2 + (tau2 / tau_max2)^2) dt, ``ef`` the [effort] record: a
    cost per step of commanded torque in value units (docs/readings.md: how it enters)."""
    r1 = tau1 / p.tau_max1
    r2 = tau2 / p.tau_max2
    return ef.weight * (r1 * r1 + r2 * r2) * dt


@compiled_inline
def advance(state, tau1, tau2, dt, velocity_limit, p, scratch):
    """One RK4 step of the arm, then the joint velocities clipped, in place."""
    arm_core.rk4_step(state, tau1, tau2, dt, p, scratch)
    clip_velocities(state, scratch, velocity_limit)


@compiled_inline
def clip_velocities(state, new, velocity_limit):
    """state = ``new`` (an RK4 result) with the joint velocities clipped to +-velocity_limit."""
    state[0] = new[0]
    state[1] = new[1]
    state[2] = min(velocity_limit, max(-velocity_limit, new[2]))
    state[3] = min(velocity_limit, max(-velocity_limit, new[3]))


@compiled
def movement_samples(outcome, n, dwell_steps):
    """Samples of a reach of ``n`` steps (n + 1 states) that belong to the movement:
    a reach rewarded after a dwell at rest ends where the dwell began, so that
    the time spent holding still is not measured as movement."""
    if outcome == REACHED and dwell_steps > 1:
        return n + 1 - (dwell_steps - 1)
    return n + 1


def step_count(duration, dt):
    """Steps of ``dt`` [s] in ``duration`` [s], rounded, at least 1: a trial's step limit."""
    return max(1, int(round(duration / dt)))


@compiled_inline
def within_joint_limits(th1, th2):
    """Both joint angles in the closed range [0, pi] [rad]; False for NaN.

    Inclusive on purpose: the paper's penalty is for a joint that *leaves* its
    range, so an arm exactly on a limit (e.g. fully stretched, theta2 = 0) is
    still in; starts and targets obey the same rule so that a valid start can
    never be penalised at once.
    """
    return 0.0 <= th1 <= math.pi and 0.0 <= th2 <= math.pi


@compiled
def trial_outcome(state, target_x, target_y, hp, p):
    """PENALTY if a joint left [0, pi], REACHED if the hand touches the target slowly enough."""
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    return outcome_at(state, hx, hy, target_x, target_y, hp.touch_size, hp.speed_limit, p)


@compiled_inline
def outcome_at(state, hand_x, hand_y, target_x, target_y, touch_size, speed_limit, p):
    """``trial_outcome`` with the hand position of ``state`` already known (the learner reuses it)."""
    if not within_joint_limits(state[0], state[1]):
        return PENALTY
    if abs(hand_x - target_x) < touch_size and abs(hand_y - target_y) < touch_size:
        vx, vy = arm_core.hand_velocity(state[0], state[1], state[2], state[3], p)
        if math.sqrt(vx * vx + vy * vy) < speed_limit:
            return REACHED
    return CONTINUE


@compiled_inline
def dwell_speed(hp, sp, trials_done):
    """The dwell's speed limit [m/s] after ``trials_done`` trials; -1 while the paper's rule holds.

    ``sp`` the [stopping] record: with dwell_steps > 0 the reward needs the hand
    touching the target below the speed for dwell_steps consecutive steps (0: the
    paper's rule). A curriculum: before trial ``from_trial`` the paper's rule
    holds; from it the speed falls linearly from task.speed_limit to ``speed``
    over ``ramp_trials`` trials (0: at once)."""
    if sp.dwell_steps <= 0 or trials_done < sp.from_trial:
        return -1.0
    if sp.ramp_trials > 0.0:
        fraction = (trials_done - sp.from_trial) / sp.ramp_trials
        if fraction < 1.0:
            return hp.speed_limit + fraction * (sp.speed - hp.speed_limit)
    return sp.speed


@compiled_inline
def outcome_with_stopping(state, hand_x, hand_y, target_x, target_y, hp, sp, p, dwell, trials_done):
    """The outcome under [stopping] after ``trials_done`` trials (its curriculum);
    ``dwell`` (int64 array of 1) counts the consecutive steps spent touching
    below the dwell's speed so far in this trial."""
    speed = dwell_speed(hp, sp, trials_done)
    if speed < 0.0:
        return outcome_at(state, hand_x, hand_y, target_x, target_y, hp.touch_size, hp.speed_limit, p)
    outcome = outcome_at(state, hand_x, hand_y, target_x, target_y, hp.touch_size, speed, p)
    if outcome == REACHED:
        dwell[0] += 1
        if dwell[0] < sp.dwell_steps:
            return CONTINUE
    else:
        dwell[0] = 0
    return outcome


@compiled_inline
def held_fraction(dwell, sp):
    """The time held on the target so far as a fraction of the dwell ([stopping] ``sp``;
    ``dwell`` its count): what the network sees with stopping.seen. 0 without a dwell."""
    return dwell[0] / sp.dwell_steps if sp.dwell_steps > 0 else 0.0


@compiled_inline
def clock_fraction(steps, dt, tp):
    """The time since the trial's start, ``steps`` steps of ``dt`` [s], as a fraction of its
    time limit (``tp.max_time``, [task]), clipped to [0, 1]: what the network sees with
    task.clock_seen. In seconds, not steps, so that a reach at evaluation's dt sees the same
    clock at the same time as a learning trial; a reach run past the limit sees 1."""
    return min(1.0, max(0.0, steps * dt / tp.max_time))


@compiled_inline
def pays_cost(ef):
    """Whether a step's command costs anything under the [effort] record ``ef``: the one list of
    the cost terms ``plant_step`` adds, read by the learner to skip the cost where there is none."""
    return ef.weight > 0.0 or ef.change_weight > 0.0


@compiled_inline
def torque_change_cost(tau1, tau2, previous1, previous2, dt, ef, p):
    """c = w_c ((d tau1 / tau_max1)^2 + (d tau2 / tau_max2)^2) / dt, d tau the change of the
    commanded torque since the previous step: the sum over steps of the discrete
    integral of (d tau / dt)^2 dt, the minimum torque change model's cost, in value units
    (``ef.change_weight`` [value s]; docs/readings.md)."""
    r1 = (tau1 - previous1) / p.tau_max1
    r2 = (tau2 - previous2) / p.tau_max2
    return ef.change_weight * (r1 * r1 + r2 * r2) / dt


@compiled_inline
def standard_normal(rng):
    """One N(0, 1) draw from the xoshiro stream (Box-Muller, two uniforms, cosine branch)."""
    u1 = rng_core.uniform_once(rng)
    u2 = rng_core.uniform_once(rng)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


@kernel_callee
def noisy_torque(tau, tau_max, nz, rng):
    """tau + sd xi, sd = sqrt((signal_dependent tau)^2 + (constant tau_max)^2), ``nz`` the
    [noise] record, xi ~ N(0, 1) from the run's xoshiro stream: an SD proportional to
    |tau| plus a constant floor. Both 0: no noise, no draws (``act``)."""
    a = nz.signal_dependent * tau
    b = nz.constant * tau_max
    return tau + math.sqrt(a * a + b * b) * standard_normal(rng)


@compiled
def call_noisy_torque(tau, tau_max, nz, rng):
    """``noisy_torque`` called from Python (it has no CPython wrapper: ``compile.kernel_callee``)."""
    return noisy_torque(tau, tau_max, nz, rng)


@compiled_inline
def lag_cascade(torque, activation, command, s, ta, tm):
    """(torque, activation) a time ``s`` [s] after (torque, activation) under a command
    held since: activation, then force, as in muscle models, da/ds = (c - a) / ta and
    d tau / ds = (a - tau) / tm, solved exactly. With e = a0 - c and f = tau0 - c:
      a(s) = c + e exp(-s / ta),
      tau(s) = c + f exp(-s / tm) + e g(s),  g(s) = ta / (ta - tm) (exp(-s / ta) - exp(-s / tm)),
    g written as ta / |ta - tm| exp(-s / max(ta, tm)) (1 - exp(-s |ta - tm| / (ta tm))) so
    that close time constants lose no digits, and as its limit (s / tm) exp(-s / tm) for
    equal ones. ta > 0; tm = 0: the torque is the activation (the first-order lag in ta)."""
    e = activation - command
    e_act = math.exp(-s / ta)
    if tm <= 0.0:
        a = command + e * e_act
        return a, a
    e_force = math.exp(-s / tm)
    if ta == tm:
        g = s / tm * e_force
    else:
        g = ta / abs(ta - tm) * (e_act if ta > tm else e_force) * -math.expm1(-s * abs(ta - tm) / (ta * tm))
    return command + (torque - command) * e_force + e * g, command + e * e_act


@kernel_callee
def actuate_cascade(state, command1, command2, dt, velocity_limit, ta, tm, p, applied, scratch):
    """``actuate`` through the second-order actuator: the cascade's exact response
    (``lag_cascade``) sampled at the RK4 stage times 0, dt / 2 and dt, as the
    first-order lag is. Apart from ``actuate`` so that the learner's inlined step
    carries one call of it, not its body."""
    mid1, _ = lag_cascade(applied[0], applied[2], command1, 0.5 * dt, ta, tm)
    mid2, _ = lag_cascade(applied[1], applied[3], command2, 0.5 * dt, ta, tm)
    end1, act1 = lag_cascade(applied[0], applied[2], command1, dt, ta, tm)
    end2, act2 = lag_cascade(applied[1], applied[3], command2, dt, ta, tm)
    arm_core.rk4_step_varying(state, applied[0], applied[1], mid1, mid2, end1, end2, dt, p, scratch)
    applied[0], applied[1], applied[2], applied[3] = end1, end2, act1, act2
    clip_velocities(state, scratch, velocity_limit)


@compiled_inline
def actuate(state, command1, command2, dt, hp, ap, p, applied, scratch):
    """One physical step from a torque command: through the actuator, then RK4 and the
    velocity clip (``advance``).

    ``ap`` the [actuator] record: a first-order low-pass from the commanded torque to
    the torque on the joints, d tau / dt = (command - tau) / time_constant, solved
    exactly over the step (the command is held for it); with activation_time_constant
    > 0 an activation lag before it (``actuate_cascade``). ``applied`` (N_APPLIED floats)
    is the actuator's state, the torques, then the activations: arm state, reset to 0
    at each trial start (``start_reach``) and updated here. Both 0: no filter (the paper)."""
    if ap.time_constant <= 0.0 and ap.activation_time_constant <= 0.0:
        advance(state, command1, command2, dt, hp.velocity_limit, p, scratch)
        return
    if ap.activation_time_constant > 0.0:
        actuate_cascade(state, command1, command2, dt, hp.velocity_limit, ap.activation_time_constant,
                        ap.time_constant, p, applied, scratch)
        return
    # Exact first-order response to a held command: tau(s) = c + (tau0 - c) exp(-s / tau_m),
    # sampled at the RK4 stage times 0, dt / 2 and dt.
    e_mid = math.exp(-0.5 * dt / ap.time_constant)
    e_end = math.exp(-dt / ap.time_constant)
    d1 = applied[0] - command1
    d2 = applied[1] - command2
    arm_core.rk4_step_varying(state, applied[0], applied[1], command1 + d1 * e_mid, command2 + d2 * e_mid,
                              command1 + d1 * e_end, command2 + d2 * e_end, dt, p, scratch)
    applied[0] = command1 + d1 * e_end
    applied[1] = command2 + d2 * e_end
    clip_velocities(state, scratch, hp.velocity_limit)


@compiled_inline
def act(state, tau1, tau2, dt, tp, ap, nz, p, applied, scratch, rng, noisy):
    """The commanded torques through motor noise (``noisy`` and [noise] on) and the
    actuator ([actuator]) to one step of the arm (RK4 and the joint-speed clip).
    ``applied`` is the actuator's state; ``rng`` the xoshiro stream of the noise."""
    if noisy and (nz.signal_dependent > 0.0 or nz.constant > 0.0):
        tau1 = noisy_torque(tau1, p.tau_max1, nz, rng)
        tau2 = noisy_torque(tau2, p.tau_max2, nz, rng)
    actuate(state, tau1, tau2, dt, tp, ap, p, applied, scratch)


@compiled_inline
def plant_step(state, tau1, tau2, dt, target_x, target_y, params, p, applied, dwell, scratch, rng, noisy,
               trials_done, mean1, mean2):
    """The one plant/task step: the commanded torques (tau1, tau2) [N m] held for ``dt`` [s].

    Effort cost of the command and of its change since the previous step ([effort]; charged
    on (mean1, mean2), the command without the learner's exploration noise, where
    effort.charged_on is 'mean': callers without that noise pass tau1, tau2), motor noise (``noisy`` and [noise] on,
    drawn from the xoshiro stream ``rng``), the actuator ([actuator]; ``applied``
    its torques), RK4 and the joint-speed clip, then the outcome under the
    stopping rule after ``trials_done`` trials ([stopping]; ``dwell`` its count).
    ``params`` is a ``learner.Params`` (its task, effort, actuator, noise and
    stopping groups are read). ``state``, ``applied``, ``dwell`` and ``rng`` are
    updated in place; ``scratch`` is 4 floats of RK4 output.

    Returns (outcome, cost, hand_x, hand_y): the outcome code, the cost of this
    command in value units (0 without [effort]) and the hand [m] at the new state.
    """
    ef = params.effort
    c1, c2 = (mean1, mean2) if ef.charged_on == CHARGED_MEAN else (tau1, tau2)
    cost = effort_cost(c1, c2, dt, ef, p) if ef.weight > 0.0 else 0.0
    if ef.change_weight > 0.0:
        cost += torque_change_cost(c1, c2, applied[PREVIOUS_COMMAND], applied[PREVIOUS_COMMAND + 1], dt, ef, p)
        applied[PREVIOUS_COMMAND], applied[PREVIOUS_COMMAND + 1] = c1, c2
    act(state, tau1, tau2, dt, params.task, params.actuator, params.noise, p, applied, scratch, rng, noisy)
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    outcome = outcome_with_stopping(state, hx, hy, target_x, target_y, params.task, params.stopping, p, dwell,
                                    trials_done)
    return outcome, cost, hx, hy


@compiled_inline
def start_reach(applied, dwell):
    """The plant at the start of a reach: the actuator at rest (``applied`` = 0), no dwell."""
    for k in range(applied.shape[0]):
        applied[k] = 0.0
    dwell[0] = 0


@compiled
def curriculum_end(sp):
    """A trial count at which the stopping curriculum is over (``sp``, [stopping]): a reach
    after learning (the greedy rollout, the environment) runs the rule it ends with."""
    return sp.from_trial + sp.ramp_trials


@compiled_inline
def reachable_start(x, y, p):
    """Within the arm's reach, with both joints within their limits (``within_joint_limits``)."""
    th1, th2 = arm_core.joint_angles(x, y, p)   # NaN out of reach: within_joint_limits is then False
    return within_joint_limits(th1, th2)


@compiled_inline
def valid_start(x, y, target_x, target_y, hp, p):
    """Inside the full start range, reachable (``reachable_start``), and not already
    touching the target."""
    if x < hp.start_low or x > hp.start_high or y < hp.start_low or y > hp.start_high:
        return False
    if not reachable_start(x, y, p):
        return False
    return not (abs(x - target_x) < hp.touch_size and abs(y - target_y) < hp.touch_size)


@compiled_inline
def sample_target(rng, hp):
    return (rng_core.uniform_range(rng, hp.target_low, hp.target_high),
            rng_core.uniform_range(rng, hp.target_low, hp.target_high))


# Draws a rejection sampler makes before it gives up. Settings that pass
# ``Config`` validation leave at least ~2 % of every start square valid, so a
# sampler that reaches this bound (odds below 0.98 ** 10_000 ~ 1e-88 there) met
# settings that leave no valid start: it reports that instead of spinning.
MAX_SAMPLER_TRIES = 10_000


@compiled_inline
def sample_start(target_x, target_y, radius, rng, hp, p):
    """A start uniform in the square of half-width ``radius`` around the target,
    restricted to valid starts (rejection sampling).

    Returns (x, y, found). ``found`` is False, with x and y NaN, when the square
    holds no part of the start range or ``MAX_SAMPLER_TRIES`` draws found no
    valid start: the settings (or a hand-edited radius) leave none there.
    """
    lo_x = max(hp.start_low, target_x - radius)
    hi_x = min(hp.start_high, target_x + radius)
    lo_y = max(hp.start_low, target_y - radius)
    hi_y = min(hp.start_high, target_y + radius)
    if not (lo_x <= hi_x and lo_y <= hi_y):   # also catches a NaN radius
        return math.nan, math.nan, False
    for _ in range(MAX_SAMPLER_TRIES):
        x = rng_core.uniform_range(rng, lo_x, hi_x)
        y = rng_core.uniform_range(rng, lo_y, hi_y)
        if valid_start(x, y, target_x, target_y, hp, p):
            return x, y, True
    return math.nan, math.nan, False


# The config's geometry check (``Config._check_geometry``): the predicates above
# (``reachable_start``, ``valid_start``) on grids of a few thousand points, once per
# config, so in numpy rather than compiled (nothing to compile at load). The float
# arithmetic is numpy's, element by element in the compiled functions' order (IEEE
# double either way, no fused operations), and the angles are the C library's
# (``math``, which numba's compiled code calls too), so each point's answer is the
# compiled predicate's to the bit (tests/test_samplers.py compares them).


def _c_library(func, *arrays):
    """``func`` (a ``math`` function) of the arrays' elements, as a float64 array."""
    n = arrays[0].size
    return np.fromiter(map(func, *(a.tolist() for a in arrays)), float, n)


def reachable_points(x, y, p):
    """``reachable_start`` of each point of the float64 arrays ``x``, ``y`` (same shape)."""
    dx = x - p.base_x
    dy = y - p.base_y
    d2 = dx * dx + dy * dy
    l1, l2 = p.l1, p.l2
    c2 = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    ok = ~((c2 > 1.0) | (c2 < -1.0)) & ~np.isnan(c2)   # joint_angles: NaN (out of reach) otherwise
    out = np.zeros(x.shape, dtype=bool)
    c2, dx, dy = c2[ok], dx[ok], dy[ok]
    th2 = _c_library(math.acos, c2)
    th1 = _c_library(math.atan2, dy, dx) + _c_library(math.atan2, l2 * _c_library(math.sin, th2),
                                                      l1 + l2 * _c_library(math.cos, th2))
    out[ok] = (0.0 <= th1) & (th1 <= math.pi) & (0.0 <= th2) & (th2 <= math.pi)   # within_joint_limits
    return out


def valid_points(x, y, target_x, target_y, hp, p):
    """``valid_start`` of each point of the arrays ``x``, ``y`` for the target (arrays of
    the same shape, or floats)."""
    inside = ~((x < hp.start_low) | (x > hp.start_high) | (y < hp.start_low) | (y > hp.start_high))
    touching = (np.abs(x - target_x) < hp.touch_size) & (np.abs(y - target_y) < hp.touch_size)
    valid = inside & ~touching
    valid[valid] = reachable_points(x[valid], y[valid], p)
    return valid


def _target_grid(n_targets, hp):
    """The n_targets x n_targets grid over the closed target range, row by row
    (x_i, then y_j): lists of floats, computed as the compiled loops did."""
    span = hp.target_high - hp.target_low
    ticks = [hp.target_low + span * i / (n_targets - 1) for i in range(n_targets)]
    return [tx for tx in ticks for _ in ticks], [ty for _ in ticks for ty in ticks]


def worst_start_fraction(radius, n_targets, n_starts, hp, p):
    """The smallest fraction of valid starts (``valid_start``) on an n_starts x n_starts
    grid of cell centres over the start square of ``sample_start`` (half-width
    ``radius`` around the target, clipped to the start range; 0 where the square
    misses the range), over an n_targets x n_targets grid of targets spanning the
    closed target range (corners included), and the first target where it occurs:
    (fraction, target_x, target_y). A deterministic estimate of the sampler's
    acceptance rate, for checking settings once at load time."""
    txs, tys = _target_grid(n_targets, hp)
    n = n_starts
    cells = (np.arange(n) + 0.5) / n
    xs, ys, tx_all, ty_all, rows = [], [], [], [], []
    for k, (tx, ty) in enumerate(zip(txs, tys)):
        lo_x = max(hp.start_low, tx - radius)
        hi_x = min(hp.start_high, tx + radius)
        lo_y = max(hp.start_low, ty - radius)
        hi_y = min(hp.start_high, ty + radius)
        if not (lo_x <= hi_x and lo_y <= hi_y):   # also catches a NaN radius
            continue
        gx = lo_x + cells * (hi_x - lo_x)
        gy = lo_y + cells * (hi_y - lo_y)
        xs.append(np.repeat(gx, n))
        ys.append(np.tile(gy, n))
        tx_all.append(tx)
        ty_all.append(ty)
        rows.append(k)
    fractions = np.zeros(len(txs))
    if rows:
        x, y = np.concatenate(xs), np.concatenate(ys)
        tx = np.repeat(np.array(tx_all), n * n)
        ty = np.repeat(np.array(ty_all), n * n)
        counts = valid_points(x, y, tx, ty, hp, p).reshape(len(rows), n * n).sum(axis=1)
        for k, c in zip(rows, counts.tolist()):
            fractions[k] = c / (n * n)
    k = int(np.argmin(fractions))   # the first of equal minima, as a scan keeping strict improvements
    return float(fractions[k]), txs[k], tys[k]


def unreachable_target(n_targets, hp, p):
    """The first point of an n_targets x n_targets grid spanning the closed
    target range (corners included) that the hand cannot reach within its joint
    limits (``reachable_start``): (found, x, y)."""
    txs, tys = _target_grid(n_targets, hp)
    reachable = reachable_points(np.array(txs), np.array(tys), p)
    if reachable.all():
        return False, math.nan, math.nan
    k = int(np.argmin(reachable))
    return True, txs[k], tys[k]
