"""PPO policies that can time a reach: task.clock_seen (the task's time input, which the env's
observation carries in training and at evaluation alike) and ppo.policy = 'lstm' (sb3-contrib's
RecurrentPPO, its actor LSTM run in numpy). Tiny budgets: a few hundred environment steps."""
import json
import os
import signal

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")
sb3_contrib = pytest.importorskip("sb3_contrib")

from handreach.cli import main  # noqa: E402
from handreach.config import Config  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.analysis.evaluation import random_pairs  # noqa: E402
from handreach.learning.runs import load_config  # noqa: E402
from handreach.rl import baselines, learner_folder  # noqa: E402
from handreach.rl.baseline_folder import NumpyPolicy, load_reacher  # noqa: E402
from handreach.rl.hand_reach import HandReachEnv  # noqa: E402
from test_learners import curve_without_times  # noqa: E402

# 2 environments x 64 steps: 2 rollouts of 128 steps; an LSTM of 16 units.
TINY = dict(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, steps=256, curve_pairs=5, lstm_size=16)
N_EVAL = 6


def sets(clock=False, **changes):
    return sum((["--set", f"ppo.{k}={v}"] for k, v in {**TINY, **changes}.items()),
               ["--set", "training.learner=ppo", "--set", f"task.clock_seen={str(clock).lower()}"])


def lstm_config(clock=False, **ppo):
    return Config().replace("training", learner="ppo").replace("task", clock_seen=clock) \
        .replace("ppo", **{**TINY, "policy": "lstm", **ppo})


def shaken(model, scale):
    """The model's weights moved away from their start (PPO's action layer starts near 0)."""
    with torch.no_grad():
        torch.manual_seed(0)
        for weights in model.policy.parameters():
            weights.add_(torch.randn_like(weights) * scale)
    return model


@pytest.mark.parametrize("clock", [False, True])
def test_the_numpy_lstm_acts_as_recurrent_ppo_predict_step_by_step(clock):
    """Four episodes in HandReach-v0, SB3's predict carrying its LSTM state and NumpyPolicy its own
    (with task.clock_seen both see the same 75-input observation, the clock in it)."""
    config = lstm_config(n_envs=1, lstm_size=32, clock=clock)
    model = shaken(baselines.make_model("ppo", config, seed=1, settings=dict(baselines.settings_for("ppo"), n_envs=1)),
                   0.15)
    assert type(model).__name__ == "RecurrentPPO"
    arrays = baselines.policy_arrays(model)
    assert not any(k.startswith("clock/") for k in arrays) and "lstm_actor/weight_ih_l0" in arrays
    assert arrays["lstm_actor/weight_ih_l0"].shape == (128, 75 if clock else 65)
    policy = NumpyPolicy("ppo", arrays, n_inputs=config.n_inputs)
    assert policy.lstm is not None and policy.memory_width == 64 and policy.clock is None
    env = HandReachEnv(config)
    actions_seen, worst = [], 0.0
    for episode in range(4):
        obs, _ = env.reset(seed=episode)
        state, start = None, np.array([True])
        act = policy.begin(1, env.dt)
        for _ in range(100):
            want, state = model.predict(obs[None], state=state, episode_start=start, deterministic=True)
            got = act(obs[None])
            worst = max(worst, float(np.abs(got - want).max()))
            actions_seen.append(want[0])
            # a tenth of the action: the arm moves, slowly enough that the episodes last
            obs, _, terminated, truncated, _ = env.step(0.1 * want[0])
            start = np.array([False])
            if terminated or truncated:
                break
    actions_seen = np.array(actions_seen)
    assert len(actions_seen) > 200     # long enough episodes for the memory and the clock to matter
    # the check means something: actions inside the clip, and varying along an episode
    assert (np.abs(actions_seen) < 1).mean() > 0.5 and actions_seen.std(axis=0).min() > 0.01
    assert worst < 1e-6, worst


