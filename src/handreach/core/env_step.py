"""Compiled steps of the environments, for one arm or many (``step_arms``,
``reset_arms``, ``place_arm``): the single env is the vector env's one-arm case.

An arm's step is the core's one plant/task step (``core.task.plant_step``) from
the action's torque (``core.task.action_torque``), so an environment step is a
training step without learning or exploration: effort cost, motor noise,
actuator lag, joint-speed clip and the stopping rule run as in the learner.
The stopping rule is the one the learner's curriculum ends with (as in a greedy
reach): an environment has no trial count to schedule it by.
"""
from typing import NamedTuple

import numpy as np

from . import arm as arm_core
from . import sensor as sensor_core
from . import task as task_core
from .compile import compiled

INPUTS, RAW = 0, 1          # observation modes
RAW_SIZE = 8                # theta1, theta2, dtheta1, dtheta2, hand_x, hand_y, target_x, target_y


class Arms(NamedTuple):
    """Every array of the environments' arms, one row per arm (the single env has one)."""
    states: np.ndarray       # (n, 4) theta1, theta2 [rad], dtheta1, dtheta2 [rad/s]
    targets: np.ndarray      # (n, 2) [m]
    applied: np.ndarray      # (n, N_APPLIED) the actuator's state, its torques on the joints [N m] first (0 at a reset)
    dwell: np.ndarray        # (n, 1) int64, steps touching at rest so far ([stopping])
    rngs: np.ndarray         # (n, 4) uint64 xoshiro state of each arm's episode: its reset's draws, then its noise
    steps: np.ndarray        # (n,) int64, steps since the arm's reset
    torques: np.ndarray      # (n, 2) commanded torques of the last step [N m] (before noise and actuator)
    obs: np.ndarray          # (n, obs size) float32
    rewards: np.ndarray      # (n,)
    terminated: np.ndarray   # (n,) bool
    truncated: np.ndarray    # (n,) bool
    outcomes: np.ndarray     # (n,) int64, core.task outcome codes of the last step
    x: np.ndarray            # (n_inputs,) float64 scratch of the sensor
    scratch: np.ndarray      # (4,) float64 scratch of RK4


def make_arms(n: int, obs_size: int, n_inputs: int) -> Arms:
    """Zeroed ``Arms`` for ``n`` arms."""
    return Arms(np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((n, task_core.N_APPLIED)), np.zeros((n, 1), np.int64),
                np.zeros((n, 4), np.uint64), np.zeros(n, np.int64), np.zeros((n, 2)),
                np.zeros((n, obs_size), np.float32), np.zeros(n), np.zeros(n, np.bool_), np.zeros(n, np.bool_),
                np.zeros(n, np.int64), np.zeros(n_inputs), np.zeros(4))


@compiled
def observe(arms, i, mode, sp, p, held, clock):
    """Arm i's observation into ``arms.obs[i]`` (float32): the network's inputs
    (``core.sensor.encode_inputs``, the actuator's torques, ``held``, the time held as a
    fraction of the dwell, and ``clock``, the time since the reset as a fraction of the time
    limit, included where the sensor sees them; ``sp``: ``SensorParams``) or the raw state
    (with ``sp.clock_input``, task.clock_seen, followed by the same 10 clock fields)."""
    state, obs = arms.states[i], arms.obs[i]
    tx, ty = arms.targets[i, 0], arms.targets[i, 1]
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    if mode == INPUTS:
        x = arms.x
        sensor_core.encode_inputs(state, hx, hy, tx, ty, sp, x, arms.applied[i], held, clock)
        for k in range(x.shape[0]):
            obs[k] = x[k]
    else:
        obs[0], obs[1], obs[2], obs[3] = state[0], state[1], state[2], state[3]
        obs[4], obs[5], obs[6], obs[7] = hx, hy, tx, ty
        if sp.clock_input:
            # The time is no part of the arm's state, so a raw policy could not tell it otherwise:
            # task.clock_seen gives it the inputs' own clock fields (same fraction, same code).
            sensor_core.localize_into(clock, 0.0, 1.0, sensor_core.N_LOCAL, sp.localization, obs, RAW_SIZE)


@compiled
def place_arm(arms, i, start_x, start_y, target_x, target_y, mode, sp, p):
    """Arm i at rest with the hand at the start [m], the actuator at rest, no dwell, its
    step count 0 and its observation made."""
    th1, th2 = arm_core.joint_angles(start_x, start_y, p)
    state = arms.states[i]
    state[0], state[1], state[2], state[3] = th1, th2, 0.0, 0.0
    arms.targets[i, 0], arms.targets[i, 1] = target_x, target_y
    task_core.start_reach(arms.applied[i], arms.dwell[i])
    arms.steps[i] = 0
    observe(arms, i, mode, sp, p, 0.0, 0.0)


