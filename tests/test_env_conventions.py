"""HandReach-v0's Gymnasium conventions: under gymnasium.make its TimeLimit is the one step
limit (the registration's, or the caller's, longer or shorter), and reset options are checked
(an unknown key, a start equal to the target, options that are not a dict refused)."""
import gymnasium
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

import handreach  # noqa: F401  (registers HandReach-v0)
from handreach.config import Config
from handreach.errors import HandreachError
from handreach.rl import ENV_ID, TASK_STEPS, HandReachEnv, HandReachVectorEnv

FAR = {"start": (0.0, 0.25), "target": (0.25, 0.05)}   # zero torque from rest there never reaches


def steps_until_truncated(env, limit=2000):
    """Steps of zero torque from rest at FAR until truncated (None: not within ``limit``);
    nothing else may end the episode."""
    env.reset(seed=0, options=FAR)
    for n in range(1, limit + 1):
        _, reward, terminated, truncated, _ = env.step(np.zeros(2))
        assert reward == 0.0 and not terminated
        if truncated:
            return n
    return None


def test_registration_limit_is_the_task_limit():
    assert gymnasium.spec(ENV_ID).max_episode_steps == TASK_STEPS == Config().max_steps == 200


@pytest.mark.parametrize("limit", [None, 500, 150])
def test_make_truncates_after_exactly_its_max_episode_steps(limit):
    """The default 200; 500, longer than the task's 4 s, is 500 (the env itself no longer ends it
    at 200); 150 shorter. The env under the TimeLimit has no limit of its own."""
    env = gymnasium.make(ENV_ID) if limit is None else gymnasium.make(ENV_ID, max_episode_steps=limit)
    assert isinstance(env, TimeLimit) and env.unwrapped.max_episode_steps is None
    want = 200 if limit is None else limit
    assert env.spec.max_episode_steps == want
    assert steps_until_truncated(env) == want
    assert steps_until_truncated(env) == want                       # and again after a reset


def test_make_follows_the_given_limit_not_the_config():
    """dt = 0.01 s: still the registration's 200 steps unless the config's 400 is given."""
    assert steps_until_truncated(gymnasium.make(ENV_ID, dt=0.01)) == 200
    assert steps_until_truncated(gymnasium.make(ENV_ID, dt=0.01, max_episode_steps=400)) == 400


def test_make_without_a_time_limit_never_truncates():
    """max_episode_steps=-1: Gymnasium adds no TimeLimit, and the env sets none."""
    assert steps_until_truncated(gymnasium.make(ENV_ID, max_episode_steps=-1), limit=1000) is None


def test_the_class_keeps_its_own_limit():
    assert steps_until_truncated(HandReachEnv()) == 200
    assert steps_until_truncated(HandReachEnv(max_episode_steps=500)) == 500
    assert steps_until_truncated(HandReachEnv(dt=0.01)) == 400


def test_make_vec_truncates_after_its_max_episode_steps():
    for kwargs, want in (({}, 200), ({"max_episode_steps": 500}, 500)):
        envs = gymnasium.make_vec(ENV_ID, num_envs=2, **kwargs)
        envs.reset(seed=0, options={"start": np.array([FAR["start"]] * 2), "target": np.array([FAR["target"]] * 2)})
        for n in range(1, want + 1):
            _, _, terminated, truncated, _ = envs.step(np.zeros((2, 2)))
            assert not terminated.any() and truncated.all() == (n == want)


@pytest.mark.parametrize("options, message", [
    ({"Start": (0.1, 0.1), "target": (0.2, 0.2)},
     "options key 'Start' is not allowed; allowed: start, target"),
    ({"start": (0.1, 0.1), "target": (0.2, 0.2), "seed": 3},
     "options key 'seed' is not allowed; allowed: start, target"),
    ({"start": (0.15, 0.12), "target": (0.15, 0.12)},
     "reset options: start (0.15, 0.12) equals target (0.15, 0.12); allowed: a start apart from the target"),
    ([(0.1, 0.1), (0.2, 0.2)],
     "reset options = [(0.1, 0.1), (0.2, 0.2)]: expected a dict with keys start, target, or None"),
])
def test_bad_reset_options_are_refused_in_one_line(options, message):
    for env in (HandReachEnv(), gymnasium.make(ENV_ID)):
        with pytest.raises(HandreachError) as error:
            env.reset(options=options)
        assert str(error.value) == message


def test_a_start_touching_the_target_is_still_allowed():
    """Touching, not equal: reached at once, as a pairs file allows."""
    env = HandReachEnv()
    env.reset(options={"start": (0.15, 0.15), "target": (0.17, 0.14)})
    assert env.step(np.zeros(2))[1:3] == (0.4, True)


def test_vector_env_refuses_bad_reset_options():
    vec = HandReachVectorEnv(2)
    starts, targets = np.array([(0.1, 0.2), (0.15, 0.12)]), np.array([(0.2, 0.1), (0.15, 0.12)])
    with pytest.raises(HandreachError) as error:
        vec.reset(options={"start": starts, "taget": targets})
    assert str(error.value) == "options key 'taget' is not allowed; allowed: reset_mask, start, target"
    with pytest.raises(HandreachError) as error:
        vec.reset(options={"start": starts, "target": targets})
    assert str(error.value) == ("reset options, arm 1: start (0.15, 0.12) equals target (0.15, 0.12); "
                                "allowed: a start apart from the target")
    with pytest.raises(HandreachError, match="expected a dict"):
        vec.reset(options="start")
