"""The variants of the paper's learner, each on a hand-computed case.

Every variant is off by default (the paper's run is unchanged: the 30,000-trial
seed-0 run is checked byte for byte outside the suite). Training signals are
read back from the output-bias change, as in test_learning_rule.py: back-
propagation adds lr (t_k - o_k)(0.25 - o_k^2) to output k's bias.
"""
import math

import numpy as np
import pytest
from scipy import stats

from handreach.model import arm, sensor
from handreach.config import Config, EffortParams, NoiseParams
from handreach.learning.policy import Policy
from handreach.core import arm as arm_core
from handreach.core import learner, rollout, task
from handreach.core import rng as rng_core
from handreach.core.learner import GAIN, N_MAX
from helpers import N_HID, N_IN, net, outputs

BASE = Config().replace("learner", eta=0.7, zeta=2.0, learning_rate=0.3, gain_rate=0.05)
P = BASE.arm_params()
NO_RNG = np.zeros(4, np.uint64)


def at_rest(x, y):
    th1, th2 = arm.joint_angles(x, y)
    return np.array([th1, th2, 0.0, 0.0])


def two_steps(params):
    """Two learning steps from rest; returns (o0, o1, rnd0, torques0, recovered targets of step 0)."""
    w_in, w_out = net(0, 0.5)
    ls = learner.initial_learner_state(50.0, 0.1)
    ls[GAIN] = 0.4
    buf = learner.make_buffers(N_IN, N_HID)
    target = (0.22, 0.2)
    s0 = at_rest(0.08, 0.1)
    state = s0.copy()
    o0 = outputs(s0, target, w_in, w_out)
    w_out1 = w_out.copy()
    learner.call_learning_step(state, *target, 0.9, 0.3, w_in.copy(), w_out1, ls, params, P, buf, NO_RNG)
    amplitude = min(1.0, max(0.05, 1.0 - 0.4))
    rnd0 = amplitude * (2.0 * np.array([0.9, 0.3]) - 1.0) ** 3
    tau0 = np.array([8.0, 4.0]) * 2.0 * np.clip(o0[1:] + rnd0, -0.5, 0.5)
    o1 = outputs(state, target, w_in, w_out)
    learner.call_learning_step(state, *target, 0.5, 0.5, w_in.copy(), w_out1, ls, params, P, buf, NO_RNG)
    delta = w_out1[N_HID] - w_out[N_HID]
    got = o0 + delta / (params.learner.learning_rate * (0.25 - o0 * o0))
    return o0, o1, rnd0, tau0, got


# ---- 2. critic: TD(0) and a fixed N_max ---------------------------------

