"""One plant/task step for every consumer: for each variant of the task (the paper's,
actuator lag, the lag seen, the second-order actuator, motor noise, no joint-speed
clip, the stop at rest, the effort cost, the human-like config), the same torques
give the same states, to the last bit, in the learner's step, the greedy rollout,
HandReachEnv and HandReachVectorEnv; the same outcome at the same step, the env's
reward is the learner's (reward or penalty minus the command's effort cost) and its
observation is the learner's input. Motor noise is one fixed sequence: each consumer
draws it from the same xoshiro state, the env's episode stream."""
import math

import numpy as np
import pytest

from handreach.config import Config
from handreach.core import arm as arm_core
from handreach.core import learner, rollout, task
from handreach.rl import HandReachEnv, HandReachVectorEnv

HUMAN_LIKE = Config.load("configs/human-like.toml")

VARIANTS = {
    "paper": Config(),
    "actuator lag": Config().replace("actuator", time_constant=0.04),
    "actuator seen": Config().replace("actuator", time_constant=0.04, seen=True),
    "second-order actuator": Config().replace("actuator", activation_time_constant=0.035, time_constant=0.04),
    "motor noise": Config().replace("noise", signal_dependent=0.2, constant=0.05),
    "no velocity clip": Config().replace("task", velocity_clip=False),
    "stop at rest": Config().replace("stopping", dwell=0.1, speed=0.1),
    "stopping curriculum": Config().replace("stopping", dwell=0.1, speed=0.1, from_trial=5000, ramp_trials=1000),
    "time held seen": Config().replace("stopping", dwell=0.1, speed=0.1, seen=True),
    "effort": Config().replace("effort", weight=2.0),
    "torque-change cost": Config().replace("effort", change_weight=0.01),
    "human-like": HUMAN_LIKE,
    "all at once": HUMAN_LIKE.replace("noise", signal_dependent=0.2, constant=0.05)
                             .replace("effort", weight=2.0, change_weight=0.01).replace("actuator", seen=True),
}

# (start, target, exploring): a far pair with the learner's exploration (large torques,
# the joint-speed clip and the penalty come into play) and a pair touching from the
# start without exploration (tiny torques: the hand rests on the target, the stop counts).
PAIRS = [((0.0, 0.25), (0.25, 0.05), True), ((0.15, 0.15), (0.17, 0.14), False),
         ((0.05, 0.05), (0.2, 0.22), True)]
SEED = 21


def weights(config, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1.0, 1.0, (config.n_inputs + 1, config.learner.hidden)),
            rng.uniform(-0.05, 0.05, (config.learner.hidden + 1, 3)))


def learner_reach(config, start, target, exploring, noise):
    """The learner's own step (``learning_step``) from rest, exploration drawn from a fixed
    sequence and motor noise from ``noise``; the stopping rule as at its curriculum's end.
    Returns states, actions (a = 2 clip(m + rnd, -0.5, 0.5)), the learner's inputs per step
    (dense, None where the step ended the trial) and its costs, and the outcome."""
    params, p = config.params(), config.arm_params()
    w_in, w_out = weights(config, 1)
    ls = learner.initial_learner_state(config.learner.n_max_start, config.curriculum.radius_start)
    ls[learner.TRIALS] = task.curriculum_end(params.stopping)
    buf = learner.make_buffers(config.n_inputs, config.learner.hidden)
    learner.start_trial(buf)
    th1, th2 = arm_core.joint_angles(*start, p)
    state = np.array([th1, th2, 0.0, 0.0])
    draws = np.random.default_rng(3).random((config.max_steps, 2)) if exploring else \
        np.full((config.max_steps, 2), 0.5)            # rnd = A (2u - 1)^3 = 0
    rng = noise.copy()
    states, actions, inputs, costs, outcome = [state.copy()], [], [], [], task.TIMEOUT
    for u1, u2 in draws:
        result, _ = learner.call_learning_step(state, *target, u1, u2, w_in, w_out, ls, params, p, buf, rng)
        states.append(state.copy())
        actions.append([task.motion_to_torque(buf.out[1], buf.rnd[0], 1.0),
                        task.motion_to_torque(buf.out[2], buf.rnd[1], 1.0)])
        if result == task.CONTINUE:
            dense = np.zeros(config.n_inputs)
            idx = buf.active_prev[:buf.flags[learner.N_ACTIVE_PREV]]
            dense[idx] = buf.x_prev[idx]
            inputs.append(dense)
            costs.append(buf.cost_prev[0])
        else:
            outcome = result
            break
    return np.array(states), np.array(actions), inputs, costs, outcome


