"""Compiled steps of the environment: one arm (``step_arm``) and many at once
(``step_arms``, ``reset_arms``). They only chain the core's own functions, so an
environment step is exactly a training step without learning or exploration.
"""
import numpy as np
from numba import njit

from ..core import arm as arm_core
from ..core import sensor as sensor_core
from ..core import task as task_core

INPUTS, RAW = 0, 1          # observation modes
N_RAW = 8                   # theta1, theta2, dtheta1, dtheta2, hand_x, hand_y, target_x, target_y


@njit(cache=True)
def observe(state, target_x, target_y, mode, sensor, p, x, obs):
    """Write the observation of ``state`` into ``obs`` (float32); ``x`` is float64 scratch of
    ``core.sensor.n_inputs(sensor)`` (65 by default); ``sensor``: ``core.sensor.SensorParams``."""
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    if mode == INPUTS:
        sensor_core.encode_inputs(state, hx, hy, target_x, target_y, sensor, x)
        for i in range(x.shape[0]):
            obs[i] = x[i]
    else:
        obs[0], obs[1], obs[2], obs[3] = state[0], state[1], state[2], state[3]
        obs[4], obs[5], obs[6], obs[7] = hx, hy, target_x, target_y


@njit(cache=True)
def step_arm(state, target_x, target_y, a1, a2, dt, hp, p, scratch):
    """Torques from actions in [-1, 1], one ``task.advance``, then ``task.trial_outcome``."""
    tau1 = min(1.0, max(-1.0, a1)) * p.tau_max1
    tau2 = min(1.0, max(-1.0, a2)) * p.tau_max2
    task_core.advance(state, tau1, tau2, dt, hp.velocity_limit, p, scratch)
    return task_core.trial_outcome(state, target_x, target_y, hp, p)


@njit(cache=True)
def env_step(state, target_x, target_y, a1, a2, dt, mode, hp, p, scratch, x, obs):
    """One step of the single env in one compiled call (a call's dispatch costs about as much
    as the step): ``step_arm``, the new observation into ``obs``; returns (outcome, reward)."""
    outcome = step_arm(state, target_x, target_y, a1, a2, dt, hp, p, scratch)
    observe(state, target_x, target_y, mode, hp.sensor, p, x, obs)
    return outcome, reward_of(outcome, hp)


@njit(cache=True)
def reward_of(outcome, hp):
    if outcome == task_core.REACHED:
        return hp.value_max
    if outcome == task_core.PENALTY:
        return hp.value_min
    return 0.0


@njit(cache=True)
def reset_arm(state, targets, i, radius, rng, hp, p):
    """Target and start drawn with the training samplers; the arm at rest at the start.
    Returns False (nothing changed) when the start sampler found no valid start."""
    tx, ty = task_core.sample_target(rng, hp)
    sx, sy, found = task_core.sample_start(tx, ty, radius, rng, hp, p)
    if not found:
        return False
    th1, th2 = arm_core.joint_angles(sx, sy, p)
    state[0], state[1], state[2], state[3] = th1, th2, 0.0, 0.0
    targets[i, 0], targets[i, 1] = tx, ty
    return True


@njit(cache=True)
def reset_arms(mask, rngs, radius, mode, hp, p, states, targets, steps, obs):
    """Reset the arms where ``mask`` is true, each from its own xoshiro state ``rngs[i]``.
    Returns False when the start sampler found no valid start for one of them."""
    x = np.zeros(sensor_core.n_inputs(hp.sensor))
    for i in range(states.shape[0]):
        if mask[i]:
            if not reset_arm(states[i], targets, i, radius, rngs[i], hp, p):
                return False
            steps[i] = 0
            observe(states[i], targets[i, 0], targets[i, 1], mode, hp.sensor, p, x, obs[i])
    return True


@njit(cache=True)
def step_arms(actions, resetting, rngs, radius, mode, dt, max_steps, hp, p,
              states, targets, steps, obs, rewards, terminated, truncated, outcomes):
    """One step of every arm in one call, Gymnasium's next-step autoreset included:
    an arm flagged in ``resetting`` (it ended on the previous step) is reset from
    ``rngs[i]`` and its action ignored, with reward 0, no end flags and outcome
    CONTINUE. Truncation follows Gymnasium's ``TimeLimit``: after ``max_steps``
    steps, whether or not that step also terminated.
    Returns False when the start sampler found no valid start for such an arm."""
    x = np.zeros(sensor_core.n_inputs(hp.sensor))
    scratch = np.zeros(4)
    for i in range(states.shape[0]):
        if resetting[i]:
            if not reset_arm(states[i], targets, i, radius, rngs[i], hp, p):
                return False
            steps[i] = 0
            rewards[i] = 0.0
            terminated[i] = False
            truncated[i] = False
            outcomes[i] = task_core.CONTINUE
        else:
            outcome = step_arm(states[i], targets[i, 0], targets[i, 1], actions[i, 0], actions[i, 1],
                               dt, hp, p, scratch)
            steps[i] += 1
            rewards[i] = reward_of(outcome, hp)
            terminated[i] = outcome != task_core.CONTINUE
            truncated[i] = steps[i] >= max_steps
            outcomes[i] = outcome
        observe(states[i], targets[i, 0], targets[i, 1], mode, hp.sensor, p, x, obs[i])
    return True


@njit(cache=True)
def hand_positions(states, mask, p, out):
    """Hand (x, y) [m] of the arms where ``mask`` is true into ``out``; 0 elsewhere (as SyncVectorEnv fills)."""
    for i in range(states.shape[0]):
        if mask[i]:
            out[i, 0], out[i, 1] = arm_core.hand_position(states[i, 0], states[i, 1], p)
        else:
            out[i, 0] = out[i, 1] = 0.0