def test_td0_target_and_actor_signal():
    """TD(0): V(t-1) -> V_p + eta (gamma V - V_p); the actor's signal is the TD error."""
    params = BASE.replace("critic", rule="td0", gamma=0.9).params()
    o0, o1, rnd0, _, got = two_steps(params)
    delta = 0.9 * o1[0] - o0[0]
    want = [o0[0] + 0.7 * delta, o0[1] + 2.0 * delta * rnd0[0], o0[2] + 2.0 * delta * rnd0[1]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_ts_is_still_the_default_critic():
    o0, o1, rnd0, _, got = two_steps(BASE.params())
    dv = o1[0] - o0[0]
    want = [o0[0] - 0.7 * (0.8 / 50.0 - dv), o0[1] + 2.0 * dv * rnd0[0], o0[2] + 2.0 * dv * rnd0[1]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_fixed_n_max_ignores_eq4():
    params = BASE.replace("critic", adaptive_slope=False).params()
    ls = learner.initial_learner_state(100.0, 0.1)
    learner.finish_trial(task.REACHED, 10, ls, params)
    assert ls[N_MAX] == 100.0
    learner.finish_trial(task.REACHED, 10, ls, BASE.params())
    assert ls[N_MAX] == pytest.approx(100.0 * 0.9996, rel=1e-15)


# ---- 3. effort cost ---------------------------------------------------------

def test_effort_cost_size():
    """c = w ((tau1 / 8)^2 + (tau2 / 4)^2) dt: w = 2, tau = (4, -2), dt = 0.02 -> 2 * 0.5 * 0.02 = 0.02."""
    ef = EffortParams(weight=2.0)
    assert task.effort_cost(4.0, -2.0, 0.02, ef, P) == pytest.approx(0.02, rel=1e-15)


def test_effort_cost_lowers_the_critic_and_actor_signals_by_the_cost():
    """TS with cost c_p of step 0's command: the value's rise counts as dV - c_p."""
    w = 5.0
    o0, o1, rnd0, tau0, got = two_steps(BASE.replace("effort", weight=w).params())
    c = w * ((tau0[0] / 8.0) ** 2 + (tau0[1] / 4.0) ** 2) * 0.02
    assert c > 0.0
    signal = (o1[0] - o0[0]) - c
    want = [o0[0] - 0.7 * (0.8 / 50.0 - signal), o0[1] + 2.0 * signal * rnd0[0], o0[2] + 2.0 * signal * rnd0[1]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    _, _, _, _, free = two_steps(BASE.params())
    assert got[0] == pytest.approx(free[0] - 0.7 * c, abs=1e-10)      # lower by eta c


def test_effort_cost_enters_the_td0_error():
    w = 5.0
    o0, o1, rnd0, tau0, got = two_steps(BASE.replace("critic", rule="td0", gamma=0.9)
                                        .replace("effort", weight=w).params())
    c = w * ((tau0[0] / 8.0) ** 2 + (tau0[1] / 4.0) ** 2) * 0.02
    delta = 0.9 * o1[0] - c - o0[0]
    np.testing.assert_allclose(got, [o0[0] + 0.7 * delta, o0[1] + 2.0 * delta * rnd0[0],
                                     o0[2] + 2.0 * delta * rnd0[1]], rtol=0, atol=1e-10)


# ---- 4. actuator dynamics ------------------------------------------------

def test_actuator_step_response_is_one_minus_exp():
    tau_m, dt = 0.04, 0.01
    params = BASE.replace("actuator", time_constant=tau_m).params()
    state = at_rest(0.15, 0.15)
    applied = np.zeros(2)
    for n in range(1, 31):
        task.actuate(state, 6.0, -3.0, dt, params.task, params.actuator, P, applied, np.zeros(4))
        response = 1.0 - math.exp(-n * dt / tau_m)
        np.testing.assert_allclose(applied, [6.0 * response, -3.0 * response], rtol=1e-12, atol=1e-14)


def test_no_actuator_is_the_plain_step():
    params = BASE.params()
    a, b = at_rest(0.15, 0.15), at_rest(0.15, 0.15)
    task.actuate(a, 6.0, -3.0, 0.02, params.task, params.actuator, P, np.zeros(2), np.zeros(4))
    task.advance(b, 6.0, -3.0, 0.02, np.pi, P, np.zeros(4))
    np.testing.assert_array_equal(a, b)


def test_filtered_torque_moves_the_arm_less_at_first():
    """Over one step the filtered torque (0 -> 1 - e^{-dt/tau_m} of the command) accelerates less."""
    params = BASE.replace("actuator", time_constant=0.04).params()
    a, b = at_rest(0.15, 0.15), at_rest(0.15, 0.15)
    task.actuate(a, 6.0, 0.0, 0.02, params.task, params.actuator, P, np.zeros(2), np.zeros(4))
    task.advance(b, 6.0, 0.0, 0.02, np.pi, P, np.zeros(4))
    assert 0.0 < a[2] < b[2]


def second_order(tau_a, tau_m):
    return BASE.replace("actuator", activation_time_constant=tau_a, time_constant=tau_m).params()


def cascade_step_response(t, tau_a, tau_m):
    """Torque of the cascade of two first-order lags from rest under a unit step, the
    textbook form: 1 - (tau_a e^{-t/tau_a} - tau_m e^{-t/tau_m}) / (tau_a - tau_m), and
    1 - (1 + t / tau) e^{-t/tau} for equal constants."""
    if tau_a == tau_m:
        return 1.0 - (1.0 + t / tau_m) * math.exp(-t / tau_m)
    return 1.0 - (tau_a * math.exp(-t / tau_a) - tau_m * math.exp(-t / tau_m)) / (tau_a - tau_m)


@pytest.mark.parametrize("tau_a, tau_m", [(0.035, 0.04), (0.04, 0.02), (0.04, 0.04)])
def test_second_order_step_response_is_the_cascades_closed_form(tau_a, tau_m):
    """From rest, commands (6, -3) N m held over 30 steps: the torque follows the cascade's
    step response and the activation 1 - e^{-t/tau_a}, step after step (the state carried
    across steps is the closed form's own); at dt / 2 the same curve."""
    params = second_order(tau_a, tau_m)
    for dt, steps in ((0.01, 30), (0.005, 60)):
        state, applied = at_rest(0.15, 0.15), np.zeros(task.N_APPLIED)
        for n in range(1, steps + 1):
            task.actuate(state, 6.0, -3.0, dt, params.task, params.actuator, P, applied, np.zeros(4))
            torque, activation = cascade_step_response(n * dt, tau_a, tau_m), 1.0 - math.exp(-n * dt / tau_a)
            np.testing.assert_allclose(applied[:4], [6.0 * torque, -3.0 * torque, 6.0 * activation, -3.0 * activation],
                                       rtol=1e-12, atol=1e-13)


def test_second_order_from_any_state_and_close_constants():
    """From torque 2 and activation -1 under a command 3 (tau_a 0.03, tau_m 0.04, s = 0.05):
    tau = 3 - e^{-s/tau_m} - 4 tau_a / (tau_a - tau_m) (e^{-s/tau_a} - e^{-s/tau_m}); and
    constants 1e-9 apart give the equal-constant curve to 1e-9 (no digits lost)."""
    s, ta, tm = 0.05, 0.03, 0.04
    want = 3.0 - math.exp(-s / tm) - 4.0 * ta / (ta - tm) * (math.exp(-s / ta) - math.exp(-s / tm))
    torque, activation = task.lag_cascade(2.0, -1.0, 3.0, s, ta, tm)
    assert torque == pytest.approx(want, rel=1e-14) and activation == pytest.approx(3.0 - 4.0 * math.exp(-s / ta),
                                                                                    rel=1e-14)
    near = task.lag_cascade(0.0, 0.0, 1.0, 0.02, 0.04 * (1 + 1e-9), 0.04)[0]
    assert near == pytest.approx(cascade_step_response(0.02, 0.04, 0.04), rel=1e-9)


def test_second_order_limits_are_the_first_order_lag():
    """tau_a -> 0: the first-order lag in tau_m (to tau_a / tau_m); tau_m -> 0: the first-order
    lag in tau_a; tau_m = 0 exactly: the first-order step in tau_a, to the last bit (states
    and torques after 20 steps of 0.01 s)."""
    dt = 0.01
    runs = {}
    for key, (tau_a, tau_m) in dict(first=(0.0, 0.04), act_tiny=(1e-12, 0.04), act=(0.04, 0.0),
                                    force_tiny=(0.04, 1e-12)).items():
        params = second_order(tau_a, tau_m)
        state, applied = at_rest(0.15, 0.15), np.zeros(task.N_APPLIED)
        for _ in range(20):
            task.actuate(state, 6.0, -3.0, dt, params.task, params.actuator, P, applied, np.zeros(4))
        runs[key] = state, applied[:2]
    np.testing.assert_allclose(runs["act_tiny"][1], runs["first"][1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs["act_tiny"][0], runs["first"][0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs["force_tiny"][1], runs["act"][1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(runs["act"][0], runs["first"][0])      # both lags of 0.04 s, one of them alone
    np.testing.assert_array_equal(runs["act"][1], runs["first"][1])


def test_second_order_torque_is_continuous_and_within_the_limits():
    """Commands switching every step between random values within +-tau_max: each step starts
    from the torque the last one ended with (two half steps = one step), the torque and the
    activation never leave +-tau_max (the cascade's torque is a convex mix of the command
    and its state), the effort cost is the command's and the joint speeds stay clipped."""
    params = second_order(0.035, 0.04)
    plain = BASE.params()
    commands = np.random.default_rng(4).uniform(-1.0, 1.0, (200, 2)) * [P.tau_max1, P.tau_max2]
    applied, halves = np.zeros(task.N_APPLIED), np.zeros(task.N_APPLIED)
    state, halved = at_rest(0.15, 0.15), at_rest(0.15, 0.15)
    scratch = np.zeros(4)
    for c1, c2 in commands:
        task.actuate(state, c1, c2, 0.02, params.task, params.actuator, P, applied, scratch)
        for _ in range(2):
            task.actuate(halved, c1, c2, 0.01, params.task, params.actuator, P, halves, scratch)
        np.testing.assert_allclose(halves, applied, rtol=0, atol=1e-12)
        assert np.all(np.abs(applied[:4]) <= [P.tau_max1, P.tau_max2, P.tau_max1, P.tau_max2])
        assert np.all(np.abs(state[2:]) <= np.pi)
    for params_ in (params, plain):
        ef = params_._replace(effort=EffortParams(weight=2.0))
        cost = task.plant_step(at_rest(0.15, 0.15), 6.0, -3.0, 0.02, 0.25, 0.25, ef, P, np.zeros(task.N_APPLIED),
                               np.zeros(1, np.int64), scratch, NO_RNG.copy(), False, 0.0, 6.0, -3.0)[1]
        assert cost == 2.0 * ((6.0 / 8.0) ** 2 + (3.0 / 4.0) ** 2) * 0.02


def test_second_order_is_off_by_default_and_may_be_seen():
    assert Config().actuator.activation_time_constant == 0.0
    assert Config().replace("actuator", activation_time_constant=0.035, seen=True).n_inputs == 85


# ---- 5. motor noise --------------------------------------------------------

def test_noise_sd_follows_the_formula():
    """sd = sqrt((k tau)^2 + (c tau_max)^2): k = 0.2, c = 0.05, tau = 5, tau_max = 8 -> sqrt(1.16)."""
    nz = NoiseParams(signal_dependent=0.2, constant=0.05)
    rng = rng_core.seed_state(7)
    n = 200_000
    draws = np.array([task.call_noisy_torque(5.0, 8.0, nz, rng) for _ in range(n)])
    sd = math.sqrt(1.16)
    var_ci = stats.chi2.ppf([0.0005, 0.9995], n - 1) / (n - 1) * sd ** 2
    assert var_ci[0] < draws.var(ddof=1) < var_ci[1]
    assert abs(draws.mean() - 5.0) < stats.norm.ppf(0.9995) * sd / math.sqrt(n)
    assert stats.kstest((draws - 5.0) / sd, "norm").pvalue > 1e-3


def test_zero_torque_keeps_the_constant_floor():
    nz = NoiseParams(signal_dependent=0.5, constant=0.1)
    rng = rng_core.seed_state(8)
    draws = np.array([task.call_noisy_torque(0.0, 4.0, nz, rng) for _ in range(50_000)])
    ci = stats.chi2.ppf([0.0005, 0.9995], len(draws) - 1) / (len(draws) - 1) * 0.4 ** 2
    assert ci[0] < draws.var(ddof=1) < ci[1]


def test_noise_draws_only_when_on():
    """Without [noise] a learning step leaves the run's generator alone (the default stream)."""
    for params, moved in ((BASE.params(), False), (BASE.replace("noise", constant=0.1).params(), True)):
        rng = rng_core.seed_state(9)
        before = rng.copy()
        w_in, w_out = net(0, 0.5)
        learner.call_learning_step(at_rest(0.08, 0.1), 0.22, 0.2, 0.9, 0.3, w_in, w_out,
                              learner.initial_learner_state(50.0, 0.1), params, P,
                              learner.make_buffers(N_IN, N_HID), rng)
        assert (not np.array_equal(rng, before)) is moved


# ---- 7. stopping -------------------------------------------------------------

def test_reward_needs_the_dwell_at_rest():
    """dwell 0.1 s at dt 0.02 = 5 steps touching below stopping.speed."""
    cfg = BASE.replace("stopping", dwell=0.1, speed=0.05)
    tp, sp = cfg.task_params(), cfg.params().stopping
    assert sp.dwell_steps == 5
    on_target = at_rest(0.2, 0.2)
    dwell = np.zeros(1, np.int64)
    got = [task.outcome_with_stopping(on_target, 0.2, 0.2, 0.2, 0.2, tp, sp, P, dwell, 0.0) for _ in range(5)]
    assert got == [task.CONTINUE] * 4 + [task.REACHED]
    moving = on_target.copy()
    moving[2] = 0.5                                  # hand speed 0.5 rad/s x ~0.3 m: above 0.05 m/s
    dwell[0] = 0
    seq = [on_target, on_target, moving, on_target, on_target, on_target, on_target, on_target]
    got = [task.outcome_with_stopping(s, 0.2, 0.2, 0.2, 0.2, tp, sp, P, dwell, 0.0) for s in seq]
    assert got == [task.CONTINUE] * 7 + [task.REACHED]   # the fast step started the count again


def test_without_stopping_a_slow_touch_is_rewarded_at_once():
    cfg = BASE
    dwell = np.zeros(1, np.int64)
    assert task.outcome_with_stopping(at_rest(0.2, 0.2), 0.2, 0.2, 0.2, 0.2, cfg.task_params(),
                                      cfg.params().stopping, P, dwell, 0.0) == task.REACHED


def hand_moving_at(speed):
    """An arm state with the hand on (0.2, 0.2) moving at ``speed`` [m/s] (the shoulder turning alone)."""
    state = at_rest(0.2, 0.2)
    hx, hy = arm_core.hand_position(state[0], state[1], P)
    state[2] = speed / math.hypot(hx - P.base_x, hy - P.base_y)   # v = omega * shoulder-to-hand distance
    return state


def test_the_stopping_curriculum_ramps_the_dwell_speed():
    """from_trial 1000, ramp 1000, speed limit 0.17 (the paper's, task.speed_limit) down to 0.05:
    before trial 1000 the paper's rule; at 1500 halfway, 0.11 m/s; from 2000 on, 0.05 m/s."""
    cfg = BASE.replace("stopping", dwell=0.1, speed=0.05, from_trial=1000, ramp_trials=1000)
    tp, sp = cfg.task_params(), cfg.params().stopping
    limit = tp.speed_limit
    assert task.dwell_speed(tp, sp, 999.0) == -1.0
    assert task.dwell_speed(tp, sp, 1000.0) == pytest.approx(limit)
    assert task.dwell_speed(tp, sp, 1500.0) == pytest.approx((limit + 0.05) / 2)
    assert task.dwell_speed(tp, sp, 2000.0) == task.dwell_speed(tp, sp, 9e9) == pytest.approx(0.05)
    # The hand touching at 0.08 m/s: rewarded at once under the paper's rule, never at 0.05 m/s,
    # after the 5-step dwell halfway through the ramp (0.08 < 0.11).
    moving = hand_moving_at(0.08)
    dwell = np.zeros(1, np.int64)
    assert task.outcome_with_stopping(moving, 0.2, 0.2, 0.2, 0.2, tp, sp, P, dwell, 999.0) == task.REACHED
    got = [task.outcome_with_stopping(moving, 0.2, 0.2, 0.2, 0.2, tp, sp, P, dwell, 1500.0) for _ in range(5)]
    assert got == [task.CONTINUE] * 4 + [task.REACHED]
    dwell[0] = 0
    got = [task.outcome_with_stopping(moving, 0.2, 0.2, 0.2, 0.2, tp, sp, P, dwell, 2000.0) for _ in range(9)]
    assert got == [task.CONTINUE] * 9


def test_evaluation_uses_the_rule_at_the_curriculums_end():
    cfg = BASE.replace("stopping", dwell=0.1, speed=0.05, from_trial=10**6, ramp_trials=10**6)
    sp = cfg.rollout_params(0.01).stopping
    assert (sp.from_trial, sp.ramp_trials, sp.dwell_steps, sp.speed) == (0.0, 0.0, 10, 0.05)
    assert task.dwell_speed(cfg.task_params(), sp, 0.0) == 0.05


def test_the_movement_ends_where_the_dwell_began():
    """A reach rewarded after a 10-step dwell in n = 30 steps: its last 9 samples held still, so
    the movement has 31 - 9 = 22 samples; without a dwell, or not reached, all 31."""
    assert task.movement_samples(task.REACHED, 30, 10) == 22
    assert task.movement_samples(task.REACHED, 30, 0) == 31
    assert task.movement_samples(task.REACHED, 30, 1) == 31
    assert task.movement_samples(task.TIMEOUT, 30, 10) == 31


def test_a_still_network_on_the_target_has_no_movement_after_its_dwell():
    """Policy.reach of a still network on the target under a 0.1 s dwell (10 steps at 0.01 s):
    reached after 10 steps, the first of them already at rest, so the movement is that one step."""
    w_in, w_out = net(0, 0.0)
    reach = Policy(BASE.replace("stopping", dwell=0.1), w_in, w_out).reach((0.2, 0.2), (0.2, 0.2), dt=0.01)
    assert reach.outcome == "reached" and len(reach.t) == 2 and reach.torques.shape == (1, 2)


def test_rollout_runs_the_stopping_rule_at_its_own_dt():
    """A still network (zero output weights: tau = 0) on the target: reached after the dwell, 0.1 s."""
    w_in, w_out = net(0, 0.0)
    for dwell, dt, steps in ((0.0, 0.01, 1), (0.1, 0.01, 10), (0.1, 0.02, 5)):
        cfg = BASE.replace("stopping", dwell=dwell)
        states = np.zeros((401, 4)); torques = np.zeros((400, 2)); values = np.zeros(400)
        outcome, n = rollout.rollout(0.2, 0.2, 0.2, 0.2, dt, 400, w_in, w_out, cfg.rollout_params(dt), P,
                                     states, torques, values, rollout.NO_NOISE)
        assert (outcome, n) == (task.REACHED, steps)


def test_rollout_runs_the_actuator():
    """The rollout's first step under a filter moves the arm less than without it."""
    w_in, w_out = net(3, 0.5)
    moved = []
    for tau_m in (0.0, 0.05):
        cfg = BASE.replace("actuator", time_constant=tau_m)
        states = np.zeros((3, 4)); torques = np.zeros((2, 2)); values = np.zeros(2)
        rollout.rollout(0.05, 0.05, 0.25, 0.25, 0.01, 2, w_in, w_out, cfg.rollout_params(0.01), P,
                        states, torques, values, rollout.NO_NOISE)
        moved.append(abs(states[1, 2]) + abs(states[1, 3]))
    assert 0.0 < moved[1] < moved[0]


# ---- 1. sensor resolution and oracle coordinates -------------------------

def test_n_inputs_follows_the_sensor():
    assert Config().n_inputs == 65 == sensor.N_INPUTS
    assert Config().replace("sensor", cells=10).n_inputs == 100 + 40
    assert Config().replace("sensor", input="oracle").n_inputs == 40 + 40


def test_ten_by_ten_cells_of_three_centimetres():
    """Hand at (0.045, 0.045): its 0.06 m square spans 0.015..0.075, i.e. half of cell 0, all of
    cell 1, half of cell 2 along each axis (cells of 0.03 m); the target at (0.27, 0.27) fills
    cells 8 and 9 on both axes. Output = covered area / 0.0009 m^2."""
    from handreach.core import sensor as core
    sp = Config().replace("sensor", cells=10).sensor_params()
    assert (sp.n_cells, sp.cell_size, sp.object_size) == (10, 0.03, 0.06)
    x = np.empty(140)
    core.encode_inputs(np.array([1.0, 1.0, 0.0, 0.0]), 0.045, 0.045, 0.27, 0.27, sp, x)
    cells = x[:100].reshape(10, 10)
    want = np.zeros((10, 10))
    edge = np.array([0.5, 1.0, 0.5])
    want[:3, :3] = np.outer(edge, edge)
    want[8:, 8:] = 1.0
    np.testing.assert_allclose(cells, want, rtol=0, atol=1e-12)


def test_oracle_codes_the_coordinates_like_the_joint_angles():
    """Fields every 0.3 / 9 m over 0..0.3: x = 0.05 is 1.5 spacings (fields 1, 2 at 0.5 each),
    0.1 is field 3 exactly, 0.3 the last field; y = -0.1 is clipped to 0 (field 0)."""
    from handreach.core import sensor as core
    sp = Config().replace("sensor", input="oracle").sensor_params()
    state = np.array([np.pi / 2, np.pi / 3, 0.0, 0.0])
    x = np.empty(80)
    core.encode_inputs(state, 0.05, -0.1, 0.1, 0.3, sp, x)
    want = np.zeros(40)
    want[1] = want[2] = 0.5
    want[10 + 0] = 1.0
    want[20 + 3] = 1.0
    want[30 + 9] = 1.0
    np.testing.assert_allclose(x[:40], want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(x[40:], sensor.network_inputs(state, (0.2, 0.2))[25:])   # joints as before


def learn_and_reach(cfg):
    """50 trials of learning from fresh weights, then a greedy reach from (0.05, 0.05) to (0.2, 0.2)
    at dt 0.01: (w_in, w_out, states of the reach)."""
    from handreach.core import network
    rng = rng_core.seed_state(0)
    w_in, w_out = network.init_weights(cfg.n_inputs, 20, 1.0, rng)
    ls = learner.initial_learner_state(100.0, 0.1)
    stats = np.zeros(learner.N_STATS)
    assert learner.run_trials(50, w_in, w_out, ls, rng, cfg.params(), P, stats) == learner.RUN_OK
    assert stats[learner.S_TRIALS] == 50
    states = np.zeros((401, 4)); torques = np.zeros((400, 2)); values = np.zeros(400)
    outcome, n = rollout.rollout(0.05, 0.05, 0.2, 0.2, 0.01, 400, w_in, w_out, cfg.rollout_params(0.01), P,
                                 states, torques, values, rollout.NO_NOISE)
    assert 1 <= n <= 400
    return w_in, w_out, states


@pytest.mark.parametrize("changes, n_in", [(dict(cells=10), 140), (dict(input="oracle"), 80)])
def test_learning_and_reaching_run_with_another_sensor(changes, n_in):
    w_in, _, _ = learn_and_reach(Config().replace("sensor", **changes))
    assert w_in.shape[0] == n_in + 1


SEEN = Config().replace("actuator", time_constant=0.04, seen=True)


def test_the_actuators_torque_as_input():
    """actuator.seen: 20 more inputs after the joint speeds. Torques (8, -2) N m with tau_max (8, 4):
    joint 1 at +1 of [-1, 1] lights its last field; joint 2 at -0.5 sits 2.25 spacings (2/9) from
    -1, so fields 2 and 3 carry 0.75 and 0.25 (triangles)."""
    from handreach.core import sensor as core
    sp = SEEN.sensor_params()
    assert SEEN.n_inputs == 85
    state = np.array([1.0, 1.0, 0.0, 0.0])
    x = np.empty(85)
    core.encode_inputs(state, 0.1, 0.1, 0.2, 0.2, sp, x, np.array([8.0, -2.0]))
    want1, want2 = np.zeros(10), np.zeros(10)
    want1[9] = 1.0
    want2[2], want2[3] = 0.75, 0.25
    np.testing.assert_allclose(x[65:75], want1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x[75:85], want2, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(x[25:65], sensor.network_inputs(state, (0.2, 0.2))[25:])   # joints as before
    at_rest = np.empty(85)
    core.encode_inputs(state, 0.1, 0.1, 0.2, 0.2, sp, at_rest)        # no torques given: the actuator at rest
    np.testing.assert_allclose(at_rest[65:70], [0, 0, 0, 0, 0.5], atol=1e-12)


def test_the_torque_is_seen_only_with_an_actuator():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match="actuator.seen = true needs actuator.time_constant > 0"):
        Config.from_dict({"actuator": {"seen": True}}, "test")


def test_learning_and_reaching_run_with_the_torque_seen():
    """The learner and the rollout feed the actuator's state to the network: a first step moves it."""
    w_in, w_out, states = learn_and_reach(SEEN)
    assert w_in.shape[0] == 85 + 1
    # The same weights without the torque fields' effect (their weights zero) reach differently.
    blind = w_in.copy()
    blind[65:85] = 0.0
    states2 = np.zeros((401, 4))
    rollout.rollout(0.05, 0.05, 0.2, 0.2, 0.01, 400, blind, w_out, SEEN.rollout_params(0.01), P,
                    states2, np.zeros((400, 2)), np.zeros(400), rollout.NO_NOISE)
    assert not np.array_equal(states[:3], states2[:3])


# ---- the time held as an input (stopping.seen) -------------------------------------

HELD = Config().replace("stopping", dwell=0.1, speed=0.1, seen=True)     # 5 steps of the learning dt 0.02


def test_the_time_held_as_input():
    """stopping.seen: 10 more inputs after the joint speeds (and after the torques where those are
    seen). Held 0.4 of the dwell sits 3.6 spacings (1/9) from 0: fields 3 and 4 carry 0.4 and 0.6."""
    from handreach.core import sensor as core
    want = np.zeros(10)
    want[3], want[4] = 0.4, 0.6
    state = np.array([1.0, 1.0, 0.0, 0.0])
    for config, n, first in ((HELD, 75, 65), (HELD.replace("actuator", time_constant=0.04, seen=True), 95, 85)):
        assert config.n_inputs == n
        x = np.empty(n)
        core.encode_inputs(state, 0.1, 0.1, 0.2, 0.2, config.sensor_params(), x, np.zeros(2), 0.4)
        np.testing.assert_allclose(x[first:first + 10], want, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(x[25:65], sensor.network_inputs(state, (0.2, 0.2))[25:])   # joints as before
    x = np.empty(75)
    core.encode_inputs(state, 0.1, 0.1, 0.2, 0.2, HELD.sensor_params(), x)     # none held: the first field
    np.testing.assert_array_equal(x[65:75], [1.0] + [0.0] * 9)


def test_the_time_held_is_the_dwell_count_over_the_dwells_steps():
    sp = HELD.params().stopping
    assert sp.dwell_steps == 5
    assert task.held_fraction(np.array([3], np.int64), sp) == 0.6
    assert task.held_fraction(np.array([0], np.int64), Config().params().stopping) == 0.0   # no dwell


def test_the_time_held_is_seen_only_with_a_dwell():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match="stopping.seen = true needs stopping.dwell > 0"):
        Config.from_dict({"stopping": {"seen": True}}, "test")


def test_the_learner_sees_the_time_held_before_its_step():
    """On the target at rest with 2 of 5 hold steps counted, the learner's inputs carry 0.4."""
    params = HELD.params()
    g = np.random.default_rng(0)
    w_in, w_out = g.uniform(-1.0, 1.0, (75 + 1, N_HID)), g.uniform(-0.5, 0.5, (N_HID + 1, 3))
    ls = learner.initial_learner_state(50.0, 0.1)
    buf = learner.make_buffers(75, N_HID)
    buf.dwell[0] = 2
    learner.call_learning_step(at_rest(0.15, 0.15), 0.15, 0.15, 0.5, 0.5, w_in, w_out, ls, params, P, buf, NO_RNG)
    np.testing.assert_allclose(buf.x[65:75], [0, 0, 0, 0.4, 0.6, 0, 0, 0, 0, 0], rtol=0, atol=1e-12)


# ---- 6. joint-speed limit ------------------------------------------------------

def test_velocity_coding_follows_the_limit():
    """velocity_limit = 2 pi: dtheta1 = pi sits 3 pi / (4 pi / 9) = 6.75 spacings from -2 pi."""
    from handreach.core import sensor as core
    sp = Config().replace("task", velocity_limit=2 * np.pi).sensor_params()
    x = np.empty(65)
    core.encode_inputs(np.array([1.0, 1.0, np.pi, 0.0]), 0.1, 0.1, 0.2, 0.2, sp, x)
    want = np.zeros(10)
    want[6], want[7] = 0.25, 0.75
    np.testing.assert_allclose(x[45:55], want, rtol=0, atol=1e-12)


def test_no_velocity_clip():
    state = np.array([1.0, 1.0, 3.1, 3.1])
    free = arm.step(state, (8.0, 4.0), 0.02)
    assert free[2] > np.pi
    for clip, want in ((True, np.pi), (False, free[2])):
        tp = Config().replace("task", velocity_clip=clip).task_params()
        s = state.copy()
        task.advance(s, 8.0, 4.0, 0.02, tp.velocity_limit, P, np.zeros(4))
        assert s[2] == want


# ---- the torque-change cost ([effort] change_weight) -----------------------------------

def test_torque_change_cost_by_hand():
    """w_c ((d tau1 / 8)^2 + (d tau2 / 4)^2) / dt: w_c = 2, d tau = (4, -2), dt = 0.02 -> 2 * 0.5 / 0.02 = 50."""
    ef = EffortParams(change_weight=2.0)
    assert task.torque_change_cost(4.0, -2.0, 0.0, 0.0, 0.02, ef, P) == pytest.approx(50.0, rel=1e-15)
    assert task.torque_change_cost(4.0, -2.0, 4.0, -2.0, 0.02, ef, P) == 0.0


def test_the_plant_step_pays_the_change_of_the_command_and_remembers_it():
    """From rest the previous command is 0; a held command costs nothing more after its first step."""
    params = BASE.replace("effort", change_weight=2.0).params()
    state, applied, dwell = at_rest(0.1, 0.1), np.zeros(task.N_APPLIED), np.zeros(1, np.int64)
    task.start_reach(applied, dwell)
    costs = [task.plant_step(state, 4.0, -2.0, 0.02, 0.25, 0.25, params, P, applied, dwell, np.zeros(4),
                             NO_RNG, False, 0.0, 4.0, -2.0)[1] for _ in range(3)]
    assert costs[0] == pytest.approx(50.0, rel=1e-15) and costs[1:] == [0.0, 0.0]
    assert list(applied[task.PREVIOUS_COMMAND:]) == [4.0, -2.0]
    both = BASE.replace("effort", weight=5.0, change_weight=2.0).params()
    task.start_reach(applied, dwell)
    cost = task.plant_step(at_rest(0.1, 0.1), 4.0, -2.0, 0.02, 0.25, 0.25, both, P, applied, dwell, np.zeros(4),
                           NO_RNG, False, 0.0, 4.0, -2.0)[1]
    assert cost == pytest.approx(50.0 + 5.0 * 0.5 * 0.02, rel=1e-15)   # both costs add


def test_charged_on_the_mean_the_costs_read_the_mean_command_and_the_plant_the_noisy_one():
    """Command (4, -2) sent, mean (2, -1) charged: effort 5 * ((2/8)^2 + (1/4)^2) * 0.02 = 0.0125 and
    change 2 * 0.125 / 0.02 = 12.5; the arm moves as under the command alone, the mean is remembered."""
    mean = BASE.replace("effort", weight=5.0, change_weight=2.0, charged_on="mean").params()
    sent = BASE.replace("effort", weight=5.0, change_weight=2.0).params()
    runs = {}
    for name, params in (("mean", mean), ("sent", sent)):
        state, applied, dwell = at_rest(0.1, 0.1), np.zeros(task.N_APPLIED), np.zeros(1, np.int64)
        cost = task.plant_step(state, 4.0, -2.0, 0.02, 0.25, 0.25, params, P, applied, dwell, np.zeros(4),
                               NO_RNG, False, 0.0, 2.0, -1.0)[1]
        runs[name] = state, applied, cost
    assert runs["mean"][2] == pytest.approx(0.0125 + 12.5, rel=1e-15)
    assert runs["sent"][2] == pytest.approx(5.0 * 0.5 * 0.02 + 50.0, rel=1e-15)   # the mean is ignored
    np.testing.assert_array_equal(runs["mean"][0], runs["sent"][0])
    assert list(runs["mean"][1][task.PREVIOUS_COMMAND:]) == [2.0, -1.0]


def test_the_charged_on_codes_follow_the_choices():
    assert Config().params().effort.charged_on == task.CHARGED_COMMAND
    assert Config().replace("effort", charged_on="mean").params().effort.charged_on == task.CHARGED_MEAN


def test_the_torque_change_cost_lowers_the_learners_signals_as_the_effort_cost_does():
    w_c = 0.01
    o0, o1, rnd0, tau0, got = two_steps(BASE.replace("effort", change_weight=w_c).params())
    c = w_c * ((tau0[0] / 8.0) ** 2 + (tau0[1] / 4.0) ** 2) / 0.02   # from a command of 0 at the start
    assert c > 0.0
    signal = (o1[0] - o0[0]) - c
    want = [o0[0] - 0.7 * (0.8 / 50.0 - signal), o0[1] + 2.0 * signal * rnd0[0], o0[2] + 2.0 * signal * rnd0[1]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_charged_on_the_mean_the_learner_pays_for_its_command_without_the_exploration_noise():
    """The same two steps: the cost is the change from 0 to the mean torque 2 tau_max (m - 1/2 clipped)."""
    w_c = 0.01
    o0, o1, rnd0, tau0, got = two_steps(BASE.replace("effort", change_weight=w_c, charged_on="mean").params())
    mean0 = np.array([8.0, 4.0]) * 2.0 * np.clip(o0[1:], -0.5, 0.5)
    assert not np.allclose(mean0, tau0)       # the noise moved the command: the two costs differ
    c = w_c * ((mean0[0] / 8.0) ** 2 + (mean0[1] / 4.0) ** 2) / 0.02
    signal = (o1[0] - o0[0]) - c
    want = [o0[0] - 0.7 * (0.8 / 50.0 - signal), o0[1] + 2.0 * signal * rnd0[0], o0[2] + 2.0 * signal * rnd0[1]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


# ---- exploration from a schedule (learner.fixed_amplitude_from) ------------------------

@pytest.mark.parametrize("trials, gain, want", [(99, 0.4, 0.6), (100, 0.4, 0.05), (5000, -3.0, 0.05),
                                                (5000, 0.99, 0.05)])
def test_from_the_schedules_trial_the_amplitude_is_the_floor_whatever_the_gain(trials, gain, want):
    params = BASE.replace("learner", fixed_amplitude_from=100).params()
    w_in, w_out = net(0, 0.5)
    ls = learner.initial_learner_state(50.0, 0.1)
    ls[GAIN], ls[learner.TRIALS] = gain, trials
    buf = learner.make_buffers(N_IN, N_HID)
    _, amplitude = learner.call_learning_step(at_rest(0.08, 0.1), 0.22, 0.2, 0.9, 0.3, w_in, w_out, ls, params, P,
                                         buf, NO_RNG)
    assert amplitude == pytest.approx(want, rel=1e-15)


def test_without_the_schedule_the_amplitude_follows_the_gain():
    w_in, w_out = net(0, 0.5)
    ls = learner.initial_learner_state(50.0, 0.1)
    ls[GAIN], ls[learner.TRIALS] = 0.4, 10**6
    _, amplitude = learner.call_learning_step(at_rest(0.08, 0.1), 0.22, 0.2, 0.9, 0.3, w_in, w_out, ls, BASE.params(), P,
                                         learner.make_buffers(N_IN, N_HID), NO_RNG)
    assert amplitude == pytest.approx(0.6, rel=1e-15)


# ---- learning on hold steps (stopping.hold_learning) -----------------------------------

HOLD = BASE.replace("stopping", dwell=1.0, speed=10.0)   # a long dwell; every touching step counts toward it


def _hold_step(config, dwell):
    """Two learning steps at rest on the target (touching, so the dwell counts): the second
    trains the first with ``dwell`` hold steps counted before it. Returns (w_out change of
    the second step, gain change, the recovered targets, o0, o1)."""
    params = config.params()
    w_in, w_out = net(0, 0.5)
    ls = learner.initial_learner_state(50.0, 0.1)
    ls[GAIN] = 0.4
    buf = learner.make_buffers(N_IN, N_HID)
    target = (0.15, 0.15)
    state = at_rest(*target)
    o0 = outputs(state, target, w_in, w_out)
    learner.call_learning_step(state, *target, 0.5, 0.5, w_in, w_out, ls, params, P, buf, NO_RNG)
    buf.dwell[0] = dwell
    before, gain = w_out.copy(), ls[GAIN]
    o1 = outputs(state, target, w_in, w_out)
    learner.call_learning_step(state, *target, 0.5, 0.5, w_in, w_out, ls, params, P, buf, NO_RNG)
    delta = w_out[N_HID] - before[N_HID]
    got = o0 + delta / (params.learner.learning_rate * (0.25 - o0 * o0))
    return delta, ls[GAIN] - gain, got, o0, o1


def test_the_hold_learning_codes_follow_the_choices():
    assert Config().replace("stopping", hold_learning="none").params().stopping.hold_learning == learner.HOLD_NONE
    assert Config().replace("stopping", hold_learning="td0").params().stopping.hold_learning == learner.HOLD_TD0
    assert Config().params().stopping.hold_learning == learner.HOLD_TS


def test_no_update_from_one_hold_state_to_the_next():
    delta, gain_change, *_ = _hold_step(HOLD.replace("stopping", hold_learning="none"), dwell=2)
    assert not delta.any() and gain_change == 0.0


def test_the_step_into_the_hold_is_still_trained():
    """With one hold state counted (this one), the step trained is the arrival: trained as every step."""
    _, _, got, _, _ = _hold_step(HOLD.replace("stopping", hold_learning="none"), dwell=1)
    _, _, want, _, _ = _hold_step(HOLD, dwell=1)
    np.testing.assert_array_equal(got, want)


def test_td0_from_one_hold_state_to_the_next():
    """V(t-1) -> V_p + eta (gamma V - V_p) with critic.gamma, on the hold step only; TS before it."""
    config = HOLD.replace("stopping", hold_learning="td0").replace("critic", gamma=0.9)
    _, _, got, o0, o1 = _hold_step(config, dwell=2)
    delta = 0.9 * o1[0] - o0[0]
    assert got[0] == pytest.approx(o0[0] + 0.7 * delta, abs=1e-10)
    _, _, ts, _, _ = _hold_step(HOLD.replace("critic", gamma=0.9), dwell=2)
    dv = o1[0] - o0[0]
    assert ts[0] == pytest.approx(o0[0] - 0.7 * (0.8 / 50.0 - dv), abs=1e-10)
