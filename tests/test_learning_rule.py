"""TS learning (paper §2.3) in ``core.learner.learning_step`` on hand-computed cases.

The training signal a step receives is read back from the change of the
output-bias weights: for output k, back-propagation adds
lr (t_k - o_k) (0.25 - o_k^2) to the bias, so t_k = o_k + delta / (lr (0.25 - o_k^2)),
and the expected t_k is computed here from eq. (5), (6) and the terminal rule.
Network outputs are computed here with the dense formula.
"""
import math

import numpy as np
import pytest

from handreach.model import arm
from handreach.config import Config
from handreach.core import learner, task
from handreach.core.learner import GAIN, HAS_PREV, N_MAX
from helpers import N_HID, N_IN, net, outputs

CFG = Config()
RNG = np.zeros(4, np.uint64)   # motor noise is off: never drawn from
P = CFG.arm_params()
TEST_CFG = CFG.replace("learner", eta=0.7, zeta=2.0, learning_rate=0.3, gain_rate=0.05,
                       amplitude_max=1.0, amplitude_min=0.05)
HP = TEST_CFG.params()


def learner_state(n_max, gain):
    ls = learner.initial_learner_state(n_max, 0.1)
    ls[GAIN] = gain
    return ls


def read_targets(before, after, o, hp):
    """Training signals recovered from the output-bias change."""
    delta = after[N_HID] - before[N_HID]
    return o + delta / (hp.learner.learning_rate * (0.25 - o * o))


def at_rest(x, y):
    th1, th2 = arm.joint_angles(x, y)
    return np.array([th1, th2, 0.0, 0.0])


@pytest.mark.parametrize("rule", ["printed", "td"])
def test_ts_update_of_the_previous_step(rule):
    hp = TEST_CFG.replace("learner", actor_rule=rule).params()
    w_in, w_out = net(0, 0.5)
    ls = learner_state(n_max=50.0, gain=0.4)
    buf = learner.make_buffers(N_IN, N_HID)
    target = (0.22, 0.2)
    s0 = at_rest(0.08, 0.1)
    state = s0.copy()

    # Step 1: nothing to train yet; act with m + rnd.
    o0 = outputs(s0, target, w_in, w_out)
    w_in1, w_out1 = w_in.copy(), w_out.copy()
    result, amplitude = learner.call_learning_step(state, *target, 0.9, 0.3, w_in1, w_out1, ls, hp, P, buf, RNG)
    assert result == task.CONTINUE
    assert amplitude == pytest.approx(0.6, abs=1e-15)                # 1.0 (1 - 0.4)
    np.testing.assert_array_equal(w_in1, w_in)
    np.testing.assert_array_equal(w_out1, w_out)
    rnd = 0.6 * np.array([0.8, -0.4]) ** 3                          # u = 2 draw - 1
    tau = np.array([8.0, 4.0]) * 2.0 * np.clip(o0[1:] + rnd, -0.5, 0.5)
    np.testing.assert_allclose(state, arm.step(s0, tau, hp.task.dt), rtol=0, atol=1e-15)
    assert ls[GAIN] == 0.4

    # Step 2: the previous step is trained toward eq. (5) and (6).
    s1 = state.copy()
    o1 = outputs(s1, target, w_in, w_out)
    result, amplitude = learner.call_learning_step(state, *target, 0.5, 0.5, w_in1, w_out1, ls, hp, P, buf, RNG)
    assert result == task.CONTINUE
    dv_ideal = (0.4 - -0.4) / 50.0
    dv = o1[0] - o0[0]
    signal = dv if rule == "printed" else dv - dv_ideal
    want = np.array([o0[0] - 0.7 * (dv_ideal - dv),
                     o0[1] + 2.0 * rnd[0] * signal,
                     o0[2] + 2.0 * rnd[1] * signal])
    np.testing.assert_allclose(read_targets(w_out, w_out1, o0, hp), want, rtol=0, atol=1e-10)
    gain = 0.4 + 0.05 * (dv / dv_ideal - 0.4)
    assert ls[GAIN] == pytest.approx(gain, rel=1e-12)
    assert amplitude == pytest.approx(min(1.0, max(0.05, 1.0 - gain)), rel=1e-12)
    assert ls[N_MAX] == 50.0


