"""The learned policy without exploration or learning: for evaluation, figures,
the value map and the comparison with human models."""
import numpy as np

from . import arm as arm_core
from . import network
from . import sensor
from .compile import compiled
from .learner import make_buffers
from .task import CONTINUE, TIMEOUT, clock_fraction, curriculum_end, held_fraction, motion_to_torque, plant_step


NO_NOISE = np.empty(0, np.uint64)     # rollout's noise_rng for a reach without motor noise


@compiled
def network_outputs(state, target_x, target_y, w_in, w_out, sp, p, x, active, hidden, out, applied=None, held=0.0,
                    clock=0.0):
    """Evaluate the network at a state: fills ``out`` with (V, m1, m2); ``sp`` the ``sensor.SensorParams``;
    ``applied`` the actuator's torques [N m] (default: at rest); ``held`` the time held as a
    fraction of the dwell (default: none); ``clock`` the time since the start as a fraction of
    the time limit (default: the start, ``task.clock_fraction``)."""
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    sensor.encode_inputs(state, hx, hy, target_x, target_y, sp, x, applied, held, clock)
    network.forward(x, w_in, w_out, active, hidden, out)


@compiled
def rollout(start_x, start_y, target_x, target_y, dt, max_steps, w_in, w_out, params, p,
            states, torques, values, noise_rng):
    """Reach greedily (rnd = 0) from rest at the start.

    ``params`` is a ``learner.Params`` (``Config.rollout_params(dt)``): the reach
    runs every variant the learner does (actuator filter, stopping rule), with
    the same plant/task step (``task.plant_step``); with motor noise drawn from
    ``noise_rng`` when it holds a random stream (4 uint64 words, advanced in place),
    without when it is empty (``NO_NOISE``). Always an array, never None, so that
    one compiled specialisation serves both (each is a compile of tens of seconds).
    Fills ``states[0..n]`` (n + 1 rows), ``torques[0..n-1]`` (the commanded
    torques) and ``values[0..n-1]`` (V at each state acted on). Returns
    (outcome, n); outcome is TIMEOUT after ``max_steps`` steps.
    """
    tp = params.task
    if w_in.shape[0] - 1 != sensor.n_inputs(tp.sensor):
        raise ValueError("rollout: the network's inputs differ from the sensor's (Config.n_inputs)")
    buf = make_buffers(w_in.shape[0] - 1, w_in.shape[1])     # scratch, actuator and dwell state, at rest
    noisy = noise_rng.shape[0] != 0
    if noisy and noise_rng.shape[0] != 4:
        raise ValueError("rollout: noise_rng holds 4 words (a random stream) or none (NO_NOISE)")
    rng = noise_rng if noisy else np.zeros(4, np.uint64)      # never drawn from without noise
    state = np.zeros(4)
    th1, th2 = arm_core.joint_angles(start_x, start_y, p)
    state[0], state[1] = th1, th2
    for k in range(4):    # element by element: a slice assignment compiles numba's shape-mismatch message (~3 s)
        states[0, k] = state[k]
    end = curriculum_end(params.stopping)
    for n in range(max_steps):
        # the state after n steps of dt: the clock the learner's trial shows at the same time
        network_outputs(state, target_x, target_y, w_in, w_out, tp.sensor, p,
                        buf.x, buf.active, buf.hidden, buf.out, buf.applied, held_fraction(buf.dwell, params.stopping),
                        clock_fraction(n, dt, tp))
        tau1 = motion_to_torque(buf.out[1], 0.0, p.tau_max1)
        tau2 = motion_to_torque(buf.out[2], 0.0, p.tau_max2)
        torques[n, 0], torques[n, 1] = tau1, tau2
        values[n] = buf.out[0]
        # A greedy reach runs the stopping rule as at the end of its curriculum.
        outcome, _, _, _ = plant_step(state, tau1, tau2, dt, target_x, target_y, params, p, buf.applied, buf.dwell,
                                      buf.scratch, rng, noisy, end, tau1, tau2)
        for k in range(4):
            states[n + 1, k] = state[k]
        if outcome != CONTINUE:
            return outcome, n + 1
    return TIMEOUT, max_steps
