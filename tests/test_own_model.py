"""A Stable-Baselines3 model trained the user's own way (behind VecNormalize) saved as a
baseline's folder (``rl.own_model.save_model_folder``) and read by the commands; and
``NumpyPolicy`` refusing every bad array of a policy.npz in one line.

The PPO is trained for one rollout of 512 steps and left as it is: a policy with weights
perturbed by hand, behind VecNormalize's statistics of so few steps, amplifies the last-bit
differences between torch's and numpy's sums into other reaches, which says nothing
about the folder."""
import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from handreach.analysis.evaluation import random_pairs
from handreach.cli import main
from handreach.config import Config
from handreach.errors import HandreachError
from handreach.reachers import load_any

REPO = Path(__file__).resolve().parents[1]
needs_sb3 = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                               reason="needs Stable-Baselines3 (the sb3 extra)")
N_PAIRS = 12


def _ppo(config, n_envs=4, n_steps=128, learn=True, obs_mode="inputs", **kwargs):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize
    from handreach.rl import baselines
    if obs_mode == "inputs":
        venv = baselines.make_env(config, n_envs, seed=0)
    else:
        import gymnasium
        from stable_baselines3.common.env_util import make_vec_env
        venv = make_vec_env(lambda: gymnasium.make("HandReach-v0", obs_mode=obs_mode), n_envs=n_envs, seed=0)
    env = VecNormalize(venv, norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=128, n_epochs=1, seed=0, device="cpu", verbose=0,
                **kwargs)
    if learn:
        model.learn(n_envs * n_steps)
    env.training = False
    return model, env


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    from handreach.rl.own_model import save_model_folder
    config = Config()
    model, env = _ppo(config)
    pairs = random_pairs(config, N_PAIRS, config.evaluation.seed)
    out = tmp_path_factory.mktemp("own") / "ppo-own"
    record, summary = save_model_folder(model, out, config, vec_normalize=env, n_eval=N_PAIRS)
    return dict(model=model, env=env, config=config, pairs=pairs, out=out, record=record, summary=summary)


# ---- the folder ------------------------------------------------------------------------
@needs_sb3
def test_folder_holds_the_weights_the_statistics_and_no_curve(own):
    out, env = own["out"], own["env"]
    assert {p.name for p in out.iterdir()} == {"policy.npz", "model.zip", "config.toml", "learning.csv",
                                               "evaluation.json", "evaluation.reaches.csv", "baseline.json"}
    record = json.loads((out / "baseline.json").read_text())
    assert record == own["record"]
    assert (record["algo"], record["source"], record["steps"], record["seed"]) == ("ppo", "own", 512, 0)
    assert record["settings"]["n_steps"] == 128 and record["settings"]["n_envs"] == 4
    assert record["vec_normalize"]["norm_reward"] is True
    with np.load(out / "policy.npz", allow_pickle=False) as data:   # plain arrays only
        arrays = {k: data[k] for k in data.files}
    np.testing.assert_array_equal(arrays["vec_normalize/obs_rms/mean"], env.obs_rms.mean)
    np.testing.assert_array_equal(arrays["vec_normalize/obs_rms/var"], env.obs_rms.var)
    assert float(arrays["vec_normalize/clip_obs"]) == env.clip_obs
    assert float(arrays["vec_normalize/epsilon"]) == env.epsilon and bool(arrays["vec_normalize/norm_obs"])
    assert np.abs(env.obs_rms.mean).max() > 0.01                      # the statistics were learned
    assert (out / "learning.csv").read_text().splitlines() == [
        "env_steps,success,penalty,timeout,mean_steps,train_episodes,train_success,train_mean_steps,train_seconds"]


