"""HandReachVectorEnv against N single HandReachEnv in Gymnasium's own SyncVectorEnv."""
import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import handreach  # noqa: F401  (registers HandReach-v0)
from handreach.envs import HandReachEnv, HandReachVectorEnv
from handreach.errors import HandreachError


def run_both(n, steps, seed, **kwargs):
    """Step the compiled vector env and SyncVectorEnv(HandReachEnv x n) with the same actions."""
    vec = HandReachVectorEnv(n, **kwargs)
    ref = SyncVectorEnv([lambda: HandReachEnv(**kwargs) for _ in range(n)])
    assert ref.metadata["autoreset_mode"] == vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs_v, _ = vec.reset(seed=seed)
    obs_r, _ = ref.reset(seed=seed)
    np.testing.assert_array_equal(obs_v, obs_r)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, n, 2))
    ends = 0
    for a in actions:
        got = vec.step(a)
        want = ref.step(a)
        for g, w in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(g, w)
        ends += int(np.sum(got[2] | got[3]))
    return vec, ends


def test_equals_single_envs_through_autoresets():
    vec, ends = run_both(6, 500, seed=11)
    assert ends > 10   # many autoresets were compared
    assert vec.observation_space.shape == (6, 65) and vec.action_space.shape == (6, 2)


def test_equals_single_envs_with_raw_obs_small_start_range_and_eval_dt():
    _, ends = run_both(4, 300, seed=3, obs_mode="raw", start_radius=0.08, dt=0.01)
    assert ends > 0


def test_truncations_agree():
    # Zero torque at rest keeps every arm still until the step limit (200 steps at 0.02 s).
    vec = HandReachVectorEnv(3)
    ref = SyncVectorEnv([lambda: HandReachEnv() for _ in range(3)])
    vec.reset(seed=2)
    ref.reset(seed=2)
    zeros = np.zeros((3, 2))
    for n in range(1, 203):
        got, want = vec.step(zeros), ref.step(zeros)
        for g, w in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(g, w)
        if n == 200:
            assert got[3].all() and not got[2].any()
        if n == 201:   # the next step resets: reward 0, no flags
            assert not got[3].any() and not got[2].any() and not got[1].any()


def test_make_vec_uses_the_compiled_vector_env():
    envs = gymnasium.make_vec("HandReach-v0", num_envs=5)
    assert isinstance(envs.unwrapped, HandReachVectorEnv) and envs.num_envs == 5
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (5, 65) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)


def test_reset_mask_and_given_pairs():
    vec = HandReachVectorEnv(3, obs_mode="raw")
    starts = np.array([[0.06, 0.06], [0.1, 0.2], [0.2, 0.25]])
    targets = np.array([[0.24, 0.24], [0.2, 0.1], [0.05, 0.05]])
    obs, _ = vec.reset(options={"start": starts, "target": targets})
    np.testing.assert_allclose(obs[:, 4:6], starts, atol=1e-6)
    np.testing.assert_allclose(obs[:, 6:8], targets, atol=1e-6)
    before = vec.states
    obs, _ = vec.reset(seed=4, options={"reset_mask": np.array([False, True, False])})
    after = vec.states
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.array_equal(after[1], before[1])
    single = HandReachEnv(obs_mode="raw")
    single_obs, _ = single.reset(seed=4 + 1)      # arm i is seeded with seed + i
    np.testing.assert_array_equal(obs[1], single_obs)


def test_bad_input_raises():
    with pytest.raises(HandreachError):
        HandReachVectorEnv(0)
    vec = HandReachVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(HandreachError):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(HandreachError):
        vec.reset(options={"start": np.zeros((2, 2))})