def test_the_memory_makes_the_numpy_actions_differ_from_a_fresh_state():
    """The LSTM's state is carried: the same observation gets another action after a step."""
    config = lstm_config(n_envs=1, lstm_size=8)
    model = shaken(baselines.make_model("ppo", config, seed=2, settings=dict(baselines.settings_for("ppo"), n_envs=1)),
                   0.3)
    policy = NumpyPolicy("ppo", baselines.policy_arrays(model))
    obs = np.random.default_rng(0).uniform(0, 1, (1, 65)).astype(np.float32)
    act = policy.begin(1, 0.02)
    first, second = act(obs), act(obs)
    assert np.abs(first - second).max() > 1e-3
    with pytest.raises(HandreachError, match="policy.begin"):
        policy(obs)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Two tiny runs through 'handreach train': MLP PPO with a clock, and LSTM PPO with a clock."""
    root = tmp_path_factory.mktemp("timed")
    out = {"mlp": root / "mlp", "lstm": root / "lstm"}
    for policy, folder in out.items():
        extra = {} if policy == "mlp" else {"policy": "lstm"}
        assert main(["train", "--out", str(folder), *sets(clock=True, **extra), "--n-eval", str(N_EVAL),
                     "--quiet"]) == 0
    return out


@pytest.mark.parametrize("policy", ["mlp", "lstm"])
def test_a_timed_folder_evaluates_as_its_sb3_model_in_the_env_with_the_clock(folders, policy):
    """The folder's evaluation (policy.npz in numpy, in the env of the folder's config, whose
    observations carry the clock) reaches every pair as the SB3 model does acting in HandReach-v0
    with task.clock_seen at the evaluation's dt. The test loads model.zip with SB3 itself to get
    that model; handreach never does."""
    out = folders[policy]
    record = json.loads((out / "baseline.json").read_text())
    assert "clock" not in record and record.get("policy", "mlp") == policy
    config = load_config(out)
    assert config.task.clock_seen and config.n_inputs == 75
    cls = sb3_contrib.RecurrentPPO if policy == "lstm" else __import__("stable_baselines3").PPO
    model = cls.load(out / "model.zip", device="cpu")
    reacher = load_reacher(out)
    assert reacher.policy.clock is None and (reacher.policy.lstm is not None) == (policy == "lstm")
    first = reacher.policy.layers[0][0] if policy == "mlp" else reacher.policy.lstm[0]
    assert first.shape[0] == 75    # the network's first layer is fed the observation's clock
    pairs = random_pairs(config, N_EVAL, config.evaluation.seed)
    dt = config.task.eval_dt
    steps = round(config.task.max_time / dt)
    outcomes = []
    for start, target in zip(pairs[:, :2], pairs[:, 2:]):
        env = HandReachEnv(config, dt=dt, max_episode_steps=steps, motor_noise=False)
        assert env.observation_space.shape == (75,)
        obs, _ = env.reset(options={"start": start, "target": target})
        states, state, begin = [env.state], None, np.array([True])
        outcome = "timeout"
        for _ in range(steps):
            if policy == "lstm":
                action, state = model.predict(obs[None], state=state, episode_start=begin, deterministic=True)
            else:
                action, _ = model.predict(obs[None], deterministic=True)
            begin = np.array([False])
            obs, _, terminated, _, info = env.step(action[0])
            states.append(env.state)
            if terminated:
                outcome = "reached" if info["is_success"] else "penalty"
                break
        reach = reacher.reach(start, target)
        outcomes.append(outcome)
        assert reach.outcome == outcome and len(reach.states) == len(states)
        np.testing.assert_allclose(reach.states, np.array(states), atol=1e-5)
    rows = (out / "evaluation.reaches.csv").read_text().splitlines()[1:]
    assert [r.split(",")[5] for r in rows] == outcomes    # what 'handreach train' wrote


def test_an_lstm_folder_keeps_the_contract_and_every_reader_reads_it(folders, capsys):
    out = folders["lstm"]
    assert {"config.toml", "learning.csv", "policy.npz", "baseline.json", "evaluation.json",
            "evaluation.reaches.csv", "model.zip"} <= {p.name for p in out.iterdir()}
    record = json.loads((out / "baseline.json").read_text())
    assert record["lstm_size"] == 16 and record["sb3_contrib"] == sb3_contrib.__version__ and record["steps"] == 256
    with np.load(out / "policy.npz", allow_pickle=False) as data:
        assert data["lstm_actor/weight_hh_l0"].shape == (64, 16) and data["lstm_actor/weight_ih_l0"].shape == (64, 75)
        assert not any(k.startswith("clock/") for k in data.files)    # the time is the observation's
    summary = json.loads((out / "evaluation.json").read_text())
    capsys.readouterr()
    again = out.parent / "again.json"
    assert main(["evaluate", str(out), "--n", str(N_EVAL), "--json", str(again), "--quiet"]) == 0
    assert (out.parent / "again.reaches.csv").read_text() == (out / "evaluation.reaches.csv").read_text()
    assert json.loads(again.read_text())["success_rate"] == summary["success_rate"]
    assert main(["compare-runs", f"MLP={folders['mlp']}", f"LSTM={out}"]) == 0
    printed = capsys.readouterr().out
    assert "MLP" in printed and "LSTM" in printed
    figures = out.parent / "figures"
    assert main(["figures", str(out), "--out", str(figures), "--only", "fig3,learning", "--dpi", "50"]) == 0
    assert (figures / "fig3.png").stat().st_size > 0 and (figures / "learning.png").stat().st_size > 0


def test_bad_lstm_arrays_are_one_line_errors_naming_the_key():
    config = lstm_config(n_envs=1, lstm_size=4)
    model = baselines.make_model("ppo", config, seed=0, settings=dict(baselines.settings_for("ppo"), n_envs=1))
    arrays = baselines.policy_arrays(model)
    cases = [({**arrays, "lstm_actor/weight_ih_l1": arrays["lstm_actor/weight_ih_l0"]},
              "unknown array 'lstm_actor/weight_ih_l1'"),
             ({k: v for k, v in arrays.items() if k != "lstm_actor/bias_hh_l0"}, "no 'lstm_actor/bias_hh_l0'"),
             ({**arrays, "lstm_actor/weight_hh_l0": np.zeros((16, 5), np.float32)}, "'lstm_actor/weight_ih_l0' is"),
             ({**arrays, "lstm_actor/weight_ih_l0": np.zeros((16, 70), np.float32)}, "fed by 65 inputs"),
             ({**arrays, "lstm_actor/bias_ih_l0": np.full(16, np.nan, np.float32)}, "NaN")]
    for weights, words in cases:
        with pytest.raises(HandreachError, match="corrupt LSTM|unknown array") as info:
            NumpyPolicy("ppo", weights, "x/policy.npz")
        assert words in str(info.value) and "\n" not in str(info.value), (words, str(info.value))
    # an SAC policy has no LSTM: the arrays are unknown to it
    with pytest.raises(HandreachError, match="unknown array 'lstm_actor/"):
        NumpyPolicy("sac", {"lstm_actor/weight_ih_l0": arrays["lstm_actor/weight_ih_l0"]})


def test_an_lstm_run_stopped_by_a_signal_resumes_to_the_bits_of_one_never_stopped(tmp_path, monkeypatch, capsys):
    """As PPO's: RecurrentPPO's whole state between two rollouts, the LSTMs' states included."""
    run = sets(policy="lstm", steps=384, clock=True)
    whole = tmp_path / "whole"
    assert main(["train", "--out", str(whole), *run, "--n-eval", "0", "--quiet"]) == 0
    real = sb3_contrib.RecurrentPPO.train
    calls = []

    def train_then_signal(self):
        calls.append(1)
        if len(calls) == 2:   # a Ctrl-C during the second update: it stops at the next rollout's start
            os.kill(os.getpid(), signal.SIGINT)
        return real(self)

    monkeypatch.setattr(sb3_contrib.RecurrentPPO, "train", train_then_signal)
    split = tmp_path / "split"
    assert main(["train", "--out", str(split), *run, "--n-eval", "0", "--quiet"]) == 130
    assert "interrupted by SIGINT at environment step 256" in capsys.readouterr().err
    with np.load(split / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert state["counters"][0] == 256 and state["lstm_states/pi/h"].shape == (1, 2, 16)
        assert np.abs(state["lstm_states/pi/c"]).max() > 0    # mid-episode: the state is not the zero start
    monkeypatch.setattr(sb3_contrib.RecurrentPPO, "train", real)
    assert main(["train", "--out", str(split), "--resume", "--n-eval", "0", "--quiet"]) == 0
    assert (whole / "policy.npz").read_bytes() == (split / "policy.npz").read_bytes()
    assert curve_without_times(whole) == curve_without_times(split)
    with np.load(whole / learner_folder.STATE_FILE) as a, np.load(split / learner_folder.STATE_FILE) as b:
        assert a.files == b.files
        for key in a.files:
            if key not in ("curve/rows", "curve/train_seconds"):
                assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key


def test_evaluate_model_refuses_an_lstm_and_a_clock_its_config_lacks_and_evaluates_the_rest():
    from handreach.rl.baseline_folder import evaluate_model
    config = lstm_config(n_envs=1, lstm_size=8, clock=True)
    model = baselines.make_model("ppo", config, seed=0, settings=dict(baselines.settings_for("ppo"), n_envs=1))
    with pytest.raises(HandreachError, match=r"model: a policy with an LSTM \(RecurrentPPO\) acts on") as info:
        evaluate_model(model, config, n=2)
    assert "\n" not in str(info.value)
    mlp = lstm_config(n_envs=1, policy="mlp", clock=True)
    clocked = baselines.make_model("ppo", mlp, seed=0, settings=dict(baselines.settings_for("ppo"), n_envs=1))
    # with the config it trained with, the env's observation carries the clock: predict evaluates it
    assert evaluate_model(clocked, mlp, n=2).summary["n"] == 2
    # with one without the clock it would see 65 inputs, not its 75
    with pytest.raises(HandreachError, match="observes 75 inputs, not the config's 65 .*task.clock_seen") as info:
        evaluate_model(clocked, Config(), n=2)
    assert "\n" not in str(info.value)
    policy = NumpyPolicy("ppo", baselines.policy_arrays(model), n_inputs=config.n_inputs)
    assert evaluate_model(policy, config, n=2).summary["n"] == 2


def test_the_policy_and_the_clock_are_plan_factors():
    from handreach.experiment.plan import plan_from_dict
    plan = plan_from_dict({"plan": {"seeds": [0], "trials": 10}, "base": {"training.learner": "ppo", "ppo.steps": 256},
                           "factors": {"ppo.policy": ["mlp", "lstm"], "task.clock_seen": [False, True]}})
    got = sorted((r.config.ppo.policy, r.config.task.clock_seen, r.config.n_inputs) for r in plan.runs)
    assert got == [("lstm", False, 65), ("lstm", True, 75), ("mlp", False, 65), ("mlp", True, 75)]
    assert all(r.config.training.learner == "ppo" and r.config.ppo.steps == 256 for r in plan.runs)
    with pytest.raises(HandreachError, match="ppo.policy") as info:
        plan_from_dict({"plan": {"seeds": [0], "trials": 10}, "factors": {"ppo.policy": ["mlp", "gru"]}})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_an_sb3_learner_with_the_clock_sees_it_in_its_envs_and_numpy_runs_it(algo):
    """task.clock_seen is the SB3 learners' time input too: their training envs observe 75 inputs,
    and NumpyPolicy, built as the folder builds it, acts as predict on an observation with the clock."""
    config = Config().replace("task", clock_seen=True)
    settings = dict(baselines.settings_for(algo), n_envs=1)
    model = shaken(baselines.make_model(algo, config, seed=0, settings=settings), 0.1)   # inside the clip
    assert model.observation_space.shape == (75,) and model.get_env().observation_space.shape == (75,)
    policy = NumpyPolicy(algo, baselines.policy_arrays(model), n_inputs=config.n_inputs)
    env = HandReachEnv(config)
    obs, _ = env.reset(seed=4)
    for _ in range(20):
        obs, *_ = env.step(np.zeros(2))
    want, _ = model.predict(obs[None], deterministic=True)
    np.testing.assert_allclose(policy(obs[None]), want, atol=1e-5)
    assert np.abs(want).max() < 1    # not clipped: the comparison below can see the clock
    # the clock's inputs move the action: without them the check would not see a missing clock
    later = obs.copy()
    later[65:] = np.eye(10, dtype=np.float32)[9]
    assert np.abs(policy(later[None]) - policy(obs[None])).max() > 1e-4



def test_a_recurrent_ppos_settings_are_checked_against_recurrent_ppos_constructor():
    import inspect
    assert baselines.algo_class("ppo", "lstm") is sb3_contrib.RecurrentPPO
    own = [n for n in inspect.signature(sb3_contrib.RecurrentPPO.__init__).parameters
           if n not in baselines.FIXED_ARGUMENTS]
    assert baselines.allowed_settings("ppo", "lstm") == ["n_envs"] + own
    with pytest.raises(HandreachError, match=r"^--set lstm_layers=2: unknown RecurrentPPO setting "
                                             r"'lstm_layers'; allowed: n_envs, learning_rate, "):
        baselines.settings_for("ppo", ["lstm_layers=2"], "lstm")
    assert baselines.settings_for("ppo", ["n_steps=64"], "lstm")["n_steps"] == 64