@needs_sb3
def test_numpy_policy_normalises_as_vec_normalize(own):
    reacher = load_any(own["out"])
    obs = np.random.default_rng(3).uniform(0, 1, (200, 65)).astype(np.float32)
    np.testing.assert_array_equal(reacher.policy.normalize(obs), own["env"].normalize_obs(obs))   # bit for bit
    want = own["model"].predict(own["env"].normalize_obs(obs), deterministic=True)[0]
    np.testing.assert_allclose(reacher.policy(obs), want, atol=1e-5)


@needs_sb3
def test_folder_evaluation_is_that_of_evaluate_model_with_its_vec_normalize(own):
    from handreach.rl.baseline_folder import evaluate_model, reach_pairs
    model, env, config, pairs = own["model"], own["env"], own["config"], own["pairs"]
    expected = evaluate_model(model, config, pairs, vec_normalize=env)
    saved = json.loads((own["out"] / "evaluation.json").read_text())
    folder = load_any(own["out"]).evaluate(pairs)
    assert saved["success_rate"] == expected.summary["success_rate"] == folder.summary["success_rate"]
    assert saved["n"] == N_PAIRS
    for column in ("outcome", "time_s"):
        assert folder.rows[column].tolist() == expected.rows[column].tolist()
    for column in ("path_length_ratio", "peak_speed"):
        np.testing.assert_allclose(folder.rows[column], expected.rows[column], rtol=1e-5)
    assert len(set(folder.rows["outcome"].tolist())) > 1          # more than one kind of ending
    # the torques, reach by reach: the folder's policy against SB3's predict behind the VecNormalize
    reacher = load_any(own["out"])
    mine = [reacher.reach(p[:2], p[2:]) for p in pairs]
    sb3 = reach_pairs(lambda obs: model.predict(env.normalize_obs(obs), deterministic=True)[0], config, pairs,
                      config.task.eval_dt)
    for a, b in zip(mine, sb3):
        assert (a.outcome, len(a.torques)) == (b.outcome, len(b.torques))
        np.testing.assert_allclose(a.torques, b.torques, rtol=0, atol=1e-5)   # N·m, float32 rounding
    raw = evaluate_model(model, config, pairs)                     # without the normalisation: other reaches
    assert raw.rows["time_s"].tolist() != expected.rows["time_s"].tolist()


