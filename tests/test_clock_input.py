"""The time since the trial's start as an input (task.clock_seen), on hand-computed cases.

With task.clock_seen the network sees k dt / task.max_time after k steps of dt, clipped
to [0, 1] and localised over [0, 1] (10 triangle fields 1/9 apart by default) after every
other input. The learner, the greedy rollout and HandReach-v0 must code the same state at
the same time identically: each keeps its own step count (the learner's buffers, the
rollout's loop index, the environment's arms.steps) and hands it to the one coding.
"""
import math

import numpy as np
import pytest

from handreach.config import Config
from handreach.core import learner, network, rollout, task
from handreach.core import sensor as core
from handreach.errors import HandreachError
from handreach.model import arm

CLOCK = Config().replace("task", clock_seen=True)
P = CLOCK.arm_params()
STATE = np.array([1.0, 1.0, 0.0, 0.0])
NO_RNG = np.zeros(4, np.uint64)


def encoded(config, clock, held=0.0):
    x = np.full(config.n_inputs, np.nan)       # every entry must be written
    core.encode_inputs(STATE, 0.1, 0.1, 0.2, 0.2, config.sensor_params(), x, np.zeros(2), held, clock)
    return x


def test_the_clock_adds_ten_inputs_after_every_other():
    assert Config().n_inputs == 65 and CLOCK.n_inputs == 75
    everything = CLOCK.replace("actuator", time_constant=0.04, seen=True).replace("stopping", dwell=0.1, seen=True)
    assert everything.n_inputs == 65 + 20 + 10 + 10
    # The time held (0.4 of the dwell: fields 3 and 4) stays where it was; the clock comes after it.
    x = encoded(everything, 0.0, held=0.4)
    np.testing.assert_allclose(x[85:95], [0, 0, 0, 0.4, 0.6, 0, 0, 0, 0, 0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(x[95:105], [1.0] + [0.0] * 9)
    # The paper's 65 inputs are unchanged by the clock.
    np.testing.assert_array_equal(encoded(CLOCK, 0.37)[:65], encoded(Config(), 0.0))


def test_at_the_start_the_first_clock_field_is_one():
    assert task.clock_fraction(0, 0.02, CLOCK.task_params()) == 0.0
    np.testing.assert_array_equal(encoded(CLOCK, 0.0)[65:], [1.0] + [0.0] * 9)


def test_at_half_the_time_limit_the_code_is_the_hand_computed_one():
    """Step 100 of 0.02 s in a 4 s limit: 0.5, 4.5 spacings (1/9) from 0: fields 4 and 5 carry 0.5 each;
    Gaussian fields exp(-(4.5 - k)^2 / 2). At evaluation's dt (0.01 s) the same time is step 200."""
    tp = CLOCK.task_params()
    assert CLOCK.task.max_time == 4.0 and CLOCK.max_steps == 200
    assert task.clock_fraction(100, 0.02, tp) == 0.5
    assert task.clock_fraction(200, 0.01, tp) == 0.5
    want = np.zeros(10)
    want[4] = want[5] = 0.5
    np.testing.assert_allclose(encoded(CLOCK, 0.5)[65:], want, rtol=0, atol=1e-12)
    gaussian = CLOCK.replace("task", localization="gaussian")
    np.testing.assert_allclose(encoded(gaussian, 0.5)[65:], [math.exp(-0.5 * (4.5 - k) ** 2) for k in range(10)],
                               rtol=1e-12, atol=0)
    # 30 steps: 0.6 s of 4 s = 0.15, 1.35 spacings: fields 1 and 2 carry 0.65 and 0.35.
    want = np.zeros(10)
    want[1], want[2] = 0.65, 0.35
    np.testing.assert_allclose(encoded(CLOCK, task.clock_fraction(30, 0.02, tp))[65:], want, rtol=0, atol=1e-12)


def test_past_the_time_limit_the_clock_stays_at_one():
    tp = CLOCK.task_params()
    assert task.clock_fraction(250, 0.02, tp) == 1.0
    np.testing.assert_array_equal(encoded(CLOCK, 1.0)[65:], [0.0] * 9 + [1.0])


def test_off_by_default_and_left_out_of_old_runs_fingerprints():
    from handreach.config import added_settings
    assert Config().task.clock_seen is False and Config().sensor_params().clock_input is False
    assert added_settings()[("task", "clock_seen")] is False
    assert "clock_seen = true" in CLOCK.to_toml()
    import tomllib
    assert Config.from_dict(tomllib.loads(CLOCK.to_toml()), "test").task.clock_seen is True


def test_the_gradient_learner_refuses_the_clock_in_one_line():
    pytest.importorskip("torch")
    from handreach.gradient.arm import TorchPlant
    with pytest.raises(HandreachError, match=r"^task.clock_seen = true: .*allowed: false$") as caught:
        TorchPlant(CLOCK, 0.01)
    assert "\n" not in str(caught.value)


# ---- one state, one time: the learner, the rollout and the environment agree --------

K = 7      # the step at which the three are compared
START, TARGET = (0.06, 0.08), (0.22, 0.2)


def weights():
    g = np.random.default_rng(5)
    return g.uniform(-1.0, 1.0, (CLOCK.n_inputs + 1, 20)), g.uniform(-0.5, 0.5, (21, 3))


def greedy_learner_params():
    """The learner's Params with back-propagation off, so that with draws u = 0.5 (no
    exploration) its trial is the greedy rollout's reach under the same weights."""
    params = CLOCK.params()
    return params._replace(learner=params.learner._replace(learning_rate=0.0))


def learner_inputs_at(k, w_in, w_out):
    """The learner's dense inputs at its (k+1)-th step of a trial, and its state there."""
    params = greedy_learner_params()
    ls = learner.initial_learner_state(50.0, 0.1)
    buf = learner.make_buffers(CLOCK.n_inputs, 20)
    th1, th2 = arm.joint_angles(*START)
    state = np.array([th1, th2, 0.0, 0.0])
    learner.start_trial(buf)
    for _ in range(k):
        assert learner.call_learning_step(state, *TARGET, 0.5, 0.5, w_in, w_out, ls, params, P, buf, NO_RNG)[0] \
            == task.CONTINUE
    assert buf.flags[learner.TRIAL_STEP] == k
    before = state.copy()
    learner.call_learning_step(state, *TARGET, 0.5, 0.5, w_in, w_out, ls, params, P, buf, NO_RNG)
    # after a step that continues, x_prev holds this step's inputs at the indices active_prev lists
    n = buf.flags[learner.N_ACTIVE_PREV]
    dense = np.zeros(CLOCK.n_inputs)
    dense[buf.active_prev[:n]] = buf.x_prev[buf.active_prev[:n]]
    return dense, before


def value_of(x, w_in, w_out):
    out = np.zeros(3)
    network.forward(x, w_in, w_out, np.zeros(len(x), np.int64), np.zeros(w_in.shape[1]), out)
    return out[0]


def test_the_learner_the_rollout_and_the_env_code_the_same_state_and_time_alike():
    from handreach.rl import HandReachEnv
    w_in, w_out = weights()
    dt = CLOCK.task.dt
    x_learner, state_learner = learner_inputs_at(K, w_in, w_out)
    # the hand-computed clock: 7 steps of 0.02 s in 4 s = 0.035, 0.315 spacings from field 0
    np.testing.assert_allclose(x_learner[65:], [0.685, 0.315] + [0.0] * 8, rtol=0, atol=1e-12)

    # The rollout: its state after K steps is the learner's, and its value there is the
    # network's at the learner's inputs (the clock included: see the last assertion).
    n = 20
    states, torques, values = np.zeros((n + 1, 4)), np.zeros((n, 2)), np.zeros(n)
    _, steps = rollout.rollout(*START, *TARGET, dt, n, w_in, w_out, CLOCK.rollout_params(dt), P,
                               states, torques, values, rollout.NO_NOISE)
    assert steps > K
    np.testing.assert_array_equal(states[K], state_learner)
    assert values[K] == pytest.approx(value_of(x_learner, w_in, w_out), rel=0, abs=1e-12)

    # The environment driven by the rollout's torques: the same state after K steps, the same inputs.
    env = HandReachEnv(CLOCK, dt=dt)
    obs, _ = env.reset(options={"start": START, "target": TARGET})
    np.testing.assert_array_equal(obs[65:], np.float32([1.0] + [0.0] * 9))
    for k in range(K):
        obs, *_ = env.step(torques[k] / np.array([P.tau_max1, P.tau_max2]))
    assert env.unwrapped.elapsed_steps == K
    np.testing.assert_allclose(env.unwrapped.state, state_learner, rtol=0, atol=1e-9)
    np.testing.assert_allclose(obs, x_learner, rtol=0, atol=1e-6)     # float32 observations

    # The value compared above does see the clock: the same inputs a step later differ.
    later = x_learner.copy()
    later[65:] = encoded(CLOCK, task.clock_fraction(K + 1, dt, CLOCK.task_params()))[65:]
    assert abs(value_of(later, w_in, w_out) - values[K]) > 1e-6


def test_a_new_trial_starts_the_learners_clock_again():
    w_in, w_out = weights()
    params = greedy_learner_params()
    buf = learner.make_buffers(CLOCK.n_inputs, 20)
    ls = learner.initial_learner_state(50.0, 0.1)
    state = np.array([*arm.joint_angles(*START), 0.0, 0.0])
    for _ in range(3):
        learner.call_learning_step(state, *TARGET, 0.5, 0.5, w_in, w_out, ls, params, P, buf, NO_RNG)
    assert buf.flags[learner.TRIAL_STEP] == 3
    learner.start_trial(buf)
    assert buf.flags[learner.TRIAL_STEP] == 0


def test_a_learning_run_with_the_clock_trains_its_75_inputs():
    """run_trials accepts the 75-input network, changes the clock's weights, refuses 65 inputs."""
    params = CLOCK.params()
    g = np.random.default_rng(1)
    w_in = g.uniform(-1.0, 1.0, (76, 20))
    w_out = np.zeros((21, 3))
    before = w_in.copy()
    ls = learner.initial_learner_state(CLOCK.learner.n_max_start, CLOCK.curriculum.radius_start)
    rng = np.array([1, 2, 3, 4], np.uint64)
    stats = np.zeros(learner.N_STATS)
    assert learner.run_trials(20, w_in, w_out, ls, rng, params, P, stats) == learner.RUN_OK
    assert not np.array_equal(w_in[65:75], before[65:75])
    assert learner.run_trials(1, np.zeros((66, 20)), w_out, ls, rng, params, P, stats) == learner.RUN_WRONG_INPUTS
