"""HandReach-v0: Gymnasium's checker, registration, the paper's reward and ends,
the step limit, the observation, the config forms, seeding, pickling, reset
options, the variants of the task, and agreement with the training core."""
import copy
import math
import pickle
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from gymnasium.wrappers import TimeLimit

import handreach  # noqa: F401  (registers HandReach-v0)
from handreach.config import Config
from handreach.core import arm as arm_core
from handreach.core import learner as learner_core
from handreach.errors import HandreachError
from handreach.analysis.evaluation import random_pairs, read_pairs
from handreach.rl import HandReachEnv, HandReachVectorEnv
from handreach.rl.hand_reach import ResetNeeded
from handreach.learning.policy import Policy
from handreach.learning.training import fresh_checkpoint

HUMAN_LIKE = Config.load("configs/human-like.toml")
L1 = L2 = 0.3
BASE = (-0.12, 0.0)
TAU_MAX = (8.0, 4.0)


def hand_of(th1, th2):
    """Forward kinematics written out from the paper's arm (Table 1; independent of the core):
    theta1 from +x, theta2 the elbow's clockwise flexion from link 1."""
    return (BASE[0] + L1 * math.cos(th1) + L2 * math.cos(th1 - th2),
            BASE[1] + L1 * math.sin(th1) + L2 * math.sin(th1 - th2))


@pytest.fixture(scope="module")
def policy():
    """A briefly trained network (20,000 trials): it reaches some pairs and fails others."""
    config = Config()
    ckpt = fresh_checkpoint(config)
    stats = np.zeros(learner_core.N_STATS)
    learner_core.run_trials(20_000, ckpt.w_in, ckpt.w_out, ckpt.learner_state, ckpt.rng_state,
                            config.params(), config.arm_params(), stats)
    return Policy(config, ckpt.w_in, ckpt.w_out)


@pytest.mark.parametrize("obs_mode, render_mode", [("inputs", None), ("raw", None), ("inputs", "rgb_array")])
def test_passes_gymnasium_check_env_with_its_render_check(obs_mode, render_mode):
    """check_env also makes the env in every declared render mode, "human" included, and
    renders it: made without a display, the human mode says so in one warning, and
    that is the only warning."""
    import matplotlib
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gymnasium.make("HandReach-v0", obs_mode=obs_mode, render_mode=render_mode).unwrapped)
    messages = [str(w.message) for w in caught]
    if matplotlib.get_backend().lower() == "agg":        # no display here
        assert len(messages) == 1 and "render_mode = 'human' needs a display" in messages[0], messages
        assert "\n" not in messages[0]
    else:
        assert messages == []


def outcome_of(reward, terminated, truncated, info):
    """The paper's outcome from Gymnasium's signals."""
    if terminated:
        assert info["is_success"] == (reward > 0)
        return "reached" if info["is_success"] else "penalty"
    assert not info["is_success"]
    return "timeout" if truncated else "continue"


def test_registered_on_import_and_by_module_prefix():
    env = gymnasium.make("HandReach-v0")
    assert isinstance(env.unwrapped, HandReachEnv)
    env = gymnasium.make("handreach:HandReach-v0", obs_mode="raw", dt=0.01)
    assert env.unwrapped.obs_mode == "raw" and env.unwrapped.dt == 0.01
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)
        env.step(env.action_space.sample())


