"""Everything that reaches shares one interface: the paper's Policy and a baseline's folder are
loaded by one loader, reach, evaluate and refuse bad pairs alike, and read short reprs.
Needs neither Stable-Baselines3 nor torch (the baseline here is a folder of random weights)."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import handreach
from handreach import api
from handreach.rl.baseline_folder import NumpyPolicy
from handreach.errors import HandreachError
from handreach.analysis.evaluation import evaluate_policy, read_pairs
from handreach.model.pairs import check_pair, check_pairs
from handreach.learning.policy import Policy, Reach, Reacher
from handreach.reachers import load_any
from test_figures import make_baseline_folder

SRC = Path(__file__).resolve().parents[1] / "src" / "handreach"
PAIRS = np.array([[0.06, 0.06, 0.24, 0.24], [0.24, 0.06, 0.06, 0.24], [0.15, 0.15, 0.16, 0.15]])


@pytest.fixture(scope="module")
def baseline(tiny_run, tmp_path_factory):
    return make_baseline_folder(tiny_run, tmp_path_factory.mktemp("b") / "ppo", hidden=16)


@pytest.fixture(scope="module")
def reachers(tiny_run, baseline):
    return [load_any(tiny_run), load_any(baseline)]


def test_one_loader_gives_each_folder_its_reacher(tiny_run, baseline):
    paper, ppo = load_any(tiny_run), load_any(baseline)
    assert isinstance(paper, Policy) and isinstance(ppo, Reacher) and not isinstance(ppo, Policy)
    assert (paper.kind, paper.has_value, ppo.kind, ppo.has_value) == ("paper", True, "baseline", False)
    assert ppo.description == "Stable-Baselines3 PPO baseline"


def test_the_paper_loaders_name_the_loader_of_a_baseline_folder(baseline):
    with pytest.raises(HandreachError) as info:
        Policy.load(baseline)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{baseline}: holds a Stable-Baselines3 baseline")
    assert f"handreach.reachers.load_any('{baseline}')" in message


def test_every_reacher_evaluates_like_its_reaches(reachers):
    """evaluate_rows (compiled for the paper's network, batched for a baseline) gives the rows of
    reaching the pairs one by one; evaluate gives the same as an Evaluation, in memory."""
    for reacher in reachers:
        summary, rows = reacher.evaluate_rows(PAIRS)
        one_by_one, rows_again = evaluate_policy(reacher.reach, PAIRS, reacher.config.task.eval_dt)
        assert json.dumps(rows) == json.dumps(rows_again)             # json: NaN equals NaN
        assert json.dumps(summary) == json.dumps(one_by_one)
        evaluation = reacher.evaluate(PAIRS)
        assert isinstance(evaluation, api.Evaluation) and evaluation.json_path is None
        assert evaluation.rows["outcome"].tolist() == [r["outcome"] for r in rows]
        assert json.dumps(evaluation.summary) == json.dumps(dict(summary, pairs="array of 3 pairs"))


@pytest.mark.parametrize("algo, hidden, head, activation", [
    ("ppo", "mlp_extractor/policy_net/{}/", "action_net/", np.tanh),
    ("sac", "actor/latent_pi/{}/", "actor/mu/", lambda x: np.maximum(x, 0))])
def test_a_baseline_policy_acts_the_same_on_an_observation_alone_or_in_a_batch(algo, hidden, head, activation):
    rng = np.random.default_rng(0)
    weights = {hidden.format(0) + "weight": rng.normal(0, 0.3, (64, 65)), hidden.format(0) + "bias": rng.normal(0, 0.1, 64),
               hidden.format(2) + "weight": rng.normal(0, 0.3, (64, 64)), hidden.format(2) + "bias": rng.normal(0, 0.1, 64),
               head + "weight": rng.normal(0, 0.3, (2, 64)), head + "bias": np.zeros(2)}
    policy = NumpyPolicy(algo, weights)
    obs = rng.uniform(0, 1, (300, 65)).astype(np.float32)
    alone = np.concatenate([policy(obs[i:i + 1]) for i in range(len(obs))])
    np.testing.assert_array_equal(policy(obs), alone)
    np.testing.assert_array_equal(policy(obs[:7]), alone[:7])
    # and it is the network's float32 forward pass, to float32 rounding
    x = obs
    for layer in (hidden.format(0), hidden.format(2)):
        x = activation(x @ weights[layer + "weight"].astype(np.float32).T + weights[layer + "bias"].astype(np.float32))
    a = x @ weights[head + "weight"].astype(np.float32).T
    np.testing.assert_allclose(policy(obs), np.tanh(a) if algo == "sac" else np.clip(a, -1, 1), atol=1e-5)


def test_unreachable_pairs_are_one_error_everywhere(reachers, tiny_run, tmp_path):
    body = "hand (5.0, 5.0) is out of reach (must be within the arm's reach with both joints inside 0..pi)"
    for reacher in reachers:
        with pytest.raises(HandreachError) as info:
            reacher.reach((5, 5), (0.1, 0.1))
        assert str(info.value) == f"{type(reacher).__name__}.reach: {body}"
        with pytest.raises(HandreachError, match=r"reach: target \(0.1, 0.5\) is outside the visual field 0.0..0.3"):
            reacher.reach((0.1, 0.1), (0.1, 0.5))
    pairs_file = tmp_path / "pairs.csv"
    pairs_file.write_text("hand_x,hand_y,target_x,target_y\n5,5,0.1,0.1\n")
    with pytest.raises(HandreachError) as info:
        read_pairs(pairs_file, reachers[0].config)
    assert str(info.value) == f"{pairs_file}: line 2: {body}"
    with pytest.raises(HandreachError) as info:
        check_pairs([[0.1, 0.1, 0.2, 0.2], [5, 5, 0.1, 0.1]], reachers[0].arm_params)
    assert str(info.value) == f"pairs array: row 1: {body}"
    with pytest.raises(HandreachError, match=r"^here: target_y = 'nan' is not a finite number$"):
        check_pair(0.1, 0.1, 0.2, float("nan"), reachers[0].arm_params, "here")
    assert check_pair(0.1, 0.1, 0.3, 0.0, reachers[0].arm_params, "here") == (0.1, 0.1, 0.3, 0.0)   # edges count


def test_a_pairs_array_is_evaluated_without_a_temporary_file(tiny_run, tmp_path, monkeypatch):
    import tempfile

    def refuse(*args, **kwargs):
        raise AssertionError("a temporary folder was made")   # (atomic writes use mkstemp beside the file)
    monkeypatch.setattr(tempfile, "TemporaryDirectory", refuse)
    evaluation = handreach.evaluate(tiny_run, PAIRS, json_out=tmp_path / "e.json")
    assert evaluation.summary["pairs"] == "array of 3 pairs"
    assert json.loads((tmp_path / "e.json").read_text())["pairs"] == "array of 3 pairs"


def test_short_reprs(tiny_run, baseline, reachers):
    paper, ppo = reachers
    assert repr(paper) == f"Policy('{tiny_run}', 65 inputs, 20 hidden, dt 0.02 s)"
    assert repr(ppo) == f"BaselineReacher(Stable-Baselines3 PPO baseline, '{baseline}')"
    reach = paper.reach((0.15, 0.15), (0.16, 0.15))
    assert isinstance(reach, Reach)
    assert repr(reach) == (f"Reach({reach.outcome}, (0.15, 0.15) -> (0.16, 0.15), {reach.duration:g} s in "
                           f"{len(reach.torques)} steps of 0.01 s)")
    assert len(repr(reach)) < 100


def test_no_caller_asks_which_kind_of_reacher_it_holds():
    offenders = [f"{path.relative_to(SRC)}:{number}" for path in SRC.rglob("*.py")
                 for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
                 if "isinstance(" in line and "Policy)" in line]
    assert offenders == []


def test_reading_a_baseline_folder_imports_no_training_code():
    code = ("import sys, handreach.reachers, handreach.rl.baseline_folder; "
            "print(sorted(m for m in ('handreach.rl.baselines', 'torch', 'stable_baselines3') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.slow
def test_a_baseline_report_says_it_is_a_baseline_in_its_title(baseline, tmp_path):
    """Slow (every figure of a baseline's report drawn, ~25 s) and covered in the default run by
    test_report.py::test_report_of_a_baseline_folder, which asserts these two titles (and more)
    of the report of such a folder (make_baseline_folder, 8 hidden units instead of 16)."""
    import shutil

    from handreach.outputs.report import write_report
    folder = shutil.copytree(baseline, tmp_path / "ppo")
    md, html = (path.read_text() for path in write_report(folder, n=3))
    assert md.startswith("# handreach report: ppo (Stable-Baselines3 PPO baseline)\n")
    assert "<title>handreach report: ppo (Stable-Baselines3 PPO baseline)</title>" in html


def test_run_load_opens_a_baseline_folder_as_every_learner_s_run(baseline):
    """``handreach.train`` trains any learner: ``Run.load`` reads its folder, the record being
    baseline.json, the policy any folder's reacher."""
    run = api.Run.load(baseline)
    assert run.summary["algo"] == "ppo" and len(run.learning.to_pandas()) >= 1
    assert isinstance(run.policy(), Reacher) and not isinstance(run.policy(), Policy)
