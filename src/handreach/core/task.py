"""The reaching task (paper §2.1): torque mapping, one physical step, the end
of a trial, and the choice of start and target.

``TaskParams`` carries the task's settings the compiled code needs (config
section [task]); ``handreach.config`` builds it from the typed, validated config.
The learner's own records are in ``core.learner``.
"""
import math
from typing import NamedTuple

from numba import njit

from . import arm as arm_core
from . import rng as rng_core

CONTINUE, REACHED, PENALTY, TIMEOUT = 0, 1, 2, 3
OUTCOME_NAMES = ("continue", "reached", "penalty", "timeout")


class TaskParams(NamedTuple):
    """Config section [task] as the compiled core reads it (same names where the
    config has them; ``Config.task_params`` fills it)."""
    dt: float                    # s, integration step while learning
    max_steps: int               # steps before a trial times out (``step_count(max_time, dt)``)
    touch_size: float            # m, hand and target touch when |dx|, |dy| < this
    speed_limit: float           # m/s, the hand must be slower than this to be rewarded
    velocity_limit: float        # rad/s, joint velocities are clipped to +-this
    value_max: float             # reward and V_max (task.reward)
    value_min: float             # penalty and V_min (task.penalty)
    target_low: float            # m, targets are uniform in (target_low, target_high)^2
    target_high: float
    start_low: float             # m, the widest start range is [start_low, start_high]^2
    start_high: float            #    inside the reach circle
    localization: int            # sensor.TRIANGLE or sensor.GAUSSIAN


@njit(cache=True)
def motion_to_torque(m, rnd, tau_max):
    """tau = tau_max * 2 * clip(m + rnd, -0.5, 0.5): the sigmoid's range onto +-tau_max."""
    return tau_max * 2.0 * min(0.5, max(-0.5, m + rnd))


@njit(cache=True)
def advance(state, tau1, tau2, dt, velocity_limit, p, scratch):
    """One RK4 step of the arm, then the joint velocities clipped, in place."""
    arm_core.rk4_step(state, tau1, tau2, dt, p, scratch)
    state[0] = scratch[0]
    state[1] = scratch[1]
    state[2] = min(velocity_limit, max(-velocity_limit, scratch[2]))
    state[3] = min(velocity_limit, max(-velocity_limit, scratch[3]))


def step_count(duration, dt):
    """Steps of ``dt`` [s] in ``duration`` [s], rounded, at least 1: a trial's step limit."""
    return max(1, int(round(duration / dt)))


@njit(cache=True)
def within_joint_limits(th1, th2):
    """Both joint angles in the closed range [0, pi] [rad]; False for NaN.

    Inclusive on purpose: the paper's penalty is for a joint that *leaves* its
    range, so an arm exactly on a limit (e.g. fully stretched, theta2 = 0) is
    still in; starts and targets obey the same rule so that a valid start can
    never be penalised at once.
    """
    return 0.0 <= th1 <= math.pi and 0.0 <= th2 <= math.pi


@njit(cache=True)
def trial_outcome(state, target_x, target_y, hp, p):
    """PENALTY if a joint left [0, pi], REACHED if the hand touches the target slowly enough."""
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    return outcome_at(state, hx, hy, target_x, target_y, hp, p)


@njit(cache=True)
def outcome_at(state, hand_x, hand_y, target_x, target_y, hp, p):
    """``trial_outcome`` with the hand position of ``state`` already known (the learner reuses it)."""
    if not within_joint_limits(state[0], state[1]):
        return PENALTY
    if abs(hand_x - target_x) < hp.touch_size and abs(hand_y - target_y) < hp.touch_size:
        vx, vy = arm_core.hand_velocity(state[0], state[1], state[2], state[3], p)
        if math.sqrt(vx * vx + vy * vy) < hp.speed_limit:
            return REACHED
    return CONTINUE


@njit(cache=True)
def reachable_start(x, y, p):
    """Within the arm's reach, with both joints within their limits (``within_joint_limits``)."""
    th1, th2 = arm_core.joint_angles(x, y, p)   # NaN out of reach: within_joint_limits is then False
    return within_joint_limits(th1, th2)


@njit(cache=True)
def valid_start(x, y, target_x, target_y, hp, p):
    """Inside the full start range, reachable (``reachable_start``), and not already
    touching the target."""
    if x < hp.start_low or x > hp.start_high or y < hp.start_low or y > hp.start_high:
        return False
    if not reachable_start(x, y, p):
        return False
    return not (abs(x - target_x) < hp.touch_size and abs(y - target_y) < hp.touch_size)


@njit(cache=True)
def sample_target(rng, hp):
    return (rng_core.uniform_range(rng, hp.target_low, hp.target_high),
            rng_core.uniform_range(rng, hp.target_low, hp.target_high))


# Draws a rejection sampler makes before it gives up. Settings that pass
# ``Config`` validation leave at least ~2 % of every start square valid, so a
# sampler that reaches this bound (odds below 0.98 ** 10_000 ~ 1e-88 there) met
# settings that leave no valid start: it reports that instead of spinning.
MAX_SAMPLER_TRIES = 10_000


@njit(cache=True)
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


@njit(cache=True)
def valid_start_fraction(target_x, target_y, radius, n, hp, p):
    """Fraction of an n x n grid of cell centres over the start square of
    ``sample_start`` (half-width ``radius`` around the target, clipped to the
    start range) that are valid starts; 0 when the square misses the range.

    A deterministic estimate of the sampler's acceptance rate, for checking
    settings once at load time.
    """
    lo_x = max(hp.start_low, target_x - radius)
    hi_x = min(hp.start_high, target_x + radius)
    lo_y = max(hp.start_low, target_y - radius)
    hi_y = min(hp.start_high, target_y + radius)
    if not (lo_x <= hi_x and lo_y <= hi_y):
        return 0.0
    valid = 0
    for i in range(n):
        x = lo_x + (i + 0.5) / n * (hi_x - lo_x)
        for j in range(n):
            y = lo_y + (j + 0.5) / n * (hi_y - lo_y)
            if valid_start(x, y, target_x, target_y, hp, p):
                valid += 1
    return valid / (n * n)


@njit(cache=True)
def worst_start_fraction(radius, n_targets, n_starts, hp, p):
    """The smallest ``valid_start_fraction`` over an n_targets x n_targets grid
    spanning the closed target range (corners included), and the target where
    it occurs: (fraction, target_x, target_y)."""
    worst, worst_x, worst_y = 2.0, math.nan, math.nan
    span = hp.target_high - hp.target_low
    for i in range(n_targets):
        tx = hp.target_low + span * i / (n_targets - 1)
        for j in range(n_targets):
            ty = hp.target_low + span * j / (n_targets - 1)
            f = valid_start_fraction(tx, ty, radius, n_starts, hp, p)
            if f < worst:
                worst, worst_x, worst_y = f, tx, ty
    return worst, worst_x, worst_y


@njit(cache=True)
def unreachable_target(n_targets, hp, p):
    """The first point of an n_targets x n_targets grid spanning the closed
    target range (corners included) that the hand cannot reach within its joint
    limits (``reachable_start``): (found, x, y)."""
    span = hp.target_high - hp.target_low
    for i in range(n_targets):
        tx = hp.target_low + span * i / (n_targets - 1)
        for j in range(n_targets):
            ty = hp.target_low + span * j / (n_targets - 1)
            if not reachable_start(tx, ty, p):
                return True, tx, ty
    return False, math.nan, math.nan