def test_module_prefix_needs_no_import_and_import_stays_light():
    code = ("import sys, gymnasium\n"
            "env = gymnasium.make('handreach:HandReach-v0')\n"
            "assert type(env.unwrapped).__name__ == 'HandReachEnv'\n"
            "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_spaces():
    env = HandReachEnv()
    assert env.observation_space.shape == (65,) and env.observation_space.dtype == np.float32
    assert env.observation_space.low.min() == 0.0 and env.observation_space.high.max() == 1.0
    assert env.action_space.shape == (2,) and env.action_space.dtype == np.float32
    assert env.action_space.low.tolist() == [-1.0, -1.0] and env.action_space.high.tolist() == [1.0, 1.0]
    assert HandReachEnv(obs_mode="raw").observation_space.shape == (8,)


def test_observation_at_a_known_pair():
    env = HandReachEnv()
    obs, info = env.reset(options={"start": (0.06, 0.06), "target": (0.24, 0.24)})
    assert obs.dtype == np.float32
    cells = obs[:25].reshape(5, 5)   # [ix, iy]
    # Each square (side 0.06 m) centred on a cell corner covers a quarter of four cells.
    expected = np.zeros((5, 5))
    expected[0:2, 0:2] = 0.25        # hand over [0.03, 0.09]^2
    expected[3:5, 3:5] = 0.25        # target over [0.21, 0.27]^2
    np.testing.assert_allclose(cells, expected, atol=1e-6)
    # Triangular fields: each angle's 10 signals sum to 1; at rest both velocities sit
    # midway between the fields centred on -pi/9 and +pi/9.
    assert obs[25:35].sum() == pytest.approx(1.0, abs=1e-6)
    assert obs[35:45].sum() == pytest.approx(1.0, abs=1e-6)
    for block in (obs[45:55], obs[55:65]):
        np.testing.assert_allclose(block, [0, 0, 0, 0, 0.5, 0.5, 0, 0, 0, 0], atol=1e-6)
    assert info["start"].dtype == info["target"].dtype == np.float64
    assert info["start"] == pytest.approx((0.06, 0.06)) and info["target"].tolist() == [0.24, 0.24]


def test_raw_observation_is_the_state():
    env = HandReachEnv(obs_mode="raw")
    obs, _ = env.reset(options={"start": (0.1, 0.2), "target": (0.2, 0.1)})
    th1, th2 = obs[0], obs[1]
    assert hand_of(float(th1), float(th2)) == pytest.approx((0.1, 0.2), abs=1e-6)
    np.testing.assert_allclose(obs[2:], [0.0, 0.0, 0.1, 0.2, 0.2, 0.1], atol=1e-6)


def test_touching_slowly_is_rewarded_and_terminates():
    env = HandReachEnv()
    env.reset(options={"start": (0.15, 0.15), "target": (0.17, 0.14)})  # squares overlap, at rest
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert (reward, terminated, truncated, info) == (0.4, True, False, {"is_success": True})


def test_joint_limit_is_penalised_and_terminates():
    env = HandReachEnv()
    env.reset(options={"start": hand_of(1.0, 0.02), "target": (0.15, 0.15)})  # elbow almost straight
    for n in range(1, 50):
        _, reward, terminated, truncated, info = env.step(np.array([0.0, -1.0]))  # straighten further
        if terminated:
            break
        assert reward == 0.0 and info == {"is_success": False}
    assert (reward, truncated, info) == (-0.4, False, {"is_success": False})
    assert env.state[1] < 0.0


def steps_to_truncation(env, limit=2000):
    """Zero torque from rest at a pair far apart: the arm stays put until the episode is truncated."""
    env.reset(options={"start": (0.0, 0.25), "target": (0.25, 0.05)})
    start = env.unwrapped.state
    for n in range(1, limit + 1):
        _, reward, terminated, truncated, info = env.step(np.zeros(2))
        assert reward == 0.0 and not terminated and info == {"is_success": False}
        if truncated:
            break
    np.testing.assert_array_equal(env.unwrapped.state, start)
    return n if truncated else None


def test_episode_limit():
    """Made directly: task.max_time / dt of the env's own config, or max_episode_steps to the
    class. gymnasium.make: its TimeLimit alone, after the registration's 200 or the caller's
    max_episode_steps, not the config's (tests/test_env_conventions.py)."""
    assert Config().max_steps == 200                                 # 4 s / 0.02 s
    env = gymnasium.make("HandReach-v0")
    assert env.spec.max_episode_steps == 200 and isinstance(env, TimeLimit)
    assert env.unwrapped.max_episode_steps is None and steps_to_truncation(env) == 200
    assert steps_to_truncation(gymnasium.make("HandReach-v0", config={"task": {"max_time": 2.0}},
                                              max_episode_steps=100)) == 100
    assert steps_to_truncation(gymnasium.make("HandReach-v0", config=HUMAN_LIKE)) == 200
    assert steps_to_truncation(gymnasium.make("HandReach-v0", max_episode_steps=50)) == 50
    assert steps_to_truncation(HandReachEnv(dt=0.01)) == 400
    assert steps_to_truncation(HandReachEnv(max_episode_steps=500)) == 500
    assert steps_to_truncation(HandReachEnv(config={"task": {"max_time": 10.0}})) == 500
    for bad in (0, 2.5, True):
        with pytest.raises(HandreachError, match="max_episode_steps"):
            HandReachEnv(max_episode_steps=bad)


def test_actions_clip_and_scale_to_tau_max_like_the_core_step():
    """A fixed action sequence gives the states of the core's RK4 step plus velocity clipping."""
    config = Config()
    p = config.arm_params()
    env = HandReachEnv(config)
    env.reset(options={"start": (0.05, 0.25), "target": (0.25, 0.05)})
    state = env.state
    out = np.empty(4)
    actions = np.random.default_rng(1).uniform(-1.5, 1.5, size=(200, 2))
    for n, a in enumerate(actions, start=1):
        tau = np.clip(a, -1.0, 1.0) * TAU_MAX
        arm_core.rk4_step(state, tau[0], tau[1], 0.02, p, out)
        state = np.concatenate([out[:2], np.clip(out[2:], -math.pi, math.pi)])
        _, _, terminated, truncated, _ = env.step(a)
        np.testing.assert_array_equal(env.state, state)
        assert not truncated
        if terminated:
            break
    assert n > 10


@pytest.mark.parametrize("dt", [0.02, 0.01])
def test_network_driven_env_matches_policy_reach(policy, dt):
    """Actions a = 2 clip(m, -0.5, 0.5) from the network reproduce core.rollout exactly."""
    env = HandReachEnv(policy.config, dt=dt)
    outcomes = set()
    for hx, hy, tx, ty in random_pairs(policy.config, 12, seed=3):
        reach = policy.reach((hx, hy), (tx, ty), dt=dt)
        env.reset(options={"start": (hx, hy), "target": (tx, ty)})
        states = [env.unwrapped.state]
        while True:
            _, m1, m2 = policy.outputs(env.unwrapped.state, (tx, ty))
            action = 2.0 * np.clip([m1, m2], -0.5, 0.5)
            _, reward, terminated, truncated, info = env.step(action)
            states.append(env.unwrapped.state)
            if terminated or truncated:
                break
        np.testing.assert_array_equal(np.array(states), reach.states)
        assert outcome_of(reward, terminated, truncated, info) == reach.outcome
        assert reward == {"reached": 0.4, "penalty": -0.4, "timeout": 0.0}[reach.outcome]
        outcomes.add(reach.outcome)
    assert "reached" in outcomes and len(outcomes) >= 2


def test_same_seed_same_episodes_and_np_random_is_the_only_source():
    def run(env, seed):
        obs, _ = env.reset(seed=seed)
        seq = [obs]
        actions = np.random.default_rng(0).uniform(-1, 1, size=(300, 2))
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            seq.append(obs)
            if term or trunc:
                seq.append(env.reset()[0])   # unseeded: continues the seeded stream
        return np.array(seq)

    a, b, c = [run(gymnasium.make("HandReach-v0"), seed) for seed in (5, 5, 6)]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0])
    e1, e2 = HandReachEnv(), HandReachEnv()
    e1.np_random = np.random.default_rng(42)
    e2.np_random = np.random.default_rng(42)
    data_equivalence(e1.reset()[1], e2.reset()[1])