def env_reach(env, start, target, actions, seed):
    """HandReachEnv from the pair, stepped with ``actions`` until the episode ends."""
    obs, _ = env.reset(seed=seed, options={"start": start, "target": target})
    noise = env.noise_state
    states, observations, rewards = [env.state], [obs], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        states.append(env.state)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    outcome = (task.REACHED if info["is_success"] else task.PENALTY) if terminated else task.TIMEOUT
    return np.array(states), observations, rewards, outcome, noise


def final_reward(config, outcome, actions):
    """What the learner's value is trained toward at a trial's end: reward or penalty minus
    the cost of the last command (``core.task.effort_cost`` and ``torque_change_cost`` from
    the command before it; 0 without [effort])."""
    final = config.task.reward if outcome == task.REACHED else config.task.penalty
    p, ef, dt = config.arm_params(), config.params().effort, config.task.dt
    torques = [(task.action_torque(a[0], p.tau_max1), task.action_torque(a[1], p.tau_max2)) for a in actions[-2:]]
    previous = torques[0] if len(torques) == 2 else (0.0, 0.0)
    cost = task.effort_cost(*torques[-1], dt, ef, p) if ef.weight > 0.0 else 0.0
    if ef.change_weight > 0.0:
        cost += task.torque_change_cost(*torques[-1], *previous, dt, ef, p)
    return final - cost if cost else final


@pytest.fixture(scope="module")
def runs():
    """Every variant's learner, env and rollout reaches over PAIRS, computed once."""
    return {name: [run_pair(config, *pair, seed=SEED + k) for k, pair in enumerate(PAIRS)]
            for name, config in VARIANTS.items()}


def run_pair(config, start, target, exploring, seed):
    env = HandReachEnv(config)
    env.reset(seed=seed, options={"start": start, "target": target})
    noise = env.noise_state                   # the episode stream every consumer draws its noise from
    learned = learner_reach(config, start, target, exploring, noise)
    stepped = env_reach(env, start, target, learned[1], seed)
    return dict(config=config, start=start, target=target, seed=seed, noise=noise, learned=learned, stepped=stepped)


@pytest.mark.parametrize("name", VARIANTS)
def test_the_env_steps_as_the_learner(runs, name):
    for run in runs[name]:
        config = run["config"]
        l_states, actions, inputs, costs, l_outcome = run["learned"]
        e_states, observations, rewards, e_outcome, noise = run["stepped"]
        np.testing.assert_array_equal(noise, run["noise"])              # the same stream at the same reset
        np.testing.assert_array_equal(e_states, l_states)               # to the last bit
        assert e_outcome == l_outcome and len(rewards) == len(actions)
        # The env's reward: minus the learner's cost on each step that went on, and at the end
        # what the learner's value is trained toward.
        assert rewards[:-1] == [-c for c in costs[:len(rewards) - 1]]
        if l_outcome != task.TIMEOUT:
            assert rewards[-1] == final_reward(config, l_outcome, actions)
        # The env's observation after each step is the learner's input at the next.
        for k, x in enumerate(inputs):
            np.testing.assert_array_equal(observations[k], x.astype(np.float32))


