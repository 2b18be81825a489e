"""HandReach-v0's clock option: the time since the episode began, appended to the observation in
the sensor's code of a joint angle (10 triangle or Gaussian fields over [0, task.max_time]),
checked against codes computed here by hand; off by default."""
import math

import numpy as np
import pytest

from handreach.config import Config
from handreach.errors import HandreachError
from handreach.rl.hand_reach import HandReachEnv
from handreach.rl.vector import HandReachVectorEnv

REST = np.zeros(2)   # no torque: the arm stays at rest, so no episode ends before its step limit


def one_hot(k):
    code = np.zeros(10, np.float32)
    code[k] = 1.0
    return code


def test_the_clock_is_the_triangle_code_of_the_time_computed_by_hand():
    env = HandReachEnv(clock="elapsed")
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
            # t = 50 x 0.02 = 1 s; fields 4/9 s apart: 1 / (4/9) = 2.25, so field 2 is 1 - 0.25, field 3 is 0.25
            want = np.zeros(10, np.float32)
            want[2], want[3] = 0.75, 0.25
            assert np.array_equal(obs[65:], want)
        if k == 100:
            # t = 2 s = 4.5 spacings: fields 4 and 5 at 0.5 each
            want = np.zeros(10, np.float32)
            want[4], want[5] = 0.5, 0.5
            assert np.array_equal(obs[65:], want)
    assert truncated and not terminated and env.elapsed_steps == 200
    assert np.array_equal(obs[65:], one_hot(9))    # t = 4 s = task.max_time: the last field alone


def test_the_gaussian_clock_past_the_horizon_and_at_another_dt():
    config = Config().replace("task", localization="gaussian")
    env = HandReachEnv(config, clock="elapsed", dt=0.01, max_episode_steps=450)
    obs, _ = env.reset(seed=1)
    assert np.array_equal(obs[65:], np.array([math.exp(-0.5 * k * k) for k in range(10)], np.float32))
    for _ in range(100):   # 100 x 0.01 s: the same 1 s as 50 steps of 0.02 s, 2.25 spacings
        obs, *_ = env.step(REST)
    assert np.array_equal(obs[65:], np.array([math.exp(-0.5 * (2.25 - k) ** 2) for k in range(10)], np.float32))
    for _ in range(350):   # 4.5 s, past the 4 s horizon: coded as the horizon itself
        obs, *_ = env.step(REST)
    assert np.array_equal(obs[65:], np.array([math.exp(-0.5 * (9 - k) ** 2) for k in range(10)], np.float32))


def test_the_raw_state_gets_the_same_clock_and_the_vector_env_each_arm_its_own():
    env = HandReachEnv(obs_mode="raw", clock="elapsed")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (18,) and np.array_equal(obs[8:], one_hot(0))
    vec = HandReachVectorEnv(3, clock="elapsed")
    single = HandReachEnv(clock="elapsed")
    obs, _ = vec.reset(seed=7)
    assert obs.shape == (3, 75)
    alone, _ = single.reset(seed=8)   # arm 1 of the vector env is seeded 7 + 1
    assert np.array_equal(obs[1], alone)
    for _ in range(30):
        obs, *_ = vec.step(np.zeros((3, 2)))
        alone, *_ = single.step(REST)
    assert np.array_equal(obs[1], alone)
    # arm 0 reset alone starts its clock anew; the others go on
    obs, _ = vec.reset(options={"reset_mask": np.array([True, False, False])})
    assert np.array_equal(obs[0, 65:], one_hot(0)) and np.array_equal(obs[1], alone)


@pytest.mark.parametrize("clock", ["Elapsed", "elapsed+left", None])
def test_another_clock_is_a_one_line_error_naming_the_allowed(clock):
    with pytest.raises(HandreachError, match=r"clock = .* is not allowed; allowed: 'none', 'elapsed'") as info:
        HandReachEnv(clock=clock)
    assert "\n" not in str(info.value)
    with pytest.raises(HandreachError, match="clock = "):
        HandReachVectorEnv(2, clock=clock)


def test_the_config_setting_is_checked_and_off_by_default():
    assert Config().ppo.clock == "none" and Config().ppo.policy == "mlp"
    with pytest.raises(HandreachError, match="ppo.clock") as info:
        Config().with_overrides(["ppo.clock=later"])
    assert "elapsed" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(HandreachError, match="ppo.policy") as info:
        Config().with_overrides(["ppo.policy=gru"])
    assert "lstm" in str(info.value)


def test_gymnasium_make_passes_the_clock_and_sb3_check_env_accepts_it():
    import warnings

    import gymnasium
    check_env = pytest.importorskip("stable_baselines3.common.env_checker").check_env
    env = gymnasium.make("HandReach-v0", clock="elapsed")
    assert env.observation_space.shape == (75,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
