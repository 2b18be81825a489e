"""The learned policy without exploration or learning: for evaluation, figures,
the value map and the comparison with human models."""
import numpy as np
from numba import njit

from . import arm as arm_core
from . import network
from . import sensor
from .task import CONTINUE, TIMEOUT, advance, motion_to_torque, trial_outcome


@njit(cache=True)
def network_outputs(state, target_x, target_y, w_in, w_out, localization, p, x, active, hidden, out):
    """Evaluate the network at a state: fills ``out`` with (V, m1, m2)."""
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    sensor.encode_inputs(state, hx, hy, target_x, target_y, localization, x)
    network.forward(x, w_in, w_out, active, hidden, out)


@njit(cache=True)
def rollout(start_x, start_y, target_x, target_y, dt, max_steps, w_in, w_out, hp, p,
            states, torques, values):
    """Reach greedily (rnd = 0) from rest at the start.

    Fills ``states[0..n]`` (n + 1 rows), ``torques[0..n-1]`` and ``values[0..n-1]``
    (V at each state acted on). Returns (outcome, n); outcome is TIMEOUT after
    ``max_steps`` steps.
    """
    n_inputs = w_in.shape[0] - 1
    x = np.zeros(n_inputs)
    active = np.zeros(n_inputs, np.int64)
    hidden = np.zeros(w_in.shape[1])
    out = np.zeros(network.N_OUTPUTS)
    scratch = np.zeros(4)
    state = np.zeros(4)
    th1, th2 = arm_core.joint_angles(start_x, start_y, p)
    state[0], state[1] = th1, th2
    states[0, :] = state
    for n in range(max_steps):
        network_outputs(state, target_x, target_y, w_in, w_out, hp.localization, p,
                        x, active, hidden, out)
        tau1 = motion_to_torque(out[1], 0.0, p.tau_max1)
        tau2 = motion_to_torque(out[2], 0.0, p.tau_max2)
        torques[n, 0], torques[n, 1] = tau1, tau2
        values[n] = out[0]
        advance(state, tau1, tau2, dt, hp.velocity_limit, p, scratch)
        states[n + 1, :] = state
        outcome = trial_outcome(state, target_x, target_y, hp, p)
        if outcome != CONTINUE:
            return outcome, n + 1
    return TIMEOUT, max_steps
