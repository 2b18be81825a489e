"""The reaching task (paper §2.1): torque mapping, one physical step, the end
of a trial, and the choice of start and target.

``TaskParams`` carries every task and learning setting the compiled code needs;
``handreach.config`` builds it from the typed, validated config.
"""
import math
from typing import NamedTuple

from numba import njit

from . import arm as arm_core
from . import rng as rng_core

CONTINUE, REACHED, PENALTY, TIMEOUT = 0, 1, 2, 3
OUTCOME_NAMES = ("continue", "reached", "penalty", "timeout")

PRINTED, TD_ERROR = 0, 1   # actor rules: m_s = m + zeta rnd dV  |  m + zeta rnd (dV - dV_ideal)


class TaskParams(NamedTuple):
    dt: float                    # s, integration step while learning
    max_steps: int               # steps before a trial times out
    touch_size: float            # m, hand and target touch when |dx|, |dy| < this
    speed_limit: float           # m/s, the hand must be slower than this to be rewarded
    velocity_limit: float        # rad/s, joint velocities are clipped to +-this
    value_max: float             # reward and V_max
    value_min: float             # penalty and V_min
    target_low: float            # m, targets are uniform in (target_low, target_high)^2
    target_high: float
    start_low: float             # m, the widest start range is [start_low, start_high]^2
    start_high: float            #    inside the reach circle
    localization: int            # sensor.TRIANGLE or sensor.GAUSSIAN
    learning_rate: float         # back-propagation rate
    eta: float                   # critic training constant (eq. 5)
    zeta: float                  # actor training constant (eq. 6)
    beta: float                  # N_max attenuation (eq. 4)
    actor_rule: int              # PRINTED or TD_ERROR
    clip_value_signal: bool      # keep the critic's training signal inside [value_min, value_max]
    amplitude_max: float         # exploration amplitude when the relative gain is <= 0
    amplitude_min: float         # exploration amplitude floor
    gain_rate: float             # rate of the running mean of dV / dV_ideal
    radius_start: float          # m, first start-range half-width around the target
    radius_max: float            # m, half-width at which the start range is the full range
    radius_growth: float         # factor applied to the half-width on each widening
    curriculum_block: int        # fresh trials per curriculum decision
    curriculum_threshold: float  # success fraction that widens the start range
    target_pull: float           # fraction of the way the target moves toward the hand after a timeout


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


@njit(cache=True)
def trial_outcome(state, target_x, target_y, hp, p):
    """PENALTY if a joint left [0, pi], REACHED if the hand touches the target slowly enough."""
    if state[0] < 0.0 or state[0] > math.pi or state[1] < 0.0 or state[1] > math.pi:
        return PENALTY
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    if abs(hx - target_x) < hp.touch_size and abs(hy - target_y) < hp.touch_size:
        vx, vy = arm_core.hand_velocity(state[0], state[1], state[2], state[3], p)
        if math.sqrt(vx * vx + vy * vy) < hp.speed_limit:
            return REACHED
    return CONTINUE


@njit(cache=True)
def reachable_start(x, y, p):
    """Within the arm's reach, with both joints strictly inside their limits (0, pi)."""
    th1, th2 = arm_core.joint_angles(x, y, p)   # NaN out of reach: every comparison is then False
    return 0.0 < th1 < math.pi and 0.0 < th2 < math.pi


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


@njit(cache=True)
def sample_start(target_x, target_y, radius, rng, hp, p):
    """A start uniform in the square of half-width ``radius`` around the target,
    restricted to valid starts (rejection sampling)."""
    lo_x = max(hp.start_low, target_x - radius)
    hi_x = min(hp.start_high, target_x + radius)
    lo_y = max(hp.start_low, target_y - radius)
    hi_y = min(hp.start_high, target_y + radius)
    while True:
        x = rng_core.uniform_range(rng, lo_x, hi_x)
        y = rng_core.uniform_range(rng, lo_y, hi_y)
        if valid_start(x, y, target_x, target_y, hp, p):
            return x, y