def test_seeded_rollouts_are_identical():
    """Gymnasium's own determinism test (tests/envs/test_envs.py), episodes ending included."""
    env1, env2 = gymnasium.make("HandReach-v0"), gymnasium.make("HandReach-v0")
    assert data_equivalence(env1.reset(seed=7), env2.reset(seed=7), exact=True)
    env1.action_space.seed(7)
    ends = 0
    for _ in range(600):
        action = env1.action_space.sample()
        step1, step2 = env1.step(action), env2.step(action)
        assert data_equivalence(step1, step2, exact=True)
        if step1[2] or step1[3]:
            ends += 1
            assert data_equivalence(env1.reset(seed=ends), env2.reset(seed=ends), exact=True)
    assert ends > 3


@pytest.mark.parametrize("clone", [lambda env: pickle.loads(pickle.dumps(env)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])
def test_pickled_or_copied_env_continues_the_same_episode(clone):
    env = gymnasium.make("HandReach-v0", render_mode="rgb_array")
    env.reset(seed=3)
    for a in np.random.default_rng(3).uniform(-0.3, 0.3, size=(5, 2)):
        env.step(a)
    twin = clone(env)
    assert twin.unwrapped is not env.unwrapped
    np.testing.assert_array_equal(twin.render(), env.render())
    for a in np.random.default_rng(4).uniform(-1, 1, size=(300, 2)):
        step1, step2 = env.step(a), twin.step(a)
        assert data_equivalence(step1, step2, exact=True)
        if step1[2] or step1[3]:
            assert data_equivalence(env.reset(), twin.reset(), exact=True)   # the same np_random stream


def test_start_range_setting():
    env = HandReachEnv(start_radius=0.08)
    env.reset(seed=0)
    for _ in range(200):
        _, info = env.reset()
        (sx, sy), (tx, ty) = info["start"], info["target"]
        assert abs(sx - tx) <= 0.08 + 1e-9 and abs(sy - ty) <= 0.08 + 1e-9
        assert not (abs(sx - tx) < 0.06 and abs(sy - ty) < 0.06)   # never starts touching
        assert 0.03 < tx < 0.27 and 0.03 < ty < 0.27
    far = 0.0
    env = HandReachEnv()
    env.reset(seed=0)
    for _ in range(200):
        (sx, sy), (tx, ty) = (lambda i: (i["start"], i["target"]))(env.reset()[1])
        assert -0.09 <= sx <= 0.39 and -0.09 <= sy <= 0.39
        assert (sx + 0.12) ** 2 + sy ** 2 <= 0.6 ** 2 + 1e-12
        far = max(far, abs(sx - tx), abs(sy - ty))
    assert far > 0.2


def test_config_is_a_config_a_dict_or_a_toml_path(tmp_path):
    assert HandReachEnv(config=Config().replace("task", max_time=2.0)).max_episode_steps == 100
    env = gymnasium.make("HandReach-v0", config={"task": {"max_time": 2.0}, "arm": {"tau_max1": 6.0}})
    assert env.unwrapped.config.task.max_time == 2.0 and env.unwrapped.config.arm.tau_max1 == 6.0
    assert env.unwrapped.config.max_steps == 100
    path = tmp_path / "short.toml"
    path.write_text("[task]\nmax_time = 1.0\n")
    assert HandReachEnv(config=path).config.task.max_time == 1.0
    assert HandReachEnv(config=str(path)).config.task.max_time == 1.0
    with pytest.raises(HandreachError, match="unknown key task.max_tme"):
        HandReachEnv(config={"task": {"max_tme": 1.0}})
    with pytest.raises(HandreachError, match="cannot read"):
        HandReachEnv(config=tmp_path / "missing.toml")
    with pytest.raises(HandreachError, match="a dict"):
        HandReachEnv(config=42)


def test_errors_are_value_errors():
    """Gymnasium and Python users catch ValueError for bad arguments."""
    assert issubclass(HandreachError, ValueError)
    with pytest.raises(ValueError, match="obs_mode"):
        gymnasium.make("HandReach-v0", obs_mode="pixels")


@pytest.mark.parametrize("kwargs", [dict(obs_mode="pixels"), dict(start_radius=0.05), dict(start_radius=float("nan")),
                                    dict(dt=0.5), dict(render_mode="ansi")])
def test_bad_settings_raise(kwargs):
    with pytest.raises(HandreachError):
        HandReachEnv(**kwargs)


def test_bad_reset_options_and_actions_raise():
    env = HandReachEnv()
    with pytest.raises(HandreachError, match="both"):
        env.reset(options={"start": (0.1, 0.1)})
    with pytest.raises(HandreachError, match="expected \\(x, y\\)"):
        env.reset(options={"start": 0.1, "target": (0.1, 0.1)})
    env.reset(seed=0)
    with pytest.raises(HandreachError):
        env.step(np.array([np.nan, 0.0]))


@pytest.mark.parametrize("start, target", [((0.9, 0.9), (0.1, 0.1)), ((5, 5), (0.1, 0.1)),
                                           ((0.1, 0.1), (5, 5)), ((0.1, 0.1), (1e300, 0.1)),
                                           ((0.1, 0.1), (0.1, -0.01))])
def test_reset_options_follow_the_rule_of_a_pairs_file(start, target, tmp_path):
    """A start out of reach, a target outside the visual field: refused with the pairs
    file's own words (pairs.check_pair), one line."""
    path = tmp_path / "pairs.csv"
    path.write_text(f"hand_x,hand_y,target_x,target_y\n{start[0]},{start[1]},{target[0]},{target[1]}\n")
    with pytest.raises(HandreachError) as from_file:
        read_pairs(path, Config())
    reason = str(from_file.value).split(": line 2: ")[1]
    with pytest.raises(HandreachError) as from_env:
        HandReachEnv().reset(options={"start": start, "target": target})
    assert str(from_env.value) == f"reset options: {reason}" and "\n" not in reason
    vec = HandReachVectorEnv(2)
    with pytest.raises(HandreachError) as from_vec:
        vec.reset(options={"start": np.array([(0.1, 0.2), start]), "target": np.array([(0.2, 0.1), target])})
    assert str(from_vec.value) == f"reset options, arm 1: {reason}"


@pytest.mark.parametrize("start, target", [((0.1, 0.1), (float("nan"), 0.1)), ((float("inf"), 0.1), (0.1, 0.1))])
def test_reset_options_must_be_finite(start, target):
    with pytest.raises(HandreachError, match="is not a finite number"):
        HandReachEnv().reset(options={"start": start, "target": target})


def test_step_outside_an_episode_is_a_reset_needed_error():
    """Before the first reset and after an end (reached, penalty, truncation) step() raises, in
    one line, Gymnasium's ResetNeeded (also a HandreachError) instead of moving the arm on."""
    env = HandReachEnv(max_episode_steps=3)
    with pytest.raises(ResetNeeded, match=r"before reset\(\)"):
        env.step(np.zeros(2))
    env.reset(options={"start": (0.15, 0.15), "target": (0.17, 0.14)})
    assert env.step(np.zeros(2))[2]                                  # reached at once
    state = env.state
    with pytest.raises(gymnasium.error.ResetNeeded, match=r"ended \(reached at step 1\): call reset\(\) first"):
        env.step(np.zeros(2))
    np.testing.assert_array_equal(env.state, state)
    env.reset(options={"start": (0.0, 0.25), "target": (0.25, 0.05)})
    for _ in range(3):
        truncated = env.step(np.zeros(2))[3]
    assert truncated
    with pytest.raises(HandreachError, match="truncated after max_episode_steps = 3 steps"):
        env.step(np.zeros(2))
    env.reset(seed=1)
    env.step(np.zeros(2))                                            # a reset starts a new episode


def test_effort_is_paid_in_the_reward():
    """[effort] weight 2: each step's reward is -2 ((a1)^2 + (a2)^2) dt, the learner's cost of the command
    (tau / tau_max = a); at the reach the reward is 0.4 minus that step's cost."""
    env = HandReachEnv(config={"effort": {"weight": 2.0}})
    env.reset(options={"start": (0.0, 0.25), "target": (0.25, 0.05)})
    for a in ((0.5, -0.25), (1.0, 1.0), (-2.0, 0.0)):
        reward = env.step(np.array(a))[1]
        a1, a2 = np.clip(a, -1, 1)
        assert reward == pytest.approx(-2.0 * (a1 * a1 + a2 * a2) * 0.02, rel=1e-15, abs=0)
    env.reset(options={"start": (0.15, 0.15), "target": (0.17, 0.14)})
    _, reward, terminated, _, info = env.step(np.array([0.1, 0.0]))
    assert terminated and info["is_success"] and reward == pytest.approx(0.4 - 2.0 * 0.01 * 0.02, rel=1e-15)


def test_the_stop_at_rest_ends_the_episode_after_its_dwell():
    """[stopping] dwell 0.1 s at dt 0.02 s: touching at rest is rewarded after 5 steps, not at once;
    at dt 0.01 s after 10 (the dwell counted in the env's own steps, as evaluation counts it)."""
    for dt, steps in ((0.02, 5), (0.01, 10)):
        env = HandReachEnv(config={"stopping": {"dwell": 0.1, "speed": 0.05, "from_trial": 10**6}}, dt=dt)
        env.reset(options={"start": (0.15, 0.15), "target": (0.17, 0.14)})
        ends = [env.step(np.zeros(2))[1:4] for _ in range(steps)]
        assert ends[:-1] == [(0.0, False, False)] * (steps - 1) and ends[-1] == (0.4, True, False)


def test_human_like_config_runs_every_variant():
    """configs/human-like.toml (actuator lag, no joint-speed clip, stopping curriculum) is made, not refused."""
    env = gymnasium.make("HandReach-v0", config=HUMAN_LIKE)
    env.reset(seed=0)
    env.step(np.array([1.0, -1.0]))
    assert env.unwrapped.applied_torque[0] == pytest.approx(8.0 * (1 - math.exp(-0.02 / 0.04)), rel=1e-12)
    assert np.isinf(HandReachEnv(HUMAN_LIKE, obs_mode="raw").observation_space.high[2])


@pytest.mark.parametrize("variant", [["--config", "configs/human-like.toml"],
                                     ["--set", "stopping.dwell=0.1", "--set", "stopping.speed=0.05"]],
                         ids=["human-like", "stop at rest"])
def test_sb3_ppo_trains_and_is_evaluated_on_a_variant(tmp_path, variant):
    """handreach baseline: PPO on HandReach-v0 with configs/human-like.toml and with an at-rest end,
    not refused; its folder evaluated as a run's (evaluation.json from the same evaluate_policy)."""
    pytest.importorskip("stable_baselines3")
    import json

    from handreach.cli import main
    out = tmp_path / "ppo"
    assert main(["baseline", "--algo", "ppo", "--steps", "512", "--out", str(out), "--n-eval", "8",
                 "--curve-pairs", "4", "--set", "n_steps=64", "--set", "batch_size=64", *variant]) == 0
    assert json.loads((out / "baseline.json").read_text())["steps"] == 512
    saved = Config.load(out / "config.toml")
    assert saved.actuator.time_constant == 0.04 if "--config" in variant else saved.stopping.dwell == 0.1
    assert json.loads((out / "evaluation.json").read_text())["n"] == 8


def test_the_env_refuses_exactly_the_settings_it_does_not_simulate(monkeypatch):
    """Every setting but the learner's own effort.charged_on is simulated; one marked otherwise (``setting``'s env=False) is
    refused off its default, by both environments, in one line naming it and its default."""
    import dataclasses

    from handreach.config import SECTIONS
    fields = {f"{name}.{f.name}": f for name, cls in SECTIONS.items() for f in dataclasses.fields(cls)}
    assert [key for key, f in fields.items() if not f.metadata["env"]] == ["effort.charged_on"]
    with pytest.raises(HandreachError, match=r"^HandReach-v0 does not simulate effort.charged_on = 'mean'; "
                                             r"allowed: only the default \(effort.charged_on = 'command'\)$"):
        HandReachEnv(Config().replace("effort", change_weight=0.01, charged_on="mean"))
    f = fields["actuator.time_constant"]
    monkeypatch.setattr(f, "metadata", {**f.metadata, "env": False})
    HandReachEnv(Config().replace("noise", constant=0.1))
    lagged = Config().replace("actuator", time_constant=0.04)
    for make in (lambda: HandReachEnv(lagged), lambda: HandReachVectorEnv(2, lagged)):
        with pytest.raises(HandreachError, match=r"^HandReach-v0 does not simulate actuator.time_constant = 0.04; "
                                                 r"allowed: only the default \(actuator.time_constant = 0.0\)$"):
            make()