@compiled
def reset_arm(arms, i, radius, mode, tp, p):
    """Target and start drawn from ``arms.rngs[i]`` with the training samplers, then
    ``place_arm``. Returns False (nothing changed) when the start sampler found no valid start."""
    rng = arms.rngs[i]
    tx, ty = task_core.sample_target(rng, tp)
    sx, sy, found = task_core.sample_start(tx, ty, radius, rng, tp, p)
    if not found:
        return False
    place_arm(arms, i, sx, sy, tx, ty, mode, tp.sensor, p)
    return True


@compiled
def reset_arms(mask, arms, radius, mode, tp, p):
    """``reset_arm`` for the arms where ``mask`` is true. Returns False when the start
    sampler found no valid start for one of them."""
    for i in range(arms.states.shape[0]):
        if mask[i] and not reset_arm(arms, i, radius, mode, tp, p):
            return False
    return True


@compiled
def reward_of(outcome, cost, tp):
    """task.reward on reaching, task.penalty at a joint limit, else 0; minus the effort
    cost of the step's command, as the learner's value pays it ([effort])."""
    if outcome == task_core.REACHED:
        return tp.value_max - cost
    if outcome == task_core.PENALTY:
        return tp.value_min - cost
    return 0.0 - cost


@compiled
def step_arm(arms, i, a1, a2, dt, max_steps, mode, params, p, noisy):
    """One step of arm i from actions in [-1, 1]: ``task.plant_step`` of the torques
    ``task.action_torque(a, tau_max)``, motor noise from ``arms.rngs[i]`` when ``noisy``;
    sets its reward, end flags (truncated after ``max_steps`` steps, whether or not
    this step also terminated, as Gymnasium's ``TimeLimit``), outcome and observation."""
    tau1 = task_core.action_torque(a1, p.tau_max1)
    tau2 = task_core.action_torque(a2, p.tau_max2)
    arms.torques[i, 0], arms.torques[i, 1] = tau1, tau2
    tx, ty = arms.targets[i, 0], arms.targets[i, 1]
    outcome, cost, _, _ = task_core.plant_step(arms.states[i], tau1, tau2, dt, tx, ty, params, p, arms.applied[i],
                                               arms.dwell[i], arms.scratch, arms.rngs[i], noisy,
                                               task_core.curriculum_end(params.stopping), tau1, tau2)
    arms.steps[i] += 1
    arms.rewards[i] = reward_of(outcome, cost, params.task)
    arms.terminated[i] = outcome != task_core.CONTINUE
    arms.truncated[i] = arms.steps[i] >= max_steps
    arms.outcomes[i] = outcome
    observe(arms, i, mode, params.task.sensor, p, task_core.held_fraction(arms.dwell[i], params.stopping),
            task_core.clock_fraction(arms.steps[i], dt, params.task))


@compiled
def step_arms(actions, resetting, arms, radius, dt, max_steps, mode, params, p, noisy):
    """One step of every arm in one call, Gymnasium's next-step autoreset included:
    an arm flagged in ``resetting`` (it ended on the previous step) is reset
    (``reset_arm``) and its action ignored, with reward 0, no end flags and outcome
    CONTINUE; the others ``step_arm``. ``params``: ``learner.Params`` at this dt
    (``Config.rollout_params(dt)``). Returns False when the start sampler found no
    valid start for an arm being reset."""
    for i in range(arms.states.shape[0]):
        if resetting[i]:
            if not reset_arm(arms, i, radius, mode, params.task, p):
                return False
            arms.rewards[i] = 0.0
            arms.terminated[i] = False
            arms.truncated[i] = False
            arms.outcomes[i] = task_core.CONTINUE
        else:
            step_arm(arms, i, actions[i, 0], actions[i, 1], dt, max_steps, mode, params, p, noisy)
    return True


@compiled
def hand_positions(states, mask, p, out):
    """Hand (x, y) [m] of the arms where ``mask`` is true into ``out``; 0 elsewhere (as SyncVectorEnv fills)."""
    for i in range(states.shape[0]):
        if mask[i]:
            out[i, 0], out[i, 1] = arm_core.hand_position(states[i, 0], states[i, 1], p)
        else:
            out[i, 0] = out[i, 1] = 0.0