@needs_sb3
def test_the_models_own_vec_normalize_and_config_are_the_default(own, tmp_path):
    from handreach.rl.own_model import save_model_folder
    record, summary = save_model_folder(own["model"], tmp_path / "d", evaluate=False)
    assert summary is None and not (tmp_path / "d" / "evaluation.json").exists()
    with np.load(tmp_path / "d" / "policy.npz") as a, np.load(own["out"] / "policy.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key])
    assert (tmp_path / "d" / "config.toml").read_text() == (own["out"] / "config.toml").read_text()


# ---- the commands read it ----------------------------------------------------------------
@needs_sb3
def test_evaluate_compare_runs_figures_and_report_read_the_folder(own, tmp_path, capsys):
    import shutil
    folder = tmp_path / "ppo-own"
    shutil.copytree(own["out"], folder)
    saved = (folder / "evaluation.json").read_text()
    assert main(["evaluate", str(folder), "--n", str(N_PAIRS), "--quiet"]) == 0
    assert json.loads((folder / "evaluation.json").read_text()) == json.loads(saved)   # the numbers it was saved with
    assert main(["compare-runs", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "ppo" in out and "success" in out
    assert main(["figures", str(folder), "--only", "fig3,learning"]) == 0
    out = capsys.readouterr().out
    assert (folder / "figures" / "fig3.png").is_file() and not (folder / "figures" / "learning.png").exists()
    assert "learning: skipped (no learning curve" in out
    assert main(["report", str(folder), "--n", str(N_PAIRS), "--quiet"]) == 0
    md = (folder / "report.md").read_text()
    assert "No learning curve" in md and "trained outside handreach" in md


@needs_sb3
def test_compare_reads_the_folder(own, tmp_path):
    pytest.importorskip("casadi")
    import shutil
    folder = tmp_path / "ppo-own"
    shutil.copytree(own["out"], folder)
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("hand_x,hand_y,target_x,target_y\n0.06,0.06,0.24,0.24\n")
    assert main(["compare", str(folder), "--no-fig3", "--pairs", str(pairs), "--intervals", "10",
                 "--no-figures"]) == 0
    assert (folder / "compare" / "compare.json").is_file()


# ---- refusals --------------------------------------------------------------------------
@needs_sb3
def test_refuses_models_and_normalisations_it_cannot_save(own, tmp_path):
    import torch
    from stable_baselines3 import A2C
    from handreach.rl.own_model import save_model_folder
    config = Config()

    def refused(match, model, **kwargs):
        with pytest.raises(HandreachError, match=match) as info:
            save_model_folder(model, tmp_path / "x", evaluate=False, **kwargs)
        assert "\n" not in str(info.value) and not (tmp_path / "x").exists()

    refused(r"model: A2C is not allowed; allowed: Stable-Baselines3's PPO, SAC",
            A2C("MlpPolicy", own["env"], seed=0, device="cpu"))
    raw, raw_env = _ppo(config, n_envs=1, learn=False, obs_mode="raw")
    refused(r"model: observation space Box\(8,\) does not match the config's 65 inputs", raw)
    refused(r"model: mlp_extractor.policy_net\[1\] is ReLU, expected Tanh",
            _ppo(config, n_envs=1, learn=False, policy_kwargs=dict(activation_fn=torch.nn.ReLU))[0])
    refused(r"model: uses gSDE \(use_sde=True\)", _ppo(config, n_envs=1, learn=False, use_sde=True)[0])
    refused(r"vec_normalize: its observation statistics have shape \(8,\), expected \(65,\)", own["model"],
            vec_normalize=raw_env)
    refused(r"vec_normalize: expected SB3's VecNormalize, got dict", own["model"], vec_normalize={})
    refused(r"config: task.dt = 0.01, but the model's environment ran task.dt = 0.02", own["model"],
            config=config.replace("task", dt=0.01))
    no_seed = _ppo(config, n_envs=1, learn=False)[0]
    no_seed.seed = None
    refused(r"seed: the model has no seed", no_seed)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    with pytest.raises(HandreachError, match=r"^out .*full: is not empty"):
        save_model_folder(own["model"], tmp_path / "full", evaluate=False)


@needs_sb3
def test_other_net_arch_sizes_are_saved_and_run(tmp_path):
    from handreach.rl.own_model import save_model_folder
    model, _ = _ppo(Config(), n_envs=1, learn=False, policy_kwargs=dict(net_arch=dict(pi=[16, 8, 4], vf=[8])))
    save_model_folder(model, tmp_path / "small", evaluate=False)
    policy = load_any(tmp_path / "small").policy
    assert [w.shape[1] for w, _, _ in policy.layers] == [16, 8, 4, 2]


# ---- the docs' example -------------------------------------------------------------------
@needs_sb3
def test_the_docs_example_runs_as_written(tmp_path, monkeypatch, capsys):
    text = (REPO / "docs" / "baselines.md").read_text()
    section = text[text.index("## Bring your own model"):]
    section = section[:section.index("\n## ")]
    code, commands = re.findall(r"```(?:python)?\n(.*?)```", section, re.S)[:2]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/baselines.md", "exec"), {})
    assert json.loads((tmp_path / "ppo-own" / "baseline.json").read_text())["source"] == "own"
    for line in commands.strip().splitlines():
        argv = line.split()
        assert argv[0] == "handreach"
        assert main(argv[1:]) == 0, line
    assert (tmp_path / "ppo-own" / "figures" / "fig3.png").is_file()


# ---- a bad policy.npz is one line naming the file and the key --------------------------------
def _gradient_folder(folder: Path, arrays: dict, algo="gradient"):
    folder.mkdir(exist_ok=True)
    (folder / "baseline.json").write_text(json.dumps({"algo": algo, "seed": 0}))
    (folder / "config.toml").write_text(Config().to_toml())
    np.savez(folder / "policy.npz", **arrays)


def _good(hidden=8):
    rng = np.random.default_rng(0)
    return {"policy/0/weight": rng.normal(size=(hidden, 65)).astype(np.float32),
            "policy/0/bias": np.zeros(hidden, np.float32),
            "action/weight": rng.normal(size=(2, hidden)).astype(np.float32),
            "action/bias": np.zeros(2, np.float32)}


def _normalisation(n=65):
    return {"vec_normalize/obs_rms/mean": np.full(n, 0.2), "vec_normalize/obs_rms/var": np.full(n, 0.05),
            "vec_normalize/clip_obs": np.array(10.0), "vec_normalize/epsilon": np.array(1e-8),
            "vec_normalize/norm_obs": np.array(True)}


def test_a_good_gradient_folder_reads_and_evaluates(tmp_path, capsys):
    _gradient_folder(tmp_path / "g", _good() | _normalisation())
    assert main(["evaluate", str(tmp_path / "g"), "--n", "3", "--quiet"]) == 0
    obs = np.random.default_rng(1).uniform(0, 1, (5, 65)).astype(np.float32)
    policy = load_any(tmp_path / "g").policy
    np.testing.assert_array_equal(policy.normalize(obs), np.clip((obs.astype(np.float64) - 0.2) / np.sqrt(0.05 + 1e-8), -10, 10)
                                  .astype(np.float32))


BAD = [
    ("a layer index that is not a number", lambda a: a | {"policy/x/weight": np.zeros((8, 65))},
     r"unknown array 'policy/x/weight' \(a hidden layer's arrays are 'policy/<i>/weight'"),
    ("a bias of strings", lambda a: a | {"policy/0/bias": np.array(["a"] * 8)},
     r"'policy/0/bias' holds <U1 values, expected real numbers"),
    ("a bias of flags", lambda a: a | {"action/bias": np.array([True, False])},
     r"'action/bias' holds bool values, expected real numbers"),
    ("an unknown key", lambda a: a | {"critic/0/weight": np.zeros((1, 8))},
     r"unknown array 'critic/0/weight' for a GRADIENT policy \(expected: policy/<i>/weight\|bias"),
    ("an unknown part of a layer", lambda a: a | {"policy/0/gain": np.zeros(8)},
     r"unknown array 'policy/0/gain'"),
    ("an unknown part of the action layer", lambda a: a | {"action/scale": np.zeros(2)},
     r"unknown array 'action/scale' \(the action layer's arrays are 'action/weight' and 'action/bias'\)"),
    ("a 3-D weight", lambda a: a | {"policy/0/weight": np.zeros((8, 65, 1))},
     r"'policy/0/weight' is \[8, 65, 1\], expected a 2-D weight \[outputs, 65\] fed by the observation"),
    ("a weight of the wrong width", lambda a: a | {"policy/0/weight": np.zeros((8, 64))},
     r"'policy/0/weight' is \[8, 64\], expected a 2-D weight \[outputs, 65\]"),
    ("a 2-D bias", lambda a: a | {"policy/0/bias": np.zeros((8, 1))},
     r"'policy/0/bias' is \[8, 1\], expected a 1-D bias \[8\], the outputs of 'policy/0/weight'"),
    ("layers that do not chain", lambda a: a | {"action/weight": np.zeros((2, 7))},
     r"'action/weight' is \[2, 7\], expected a 2-D weight \[outputs, 8\] fed by the 8 outputs of 'policy/0/weight'"),
    ("a missing bias", lambda a: {k: v for k, v in a.items() if k != "policy/0/bias"},
     r"not a GRADIENT policy \(no 'policy/0/bias' array\)"),
    ("a lone bias of another layer", lambda a: a | {"policy/1/bias": np.zeros(8)},
     r"no 'policy/1/weight' array"),
    ("three actions", lambda a: a | {"action/weight": np.zeros((3, 8)), "action/bias": np.zeros(3)},
     r"'action/weight' has 3 outputs, expected 2"),
    ("a NaN", lambda a: a | {"action/bias": np.array([0.0, np.nan])},
     r"'action/bias' holds NaN or infinity"),
    ("an object array (a pickle)", lambda a: a | {"action/bias": np.array([0.0, None], dtype=object)},
     r"'action/bias' cannot be read without a pickle"),
    ("half a normalisation", lambda a: a | {"vec_normalize/obs_rms/mean": np.zeros(65)},
     r"corrupt normalisation \(has 'vec_normalize/obs_rms/mean' but no 'vec_normalize/obs_rms/var'"),
    ("statistics of another width", lambda a: a | _normalisation() | {"vec_normalize/obs_rms/var": np.ones(8)},
     r"'vec_normalize/obs_rms/var' is \[8\], expected \[65\] finite numbers"),
    ("a negative variance", lambda a: a | _normalisation() | {"vec_normalize/obs_rms/var": -np.ones(65)},
     r"'vec_normalize/obs_rms/var' has a negative variance"),
    ("a clip of zero", lambda a: a | _normalisation() | {"vec_normalize/clip_obs": np.array(0.0)},
     r"'vec_normalize/clip_obs' is 0.0, expected one finite number > 0"),
    ("a flag that is a number", lambda a: a | _normalisation() | {"vec_normalize/norm_obs": np.array(1.0)},
     r"'vec_normalize/norm_obs' is float64 \[\], expected one true/false flag"),
]


@pytest.mark.parametrize("what, change, match", BAD, ids=[b[0] for b in BAD])
def test_a_bad_policy_file_is_one_line_naming_the_file_and_the_key(tmp_path, capsys, what, change, match):
    folder = tmp_path / "g"
    _gradient_folder(folder, change(_good()))
    assert main(["evaluate", str(folder), "--n", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert str(folder / "policy.npz") in err, err
    assert re.search(match, err), err


def test_a_ppo_policy_file_is_checked_as_well(tmp_path, capsys):
    rng = np.random.default_rng(0)
    arrays = {"mlp_extractor/policy_net/0/weight": rng.normal(size=(4, 65)), "mlp_extractor/policy_net/0/bias":
              np.zeros(4), "action_net/weight": rng.normal(size=(2, 4)), "action_net/bias": np.zeros(2),
              "log_std": np.zeros(2), "value_net/weight": np.zeros((1, 4)), "value_net/bias": np.zeros(1)}
    _gradient_folder(tmp_path / "p", arrays, algo="ppo")
    assert load_any(tmp_path / "p").policy.layers[0][0].shape == (65, 4)   # the critic's arrays are known
    _gradient_folder(tmp_path / "p", arrays | {"mlp_extractor/policy_net/y/bias": np.zeros(4)}, algo="ppo")
    assert main(["evaluate", str(tmp_path / "p"), "--n", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown array 'mlp_extractor/policy_net/y/bias'" in err and "Traceback" not in err


@needs_sb3
def test_a_sac_is_saved_as_sac_without_normalisation(tmp_path):
    from stable_baselines3 import SAC
    from handreach.rl import baselines
    from handreach.rl.own_model import save_model_folder
    model = SAC("MlpPolicy", baselines.make_env(Config(), 1, seed=0), seed=3, device="cpu",
                policy_kwargs=dict(net_arch=[16]))
    record, _ = save_model_folder(model, tmp_path / "sac", evaluate=False)
    assert (record["algo"], record["seed"], record["vec_normalize"]) == ("sac", 3, None)
    policy = load_any(tmp_path / "sac").policy
    assert policy.normalization is None
    obs = np.random.default_rng(0).uniform(0, 1, (20, 65)).astype(np.float32)
    np.testing.assert_allclose(policy(obs), model.predict(obs, deterministic=True)[0], atol=1e-5)
