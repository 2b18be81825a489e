"""handreach baseline on a tiny budget: files, evaluation pairs, the learning curve,
--set, the progress bar, TensorBoard, refusals, and the folder read back as a reacher.

SAC gets 1,100 steps so that it makes 100 gradient steps (it starts learning after 1,000)."""
import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from handreach.rl import baselines  # noqa: E402
from handreach.rl.baselines import evaluate_model, reach_pairs  # noqa: E402
from handreach.cli import main  # noqa: E402
from handreach.config import Config  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.analysis.evaluation import evaluate_policy, random_pairs  # noqa: E402
from handreach.reachers import has_value, learning_curve, load_any  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--n-eval", "16", "--curve-pairs", "8"]


def read_curve(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("algo, steps, trained", [("sac", 1100, 1100), ("ppo", 300, 2048)])
def test_baseline_trains_saves_and_evaluates(tmp_path, capsys, monkeypatch, algo, steps, trained):
    out = tmp_path / algo
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(temp))     # where SB3's default logger makes its folder
    monkeypatch.delenv("SB3_LOGDIR", raising=False)        # (conftest's sb3_log_folder, set for the other tests)
    assert main(["baseline", "--algo", algo, "--steps", str(steps), "--out", str(out), *SMALL]) == 0
    assert not [p.name for p in temp.iterdir() if p.name.startswith("SB3-")]   # no empty log folder left
    assert {p.name for p in out.iterdir()} == {"model.zip", "policy.npz", "config.toml", "baseline.json",
                                               "evaluation.json", "evaluation.reaches.csv", "learning.csv"}
    record = json.loads((out / "baseline.json").read_text())
    assert record["algo"] == algo and record["steps"] == trained   # PPO trains in whole 2048-step rollouts
    summary = json.loads((out / "evaluation.json").read_text())
    assert summary["n"] == 16 and summary["dt"] == 0.01
    assert summary["success_rate"] + summary["penalty_rate"] + summary["timeout_rate"] == pytest.approx(1.0)
    lines = (out / "evaluation.reaches.csv").read_text().splitlines()
    assert len(lines) == 17
    # The pairs are those of 'handreach evaluate': random_pairs with the evaluation seed.
    pairs = random_pairs(Config(), 16, Config().evaluation.seed)
    first = lines[1].split(",")
    assert [float(v) for v in first[1:5]] == pairs[0].tolist()
    with np.load(out / "policy.npz", allow_pickle=False) as weights:
        assert len(weights.files) > 0
    printed = capsys.readouterr()
    assert "success" in printed.out and "human-like (the movement rule: " in printed.out
    # Off a terminal: one line per tenth of the training and of the evaluation.
    assert "evaluate: 16/16 reaches" in printed.err
    assert f"baseline: {trained:,}/{steps:,} environment steps (100%)" in printed.err
    # The learning curve: success against environment steps, from 0 to the steps trained.
    curve = read_curve(out / "learning.csv")
    assert list(curve[0]) == list(baselines.CURVE_COLUMNS)
    steps_col = [int(r["env_steps"]) for r in curve]
    assert steps_col[0] == 0 and steps_col[-1] == trained and steps_col == sorted(set(steps_col))
    for r in curve:
        assert float(r["success"]) + float(r["penalty"]) + float(r["timeout"]) == pytest.approx(1.0)
        assert 1 <= float(r["mean_steps"]) <= 200             # steps of 0.02 s, at most task.max_time
    # The folder reads back as a reacher that reproduces evaluation.json (as 'handreach evaluate' would).
    reacher = load_any(out)
    assert not has_value(reacher) and reacher.config == Config()
    # Reached one by one, the pairs give the summary of the batched evaluation, exactly.
    again, _ = evaluate_policy(reacher.reach, pairs, reacher.config.task.eval_dt)
    assert json.loads(json.dumps(again)) == {k: v for k, v in summary.items() if k != "pairs"}
    assert np.isnan(reacher.reach(pairs[0][:2], pairs[0][2:]).values).all()
    # Its learning curve on the axis of the paper learner's (training episodes, with exploration).
    common = learning_curve(out)
    np.testing.assert_array_equal(common["env_steps"], steps_col)
    np.testing.assert_array_equal(common["success"], [float(r["train_success"]) for r in curve])