@pytest.mark.parametrize("name", VARIANTS)
def test_the_rollout_steps_as_the_env(runs, name):
    """The greedy rollout's own torques, fed to the env as actions, give the rollout's states."""
    for run in runs[name]:
        config, start, target = run["config"], run["start"], run["target"]
        dt = config.task.dt
        p = config.arm_params()
        w_in, w_out = weights(config, 1)
        n_max = config.max_steps
        states, torques, values = np.zeros((n_max + 1, 4)), np.zeros((n_max, 2)), np.zeros(n_max)
        outcome, n = rollout.rollout(*start, *target, dt, n_max, w_in, w_out, config.rollout_params(dt), p,
                                     states, torques, values, run["noise"].copy())
        actions = torques[:n] / [p.tau_max1, p.tau_max2]
        np.testing.assert_array_equal(actions * [p.tau_max1, p.tau_max2], torques[:n])   # exact: tau_max 8, 4
        e_states, _, _, e_outcome, _ = env_reach(HandReachEnv(config), start, target, actions, run["seed"])
        np.testing.assert_array_equal(e_states, states[:n + 1])
        assert e_outcome == outcome


@pytest.mark.parametrize("name", VARIANTS)
def test_the_vector_env_steps_as_the_env(runs, name):
    """All pairs as the arms of one HandReachVectorEnv (arm i seeded SEED + i, as the single
    envs were), each with the learner's actions: each arm's states, rewards and end as the env's."""
    pairs = runs[name]
    config = pairs[0]["config"]
    vec = HandReachVectorEnv(len(pairs), config)
    vec.reset(seed=SEED, options={"start": np.array([r["start"] for r in pairs]),
                                  "target": np.array([r["target"] for r in pairs])})
    np.testing.assert_array_equal(vec.noise_states, [r["noise"] for r in pairs])
    lengths = [len(r["learned"][1]) for r in pairs]
    states, rewards, ends = [[vec.states[i]] for i in range(len(pairs))], [[] for _ in pairs], [None] * len(pairs)
    for k in range(max(lengths)):
        actions = np.array([r["learned"][1][k] if k < lengths[i] else (0.0, 0.0) for i, r in enumerate(pairs)])
        _, reward, terminated, truncated, _ = vec.step(actions)
        for i in range(len(pairs)):
            if k < lengths[i]:
                states[i].append(vec.states[i])
                rewards[i].append(reward[i])
                if terminated[i] or truncated[i]:
                    ends[i] = k + 1
    for i, run in enumerate(pairs):
        e_states, _, e_rewards, _, _ = run["stepped"]
        np.testing.assert_array_equal(np.array(states[i]), e_states)
        assert rewards[i] == e_rewards and ends[i] == lengths[i]


def test_the_variants_change_the_reaches(runs):
    """The parity above is not vacuous: each variant moves the arm (or pays, or stops) otherwise."""
    def far_states(name):
        return runs[name][0]["learned"][0]
    paper = far_states("paper")
    for name in ("actuator lag", "second-order actuator", "motor noise", "human-like"):
        n = min(len(paper), len(far_states(name)))
        assert not np.array_equal(far_states(name)[:n], paper[:n]), name
    assert np.abs(far_states("no velocity clip")[:, 2:]).max() > math.pi >= np.abs(paper[:, 2:]).max()
    assert min(runs["effort"][0]["stepped"][2]) < 0.0                     # every step pays for its command
    # Touching at rest from the start: the paper rewards at once, the stop after its 0.1 s dwell (5 steps).
    assert len(runs["paper"][1]["learned"][1]) == 1 and runs["paper"][1]["learned"][4] == task.REACHED
    assert len(runs["stop at rest"][1]["learned"][1]) == 5 and runs["stop at rest"][1]["learned"][4] == task.REACHED
    assert len(runs["stopping curriculum"][1]["learned"][1]) == 5
    assert any(np.any(obs[-20:] > 0) for obs in runs["actuator seen"][0]["stepped"][1][1:])   # the torque is seen


def test_motor_noise_off_in_the_env_is_the_plain_step():
    """motor_noise=False steps a noisy config without noise: as the paper's env, and no draws."""
    noisy = VARIANTS["motor noise"]
    actions = np.random.default_rng(5).uniform(-1, 1, (30, 2))
    quiet = HandReachEnv(noisy, motor_noise=False)
    got = env_reach(quiet, (0.1, 0.1), (0.2, 0.2), actions, 4)
    want = env_reach(HandReachEnv(), (0.1, 0.1), (0.2, 0.2), actions, 4)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(quiet.noise_state, got[4])
