"""HandReachVectorEnv against N ``gymnasium.make("HandReach-v0")`` in Gymnasium's own
SyncVectorEnv: observations, rewards, flags and infos (keys, masks, dtypes)."""
import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import handreach  # noqa: F401  (registers HandReach-v0)
from handreach.config import Config
from handreach.rl import HandReachEnv, HandReachVectorEnv
from handreach.errors import HandreachError


def assert_infos_equal(got: dict, want: dict):
    assert sorted(got) == sorted(want)
    for key in want:
        assert got[key].dtype == want[key].dtype, key
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)


def run_both(n, steps, seed, max_episode_steps=None, **kwargs):
    """Step the compiled vector env and SyncVectorEnv(gymnasium.make x n) with the same actions."""
    vec = HandReachVectorEnv(n, max_episode_steps=max_episode_steps, **kwargs)
    ref = SyncVectorEnv([lambda: gymnasium.make("HandReach-v0", max_episode_steps=max_episode_steps, **kwargs)
                         for _ in range(n)])
    assert ref.metadata["autoreset_mode"] == vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs_v, info_v = vec.reset(seed=seed)
    obs_r, info_r = ref.reset(seed=seed)
    np.testing.assert_array_equal(obs_v, obs_r)
    assert_infos_equal(info_v, info_r)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, n, 2))
    ends = successes = 0
    for a in actions:
        got = vec.step(a)
        want = ref.step(a)
        for g, w in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(g, w)
        assert_infos_equal(got[4], want[4])
        ends += int(np.sum(got[2] | got[3]))
        successes += int(np.sum(got[4].get("is_success", 0)))
    vec.successes = successes
    return vec, ends


def test_equals_single_envs_through_autoresets():
    vec, ends = run_both(6, 500, seed=11)
    assert ends > 10   # many autoresets were compared
    assert vec.observation_space.shape == (6, 65) and vec.action_space.shape == (6, 2)


def test_equals_single_envs_with_raw_obs_small_start_range_and_eval_dt():
    _, ends = run_both(4, 300, seed=3, obs_mode="raw", start_radius=0.08, dt=0.01, max_episode_steps=400)
    assert ends > 0


def test_equals_single_envs_with_every_variant():
    """Actuator lag, no joint-speed clip, the stop at rest, motor noise and effort (each arm's
    noise from its own episode stream) through autoresets, as N single envs."""
    config = (Config.load("configs/human-like.toml").replace("noise", signal_dependent=0.1, constant=0.05)
              .replace("effort", weight=1.0).replace("stopping", dwell=0.06))
    vec, ends = run_both(4, 400, seed=9, config=config, start_radius=0.08, max_episode_steps=60)
    assert ends > 8


def test_infos_through_successes_and_time_limits():
    """Short episodes (30 steps) at a small start range: reaches, truncations and autoresets."""
    vec, ends = run_both(8, 200, seed=5, start_radius=0.07, max_episode_steps=30)
    assert ends >= 8 * 200 // 31 and vec.successes > 0


def test_step_infos_mark_successes_and_autoresets():
    vec = HandReachVectorEnv(2, obs_mode="raw")
    starts = np.array([[0.15, 0.15], [0.0, 0.25]])
    targets = np.array([[0.17, 0.14], [0.25, 0.05]])    # arm 0 touches at rest; arm 1 is far
    _, info = vec.reset(options={"start": starts, "target": targets})
    np.testing.assert_allclose(info["start"], starts, atol=1e-12)
    np.testing.assert_array_equal(info["target"], targets)
    _, rewards, terminated, _, info = vec.step(np.zeros((2, 2)))
    assert rewards.tolist() == [0.4, 0.0] and terminated.tolist() == [True, False]
    assert sorted(info) == ["_is_success", "is_success"]
    assert info["is_success"].tolist() == [True, False] and info["_is_success"].all()
    _, _, _, _, info = vec.step(np.zeros((2, 2)))       # arm 0 is autoreset
    assert info["_is_success"].tolist() == [False, True] and info["_start"].tolist() == [True, False]
    assert info["is_success"].tolist() == [False, False]
    assert info["start"][1].tolist() == [0.0, 0.0] and info["start"][0].tolist() != [0.0, 0.0]


def test_truncations_agree():
    # Zero torque at rest keeps every arm still until the step limit (200 steps at 0.02 s).
    vec = HandReachVectorEnv(3)
    ref = SyncVectorEnv([lambda: gymnasium.make("HandReach-v0") for _ in range(3)])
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
    assert envs.unwrapped.max_steps == 200                     # the registration's max_episode_steps
    assert gymnasium.make_vec("HandReach-v0", num_envs=2, max_episode_steps=50).unwrapped.max_steps == 50
    # make_vec: the registration's 200, as gymnasium.make's TimeLimit; made directly: the config's max_time / dt.
    assert gymnasium.make_vec("HandReach-v0", num_envs=2, config={"task": {"max_time": 1.0}}).unwrapped.max_steps == 200
    assert HandReachVectorEnv(2, config={"task": {"max_time": 1.0}}).max_steps == 50
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (5, 65) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)


def test_config_is_a_config_a_dict_or_a_toml_path(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text("[task]\nmax_time = 1.0\n")
    for config in ({"task": {"max_time": 1.0}}, path, str(path)):
        vec = HandReachVectorEnv(2, config=config)
        assert vec.config.task.max_time == 1.0 and vec.max_steps == 50     # 1 s / 0.02 s
    with pytest.raises(HandreachError, match="unknown section"):
        HandReachVectorEnv(2, config={"tsk": {}})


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
    with pytest.raises(HandreachError, match="max_episode_steps"):
        HandReachVectorEnv(2, max_episode_steps=0)
    with pytest.raises(HandreachError, match="render_mode = 'human' is not supported; allowed: None, 'rgb_array'"):
        HandReachVectorEnv(2, render_mode="human")
    vec = HandReachVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(HandreachError, match=r"expected shape \(2, 2\), got shape \(3, 2\)"):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(HandreachError):
        vec.reset(options={"start": np.zeros((2, 2))})


def test_a_non_finite_action_is_named_not_its_shape():
    vec = HandReachVectorEnv(3)
    vec.reset(seed=0)
    actions = np.zeros((3, 2))
    actions[1, 0] = actions[2, 1] = np.nan
    with pytest.raises(HandreachError) as exc:
        vec.step(actions)
    message = str(exc.value)
    assert "2 value(s) not finite, the first at arm 1, joint 0 (nan)" in message and "shape" not in message


def test_make_vec_renders_rgb_array_frames_of_each_arm():
    """gymnasium.make_vec(..., render_mode="rgb_array"): one frame per arm, each the single env's."""
    envs = gymnasium.make_vec("HandReach-v0", num_envs=4, render_mode="rgb_array")
    assert envs.render_mode == "rgb_array" and envs.metadata["render_fps"] == 50.0
    envs.reset(seed=8)
    envs.step(np.full((4, 2), 0.5))
    frames = envs.render()
    assert len(frames) == 4 and all(f.shape == (320, 600, 3) and f.dtype == np.uint8 for f in frames)
    for i in (0, 3):
        single = gymnasium.make("HandReach-v0", render_mode="rgb_array")
        single.reset(seed=8 + i)
        single.step(np.full(2, 0.5))
        np.testing.assert_array_equal(frames[i], single.render())
    assert not np.array_equal(frames[0], frames[3])
