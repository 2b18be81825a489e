"""HandReach-v0's one time input, task.clock_seen: the time since the episode began over
task.max_time, clipped to [0, 1] and coded over [0, 1] by the sensor's own localisation (10
triangle or Gaussian fields after every other input), checked against codes computed here by
hand; in the raw state too, in the vector env, through gymnasium.make; off by default."""
import math

import numpy as np
import pytest

from handreach.config import Config
from handreach.errors import HandreachError
from handreach.rl.hand_reach import HandReachEnv
from handreach.rl.vector import HandReachVectorEnv

REST = np.zeros(2)   # no torque: the arm stays at rest, so no episode ends before its step limit
CLOCK = Config().replace("task", clock_seen=True)


def one_hot(k):
    code = np.zeros(10, np.float32)
    code[k] = 1.0
    return code


def fields(*pairs):
    code = np.zeros(10, np.float32)
    for k, value in pairs:
        code[k] = value
    return code


def test_the_clock_is_the_triangle_code_of_the_time_computed_by_hand():
    env = HandReachEnv(CLOCK)
    plain = HandReachEnv()
    assert env.observation_space.shape == (75,) and plain.observation_space.shape == (65,)
    obs, _ = env.reset(seed=3)
    base, _ = plain.reset(seed=3)
    assert np.array_equal(obs[:65], base)          # the sensor's inputs as without a clock
    assert np.array_equal(obs[65:], one_hot(0))    # t = 0: the first field alone
    for k in range(1, 201):
        obs, _, terminated, truncated, _ = env.step(REST)
        base, *_ = plain.step(REST)
        assert np.array_equal(obs[:65], base) and env.observation_space.contains(obs)
        if k == 50:
            # t = 50 x 0.02 = 1 s = 0.25 of 4 s; fields 1/9 apart: 2.25 spacings, field 2 is 0.75, field 3 0.25
            np.testing.assert_allclose(obs[65:], fields((2, 0.75), (3, 0.25)), rtol=0, atol=1e-6)
        if k == 100:
            # t = 2 s = 0.5 = 4.5 spacings: fields 4 and 5 at 0.5 each
            np.testing.assert_allclose(obs[65:], fields((4, 0.5), (5, 0.5)), rtol=0, atol=1e-6)
    assert truncated and not terminated and env.elapsed_steps == 200
    np.testing.assert_allclose(obs[65:], one_hot(9), rtol=0, atol=1e-6)   # t = 4 s = task.max_time: the last


def test_the_gaussian_clock_past_the_limit_and_at_another_dt():
    config = CLOCK.replace("task", localization="gaussian")
    env = HandReachEnv(config, dt=0.01, max_episode_steps=450)
    obs, _ = env.reset(seed=1)
    assert np.array_equal(obs[65:], np.array([math.exp(-0.5 * k * k) for k in range(10)], np.float32))
    for _ in range(100):   # 100 x 0.01 s: the same 1 s as 50 steps of 0.02 s, 2.25 spacings
        obs, *_ = env.step(REST)
    np.testing.assert_allclose(obs[65:], [math.exp(-0.5 * (2.25 - k) ** 2) for k in range(10)], rtol=0, atol=1e-6)
    for _ in range(350):   # 4.5 s, past the 4 s limit: clipped to 1, the limit itself
        obs, *_ = env.step(REST)
    np.testing.assert_allclose(obs[65:], [math.exp(-0.5 * (9 - k) ** 2) for k in range(10)], rtol=0, atol=1e-6)


def test_the_raw_state_gets_the_same_clock_and_the_vector_env_each_arm_its_own():
    raw, inputs = HandReachEnv(CLOCK, obs_mode="raw"), HandReachEnv(CLOCK)
    assert HandReachEnv(obs_mode="raw").observation_space.shape == (8,)    # no clock without clock_seen
    assert raw.observation_space.shape == (18,)
    obs, _ = raw.reset(seed=0)
    seen, _ = inputs.reset(seed=0)
    assert np.array_equal(obs[8:], one_hot(0)) and raw.observation_space.contains(obs)
    for _ in range(37):
        obs, *_ = raw.step(REST)
        seen, *_ = inputs.step(REST)
    # the raw state's clock is the inputs' own fields, bit for bit, and not the start's
    assert np.array_equal(obs[8:], seen[65:]) and not np.array_equal(obs[8:], one_hot(0))
    vec = HandReachVectorEnv(3, CLOCK)
    single = HandReachEnv(CLOCK)
    obs, _ = vec.reset(seed=7)
    assert obs.shape == (3, 75) and vec.single_observation_space.shape == (75,)
    alone, _ = single.reset(seed=8)   # arm 1 of the vector env is seeded 7 + 1
    assert np.array_equal(obs[1], alone)
    for _ in range(30):
        obs, *_ = vec.step(np.zeros((3, 2)))
        alone, *_ = single.step(REST)
    assert np.array_equal(obs[1], alone) and not np.array_equal(obs[1, 65:], one_hot(0))
    # arm 0 reset alone starts its clock anew; the others go on
    obs, _ = vec.reset(options={"reset_mask": np.array([True, False, False])})
    assert np.array_equal(obs[0, 65:], one_hot(0)) and np.array_equal(obs[1], alone)


@pytest.mark.parametrize("make", [lambda: HandReachEnv(clock="elapsed"), lambda: HandReachVectorEnv(2, clock="elapsed")])
def test_the_env_has_no_clock_argument_of_its_own(make):
    # One time input, the config's: the separate env option is gone, not silently ignored.
    with pytest.raises(TypeError, match="clock"):
        make()


def test_the_config_has_one_clock_off_by_default():
    assert Config().task.clock_seen is False and Config().ppo.policy == "mlp"
    with pytest.raises(HandreachError, match="ppo.clock") as info:
        Config().with_overrides(["ppo.clock=elapsed"])
    assert "\n" not in str(info.value)
    with pytest.raises(HandreachError, match="ppo.policy") as info:
        Config().with_overrides(["ppo.policy=gru"])
    assert "lstm" in str(info.value)


def test_gymnasium_make_carries_the_clock_and_sb3_check_env_accepts_it():
    import warnings

    import gymnasium
    check_env = pytest.importorskip("stable_baselines3.common.env_checker").check_env
    from handreach.rl import register_envs
    register_envs()
    env = gymnasium.make("HandReach-v0", config=CLOCK)
    assert env.observation_space.shape == (75,)
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs[65:], one_hot(0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    raw = gymnasium.make("HandReach-v0", config=CLOCK, obs_mode="raw")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(raw, warn=True)