@pytest.mark.parametrize("clip", [True, False])
def test_critic_signal_is_kept_within_the_value_limits(clip):
    """With clip_value_signal the critic's signal of eq. (5) is clipped to [V_min, V_max] = [-0.4, 0.4]."""
    hp = TEST_CFG.replace("learner", eta=10.0, clip_value_signal=clip).params()
    w_in, w_out = net(0, 0.5)
    ls = learner_state(n_max=2.0, gain=0.4)        # dV_ideal = 0.4: far too steep
    buf = learner.make_buffers(N_IN, N_HID)
    target = (0.22, 0.2)
    state = at_rest(0.08, 0.1)
    o0 = outputs(state, target, w_in, w_out)
    w_out1 = w_out.copy()
    learner.call_learning_step(state, *target, 0.9, 0.3, w_in.copy(), w_out1, ls, hp, P, buf, RNG)
    o1 = outputs(state, target, w_in, w_out)
    learner.call_learning_step(state, *target, 0.5, 0.5, w_in.copy(), w_out1, ls, hp, P, buf, RNG)
    raw = o0[0] - 10.0 * (0.8 / 2.0 - (o1[0] - o0[0]))
    assert abs(raw) > 0.4
    want = min(0.4, max(-0.4, raw)) if clip else raw
    assert read_targets(w_out, w_out1, o0, hp)[0] == pytest.approx(want, abs=1e-10)


@pytest.mark.parametrize("rule", ["printed", "td"])
def test_terminal_training_on_reaching(rule):
    hp = TEST_CFG.replace("learner", actor_rule=rule).params()
    w_in, w_out = net(1, 0.05)          # small motion signals: the hand stays on the target
    ls = learner_state(n_max=40.0, gain=0.4)
    buf = learner.make_buffers(N_IN, N_HID)
    target = (0.15, 0.15)
    state = at_rest(*target)
    o = outputs(state, target, w_in, w_out)
    w_out1 = w_out.copy()
    result, _ = learner.call_learning_step(state, *target, 0.6, 0.45, w_in.copy(), w_out1, ls, hp, P, buf, RNG)
    assert result == task.REACHED
    rnd = 0.6 * np.array([0.2, -0.1]) ** 3
    signal = 0.4 - o[0] if rule == "printed" else 0.4 - o[0] - 0.8 / 40.0
    want = np.array([0.4, o[1] + 2.0 * rnd[0] * signal, o[2] + 2.0 * rnd[1] * signal])
    np.testing.assert_allclose(read_targets(w_out, w_out1, o, hp), want, rtol=0, atol=1e-10)
    assert buf.flags[HAS_PREV] == 0


