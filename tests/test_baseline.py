"""handreach baseline on a tiny budget: files, evaluation pairs and refusals.

SAC gets 1,100 steps so that it makes 100 gradient steps (it starts learning after 1,000)."""
import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from handreach.baselines import evaluate_model, reach_pairs  # noqa: E402
from handreach.cli import main  # noqa: E402
from handreach.config import Config  # noqa: E402
from handreach.evaluation import random_pairs  # noqa: E402


@pytest.mark.parametrize("algo, steps, trained", [("sac", 1100, 1100), ("ppo", 300, 2048)])
def test_baseline_trains_saves_and_evaluates(tmp_path, capsys, algo, steps, trained):
    out = tmp_path / algo
    assert main(["baseline", "--algo", algo, "--steps", str(steps), "--out", str(out), "--n-eval", "16"]) == 0
    assert {p.name for p in out.iterdir()} == {"model.zip", "policy.npz", "config.toml", "baseline.json",
                                               "evaluation.json", "evaluation.csv"}
    record = json.loads((out / "baseline.json").read_text())
    assert record["algo"] == algo and record["steps"] == trained   # PPO trains in whole 2048-step rollouts
    summary = json.loads((out / "evaluation.json").read_text())
    assert summary["n"] == 16 and summary["dt"] == 0.01
    assert summary["success_rate"] + summary["penalty_rate"] + summary["timeout_rate"] == pytest.approx(1.0)
    lines = (out / "evaluation.csv").read_text().splitlines()
    assert len(lines) == 17
    # The pairs are those of 'handreach evaluate': random_pairs with the evaluation seed.
    pairs = random_pairs(Config(), 16, Config().evaluation.seed)
    first = lines[1].split(",")
    assert [float(v) for v in first[1:5]] == pairs[0].tolist()
    with np.load(out / "policy.npz", allow_pickle=False) as weights:
        assert len(weights.files) > 0
    assert "success" in capsys.readouterr().out


def test_refuses_a_folder_holding_another_baseline(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["baseline", "--algo", "sac", "--steps", "50", "--out", str(out), "--n-eval", "2"]) == 0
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
    summary, rows = evaluate_model(Constant([0.0, 0.0]), config, pairs)
    assert summary["success_rate"] == 0.5 and summary["timeout_rate"] == 0.5
    assert rows[0]["time_s"] == pytest.approx(0.01)


def test_missing_extra_names_the_install_command(monkeypatch, tmp_path, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)   # as if not installed
    assert main(["baseline", "--algo", "ppo", "--steps", "10", "--out", str(tmp_path / "x"), "--n-eval", "2"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'handreach[sb3]'" in err and "stable_baselines3" in err
    assert not (tmp_path / "x").exists()