def test_ppo_trained_twice_with_one_seed_gives_the_same_weights_and_evaluation(tmp_path):
    """One seed fixes a baseline run on one machine (a study's seeds are repeatable)."""
    folders = []
    for name in ("first", "second"):
        out = tmp_path / name
        assert main(["baseline", "--algo", "ppo", "--steps", "300", "--seed", "3", "--out", str(out),
                     "--no-progress", *SMALL]) == 0
        folders.append(out)
    with np.load(folders[0] / "policy.npz", allow_pickle=False) as a, \
            np.load(folders[1] / "policy.npz", allow_pickle=False) as b:
        assert a.files == b.files
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key])
    first, second = folders
    assert (first / "evaluation.reaches.csv").read_text() == (second / "evaluation.reaches.csv").read_text()
    without_clock = [[{k: v for k, v in r.items() if k != "train_seconds"} for r in read_curve(f / "learning.csv")]
                     for f in folders]
    assert without_clock[0] == without_clock[1]


def test_refuses_a_folder_holding_another_baseline(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["baseline", "--algo", "sac", "--steps", "50", "--out", str(out), "--n-eval", "2",
                 "--curve-pairs", "2"]) == 0
    assert main(["baseline", "--algo", "ppo", "--steps", "50", "--out", str(out), "--n-eval", "2"]) == 2
    assert "already holds a baseline" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("x")
    assert main(["baseline", "--algo", "sac", "--steps", "50", "--out", str(other)]) == 2
    assert "not empty" in capsys.readouterr().err