def test_terminal_training_on_a_joint_limit_and_no_carry_over():
    w_in, w_out = net(2, 0.5)
    ls = learner_state(n_max=40.0, gain=0.0)
    buf = learner.make_buffers(N_IN, N_HID)
    target = (0.25, 0.25)
    hp = HP
    state = np.array([1.0, 0.01, 0.0, -math.pi])    # elbow about to pass theta2 = 0
    w_in1, w_out1 = w_in.copy(), w_out.copy()
    o = outputs(state, target, w_in1, w_out1)
    before = w_out1.copy()
    w_in2 = w_in1.copy()
    result, amplitude = learner.call_learning_step(state, *target, 0.5, 0.5, w_in2, w_out1, ls, hp, P, buf, RNG)
    assert result == task.PENALTY and state[1] < 0.0
    assert amplitude == 1.0                    # gain 0 -> A_max; rnd = 0 at draw 0.5
    np.testing.assert_allclose(read_targets(before, w_out1, o, hp), [-0.4, o[1], o[2]], rtol=0, atol=1e-10)
    # After a terminal step nothing is remembered: the next step trains nothing.
    state = at_rest(0.1, 0.1)
    learner.call_learning_step(state, *target, 0.5, 0.5, w_in2, w_out1, ls, hp, P, buf, RNG)
    assert buf.flags[HAS_PREV] == 1
    state[:] = (1.0, 0.01, 0.0, -math.pi)
    result, _ = learner.call_learning_step(state, *target, 0.5, 0.5, w_in2, w_out1, ls, hp, P, buf, RNG)
    assert result == task.PENALTY and buf.flags[HAS_PREV] == 0
    w_in3, w_out3 = w_in2.copy(), w_out1.copy()
    state = at_rest(0.1, 0.1)
    learner.call_learning_step(state, *target, 0.5, 0.5, w_in3, w_out3, ls, hp, P, buf, RNG)
    np.testing.assert_array_equal(w_in3, w_in2)
    np.testing.assert_array_equal(w_out3, w_out1)


@pytest.mark.parametrize("gain, amplitude", [(-1.0, 1.0), (0.0, 1.0), (0.25, 0.75), (0.9, 0.1),
                                             (0.96, 0.05), (2.0, 0.05)])
def test_exploration_amplitude(gain, amplitude):
    """A = clip(A_max (1 - gain), A_min, A_max): large when the value rises too slowly."""
    assert learner.exploration_amplitude(gain, HP.learner) == pytest.approx(amplitude, abs=1e-15)


@pytest.mark.parametrize("m, rnd, tau", [(0.0, 0.0, 0.0), (0.3, 0.1, 6.4), (0.4, 0.3, 8.0),
                                         (-0.45, -0.2, -8.0), (-0.1, 0.05, -0.8)])
def test_torque_mapping(m, rnd, tau):
    """tau = tau_max 2 clip(m + rnd, -0.5, 0.5), tau_max = 8."""
    assert task.motion_to_torque(m, rnd, 8.0) == pytest.approx(tau, abs=1e-14)


def test_velocities_are_clipped_after_the_step():
    state = np.array([1.0, 1.0, 3.1, 3.1])
    free = arm.step(state, (8.0, 4.0), 0.02)
    assert free[2] > math.pi and free[3] > math.pi
    task.advance(state, 8.0, 4.0, 0.02, math.pi, P, np.zeros(4))
    np.testing.assert_array_equal(state, [free[0], free[1], math.pi, math.pi])
    state = np.array([1.0, 1.0, -3.1, 3.1])
    free = arm.step(state, (-8.0, -4.0), 0.02)
    assert free[2] < -math.pi and -math.pi < free[3] < math.pi
    task.advance(state, -8.0, -4.0, 0.02, math.pi, P, np.zeros(4))
    np.testing.assert_array_equal(state, [free[0], free[1], -math.pi, free[3]])


@pytest.mark.parametrize("outcome, steps, n_max", [
    (task.REACHED, 50, 100.0 * 0.9996),     # quicker than beta N_max: N_max decays
    (task.REACHED, 120, 120.0),             # slower: N_max jumps to N
    (task.REACHED, 100, 100.0),             # 100 > 99.96
    (task.PENALTY, 150, 100.0),             # only successes change N_max
    (task.TIMEOUT, 200, 100.0),
])
def test_n_max_rule_eq4(outcome, steps, n_max):
    ls = learner_state(n_max=100.0, gain=0.0)
    learner.finish_trial(outcome, steps, ls, HP)
    assert ls[N_MAX] == pytest.approx(n_max, rel=1e-15)


def test_n_max_decays_geometrically_over_quick_successes():
    ls = learner_state(n_max=100.0, gain=0.0)
    for _ in range(1000):
        learner.finish_trial(task.REACHED, 10, ls, HP)
    assert ls[N_MAX] == pytest.approx(100.0 * 0.9996 ** 1000, rel=1e-12)