def test_bad_algo_is_argparse_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["baseline", "--algo", "dqn", "--steps", "10", "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_bad_steps_and_start_radius(tmp_path, capsys):
    assert main(["baseline", "--algo", "sac", "--steps", "0", "--out", str(tmp_path / "a")]) == 2
    assert main(["baseline", "--algo", "sac", "--steps", "10", "--out", str(tmp_path / "b"),
                 "--start-radius", "0.01"]) == 2
    assert "start_radius" in capsys.readouterr().err


class Constant:
    """A stand-in model with the SB3 predict signature: the same action everywhere."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs, deterministic=True):
        return np.tile(self.action, (len(obs), 1)), None


def test_batched_reaches_follow_the_single_env():
    config = Config()
    pairs = np.array([[0.15, 0.15, 0.17, 0.14],     # starts touching: reached at once
                      [0.0, 0.25, 0.25, 0.05]])     # at rest, never moves: times out
    reaches = reach_pairs(lambda obs: np.zeros((len(obs), 2)), config, pairs, 0.01)
    assert [r.outcome for r in reaches] == ["reached", "timeout"]
    assert len(reaches[0].t) == 2 and len(reaches[1].t) == 401   # 4 s at 0.01 s
    np.testing.assert_array_equal(reaches[1].states, np.tile(reaches[1].states[0], (401, 1)))
    straight = np.array([[-0.12 + 0.3 * np.cos(1.0) + 0.3 * np.cos(0.98),
                          0.3 * np.sin(1.0) + 0.3 * np.sin(0.98), 0.15, 0.15]])   # elbow at 0.02 rad
    (reach,) = reach_pairs(lambda obs: np.array([[0.0, -1.0]]), config, straight, 0.01)
    assert reach.outcome == "penalty" and reach.states[-1, 1] < 0.0 <= reach.states[-2, 1]
    np.testing.assert_array_equal(reach.torques[:, 1], -4.0)
    evaluation = evaluate_model(Constant([0.0, 0.0]), config, pairs)
    assert evaluation.summary["success_rate"] == 0.5 and evaluation.summary["timeout_rate"] == 0.5
    assert evaluation.rows["time_s"][0] == pytest.approx(0.01)
    assert evaluation.summary["pairs"] == "array of 2 pairs" and evaluation.json_path is None


def test_set_changes_the_algorithm_and_the_config(tmp_path):
    out = tmp_path / "ppo"
    assert main(["baseline", "--algo", "ppo", "--steps", "100", "--out", str(out), *SMALL,
                 "--set", "n_steps=16", "--set", "batch_size=32", "--set", "learning_rate=1e-3",
                 "--set", "n_envs=2", "--set", "task.max_time=1.0"]) == 0
    record = json.loads((out / "baseline.json").read_text())
    assert record["steps"] == 128                                   # whole rollouts of 2 x 16 steps
    assert record["settings"]["learning_rate"] == 1e-3 and record["settings"]["n_steps"] == 16
    assert Config.load(out / "config.toml").task.max_time == 1.0
    assert max(float(r["mean_steps"]) for r in read_curve(out / "learning.csv")) <= 50   # 1 s / 0.02 s


def test_set_refuses_unknown_names_and_bad_values(tmp_path, capsys):
    assert main(["baseline", "--algo", "sac", "--steps", "10", "--out", str(tmp_path / "a"),
                 "--set", "n_step=3"]) == 2
    err = capsys.readouterr().err
    assert "unknown SAC setting 'n_step'" in err and "learning_starts" in err and len(err.splitlines()) == 1
    assert "policy_kwargs" not in err.split("allowed:")[1]
    assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "b"),
                 "--set", "batch_size=0"]) == 2
    assert "PPO refused" in capsys.readouterr().err
    # Values SB3 takes at construction and fails on only inside learn, with a traceback.
    for bad, why in (("gamma=abc", "expected a number"), ("n_epochs=2.5", "expected a whole number"),
                     ("normalize_advantage=1", "expected true or false")):
        assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "b"), "--set", bad]) == 2
        assert why in capsys.readouterr().err
    assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "c"),
                 "--set", "learning_rate"]) == 2
    assert "expected name=value" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_progress_bar_and_tensorboard(tmp_path, capsys):
    pytest.importorskip("tqdm")
    pytest.importorskip("rich")
    pytest.importorskip("tensorboard")
    out, logs = tmp_path / "ppo", tmp_path / "tb"
    assert main(["baseline", "--algo", "ppo", "--steps", "100", "--out", str(out), *SMALL, "--set", "n_steps=16",
                 "--set", "batch_size=64", "--progress", "--tensorboard", str(logs)]) == 0
    assert list(logs.glob("PPO_1/events.out.tfevents.*"))


def test_missing_progress_bar_or_tensorboard_is_a_one_line_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "rich", None)        # as if not installed
    assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "x"), "--progress"]) == 2
    assert "needs tqdm and rich (rich is missing)" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "tensorboard", None)
    assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "x"),
                 "--tensorboard", str(tmp_path / "tb")]) == 2
    assert "pip install tensorboard" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "tb").exists()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_numpy_policy_acts_as_sb3_predict(algo):
    import torch
    model = baselines.make_model(algo, Config(), seed=1, settings=dict(baselines.settings_for(algo), n_envs=1))
    with torch.no_grad():   # away from the initial weights (PPO's action layer starts near 0)
        torch.manual_seed(0)
        for weights in model.policy.parameters():
            weights.add_(torch.randn_like(weights) * 0.3)
    policy = baselines.NumpyPolicy(algo, baselines.policy_arrays(model))
    obs = np.random.default_rng(0).uniform(0, 1, size=(50, 65)).astype(np.float32)
    want = model.predict(obs, deterministic=True)[0]
    assert np.abs(want).max() > 0.5 and (algo == "sac" or (np.abs(want) == 1.0).any())   # PPO's clip is used
    np.testing.assert_allclose(policy(obs), want, atol=1e-5)


def test_sb3_success_rate_and_eval_callback_see_is_success(tmp_path):
    from stable_baselines3.common.callbacks import EvalCallback
    model = baselines.make_model("ppo", Config(), seed=0, start_radius=0.07,
                                 settings=dict(baselines.settings_for("ppo"), n_envs=2, n_steps=128, batch_size=64))
    eval_env = baselines.make_env(Config(), 1, seed=5, start_radius=0.07)
    callback = EvalCallback(eval_env, n_eval_episodes=4, eval_freq=64, log_path=str(tmp_path), verbose=0)
    model.learn(256, callback=callback)
    assert len(model.ep_success_buffer) > 0                        # SB3's rollout/success_rate
    assert len(callback.evaluations_successes) == 2                # at 128 and 256 steps, 4 episodes each
    assert all(len(s) == 4 and set(s) <= {True, False} for s in callback.evaluations_successes)


@pytest.mark.parametrize("kwargs", [dict(render_mode="rgb_array"), dict(obs_mode="raw")])
def test_passes_sb3_check_env_without_warnings(kwargs):
    import warnings

    import gymnasium
    from stable_baselines3.common.env_checker import check_env
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gymnasium.make("HandReach-v0", **kwargs), warn=True)


def test_paper_env_steps_from_learning_csv():
    """env steps = cumulative trials x mean_steps; checked on a stored 1M-trial run against its train.json."""
    np.testing.assert_array_equal(baselines.paper_env_steps({"trials": [10, 20], "mean_steps": [50.0, 25.5]}),
                                  [500.0, 1010.0])
    run = REPO / "docs" / "results" / "seed0"
    steps = baselines.paper_env_steps(run / "learning.csv")
    rows = len(steps)
    # mean_steps is written with 4 decimals: at most 0.5 steps of rounding per block of 10,000 trials.
    assert abs(steps[-1] - json.loads((run / "train.json").read_text())["steps"]) <= 0.5 * rows
    with pytest.raises(HandreachError, match="trials, mean_steps"):
        baselines.paper_env_steps(run / "train.json")
    common = learning_curve(run)
    np.testing.assert_array_equal(common["env_steps"], steps)
    first = read_curve(run / "learning.csv")[0]
    assert (common["success"][0], common["mean_steps"][0]) == (float(first["success"]), float(first["mean_steps"]))


def test_load_any_gives_the_paper_policy_for_a_training_run(tmp_path):
    from handreach.learning.policy import Policy
    from handreach.learning.runs import save_checkpoint, save_config
    from handreach.learning.training import fresh_checkpoint
    config = Config()
    save_config(tmp_path, config)
    save_checkpoint(tmp_path, fresh_checkpoint(config), config)
    reacher = load_any(tmp_path)
    assert isinstance(reacher, Policy) and has_value(reacher)


def test_load_reacher_refuses_missing_or_corrupt_files(tmp_path):
    with pytest.raises(HandreachError, match="no such"):
        load_any(tmp_path / "nothing")
    folder = tmp_path / "b"
    folder.mkdir()
    (folder / "baseline.json").write_text("{not json")
    with pytest.raises(HandreachError, match="not valid JSON"):
        load_any(folder)
    (folder / "baseline.json").write_text(json.dumps({"algo": "dqn"}))
    with pytest.raises(HandreachError, match="algo 'dqn'"):
        load_any(folder)
    (folder / "baseline.json").write_text(json.dumps({"algo": "ppo"}))
    (folder / "config.toml").write_text(Config().to_toml())
    with pytest.raises(HandreachError, match="policy.npz: missing"):
        load_any(folder)
    np.savez(folder / "policy.npz", **{"action_net/weight": np.zeros((2, 64))})
    with pytest.raises(HandreachError, match="not a PPO policy"):
        load_any(folder)
    (folder / "policy.npz").write_bytes(b"garbage")
    with pytest.raises(HandreachError, match="corrupt"):
        load_any(folder)


def test_missing_extra_names_the_install_command(monkeypatch, tmp_path, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)   # as if not installed
    assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "x"), "--n-eval", "2"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'handreach[sb3]'" in err and "stable_baselines3" in err
    assert not (tmp_path / "x").exists()


def test_evaluate_model_applies_vec_normalize_as_sb3_does():
    """A PPO trained behind VecNormalize: evaluated without its normalisation it acts on other
    inputs (other reaches); with it, exactly as with the normalisation applied by hand."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize
    config = Config()
    env = VecNormalize(baselines.make_env(config, 2, seed=0), norm_obs=True, norm_reward=False)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(128)
    with torch.no_grad():   # away from the initial weights, whose actions are all near 0
        torch.manual_seed(0)
        for weights in model.policy.parameters():
            weights.add_(torch.randn_like(weights) * 0.3)
    env.training = False
    rms, eps, clip = env.obs_rms, env.epsilon, env.clip_obs
    assert np.abs(rms.mean).max() > 0.01          # the statistics were learned

    def by_hand(obs):
        x = np.clip((obs - rms.mean) / np.sqrt(rms.var + eps), -clip, clip).astype(np.float32)
        return model.predict(x, deterministic=True)[0]

    pairs = random_pairs(config, 8, config.evaluation.seed)
    normalised = evaluate_model(model, config, pairs, vec_normalize=env)
    raw = evaluate_model(model, config, pairs)
    manual = evaluate_model(by_hand, config, pairs)
    assert json.dumps(normalised.summary) == json.dumps(manual.summary)
    for column in ("outcome", "time_s", "path_length_ratio", "peak_speed"):
        np.testing.assert_array_equal(normalised.rows[column], manual.rows[column])
    assert normalised.rows["time_s"].tolist() != raw.rows["time_s"].tolist()   # other reaches
    with pytest.raises(HandreachError, match="vec_normalize: expected SB3's VecNormalize"):
        evaluate_model(model, config, pairs, vec_normalize=object())


@pytest.mark.parametrize("extra", [[], ["--set", "stopping.dwell=0.1", "--set", "stopping.speed=0.05",
                                        "--set", "stopping.from_trial=0", "--set", "effort.weight=0.5"]])
def test_ppo_trains_on_the_human_like_config_and_its_folder_is_evaluated_as_a_run_is(tmp_path, capsys, extra):
    """The headline config (40 ms lag, no joint-speed clip) and, with the at-rest end and an
    effort cost, the objective the study asks of every learner: PPO trains on it, and
    'handreach evaluate' reads its folder with the code that evaluates the paper's learner."""
    out = tmp_path / "ppo"
    config = REPO / "configs" / "human-like.toml"
    assert main(["baseline", "--algo", "ppo", "--steps", "300", "--out", str(out), "--config", str(config),
                 *SMALL, *extra]) == 0
    reacher = load_any(out)
    want = Config.load(config)
    for setting in extra[1::2]:
        want = want.with_overrides([setting])
    assert reacher.config == want and reacher.kind == "baseline"
    assert main(["evaluate", str(out), "--n", "4", "--json", str(tmp_path / "again.json"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "again.json").read_text())
    assert summary["n"] == 4 and "human_like_fraction" in summary and "human_like_t0_fraction" in summary
