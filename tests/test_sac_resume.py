"""SAC through ``handreach train`` keeps the learner-folder contract as PPO does
(test_ppo_resume.py): its whole state, replay buffer included, is saved between two updates
(training-state.npz, plain arrays), and a run stopped by signals then resumed is, to the bits,
the run never stopped."""
import os
import signal
import sys

import numpy as np
import pytest

from helpers import sigint_once_under_way

from handreach.cli import main
from handreach.errors import HandreachError

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from handreach.rl import baselines, learner_folder  # noqa: E402
from test_learners import curve_without_times  # noqa: E402

# 2 environments: 120 steps of both, the first 50 of random actions (SAC's warm-up), then one
# update a step; the buffer of 2 x 60 rows wraps after 120 environment steps; a curve row every
# 80 (the curve's evaluations would be half the time at its default spacing).
TINY = dict(n_envs=2, buffer_size=120, learning_starts=100, batch_size=16, steps=240, eval_every=80, curve_pairs=3)
SETS = sum((["--set", f"sac.{k}={v}"] for k, v in TINY.items()), ["--set", "training.learner=sac"])


def train(out, *extra):
    return main(["train", "--out", str(out), *SETS, "--n-eval", "0", "--quiet", *extra])


def same_state_files(a, b):
    with np.load(a / learner_folder.STATE_FILE) as x, np.load(b / learner_folder.STATE_FILE) as y:
        assert x.files == y.files
        for key in x.files:   # config: checkpoint_seconds differs; the times are wall times
            if key not in ("config", "curve/rows", "curve/train_seconds"):
                assert np.array_equal(x[key], y[key], equal_nan=x[key].dtype.kind == "f"), key


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The run never stopped, which the stopped ones must end as."""
    out = tmp_path_factory.mktemp("sac") / "whole"
    assert train(out) == 0
    return out


def test_a_sac_run_stopped_twice_by_signals_resumes_to_the_bits_of_one_never_stopped(tmp_path, monkeypatch, capsys,
                                                                                      whole):
    import stable_baselines3
    real = stable_baselines3.SAC._sample_action

    def sample_then_signal(self, *args, **kwargs):
        # Once in the warm-up (the action space's stream and an empty Adam are saved), once after
        # the buffer wrapped (pos, full, the moments, the entropy coefficient): each stops at the
        # next step's start, where the state is saved whole.
        if self.num_timesteps in (40, 160):
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(stable_baselines3.SAC, "_sample_action", sample_then_signal)
    split = tmp_path / "split"
    capsys.readouterr()
    assert train(split, "--set", "sac.checkpoint_seconds=0.1") == 130   # saves on the way change nothing
    assert "interrupted by SIGINT at environment step 42; its state is saved, continue with" in capsys.readouterr().err
    assert not (split / "baseline.json").exists() and not (split / ".lock").exists()
    with np.load(split / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert state["counters"][0] == 42 and state["replay/pos_full"].tolist() == [21, 0]
        assert "actor_adam/0/step" not in state.files and "action_space_rng" in state.files
    resume = ["train", "--out", str(split), "--resume", "--n-eval", "0", "--quiet"]
    assert main(resume) == 130
    assert "interrupted by SIGINT at environment step 162;" in capsys.readouterr().err
    with np.load(split / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert state["counters"][0] == 162 and state["replay/pos_full"].tolist() == [21, 1]
        assert state["replay/observations"].shape == (60, 2, 65) and "ent_coef_adam/0/exp_avg" in state.files
    monkeypatch.setattr(stable_baselines3.SAC, "_sample_action", real)
    assert main(resume) == 0
    assert (whole / "policy.npz").read_bytes() == (split / "policy.npz").read_bytes()
    assert curve_without_times(whole) == curve_without_times(split)
    same_state_files(whole, split)


def test_a_sac_state_of_other_settings_or_without_its_buffer_is_a_one_line_error(tmp_path):
    out = tmp_path / "s"
    assert train(out, "--set", "sac.steps=20") == 0
    (out / "baseline.json").unlink()
    state = out / learner_folder.STATE_FILE
    with np.load(state) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez(state, **{**arrays, "config": np.array("other")})
    with pytest.raises(HandreachError, match="saved for other settings"):
        baselines.train_folder(out, None, resume=True, n_eval=0, progress=False)
    np.savez(state, **{k: v for k, v in arrays.items() if k != "replay/pos_full"})
    with pytest.raises(HandreachError, match="no 'replay/pos_full' array; the file is not a SAC training state"):
        baselines.train_folder(out, None, resume=True, n_eval=0, progress=False)
    np.savez(state, **{**arrays, "replay/observations": arrays["replay/observations"][:-1]})
    with pytest.raises(HandreachError, match="replay/observations has shape") as info:
        baselines.train_folder(out, None, resume=True, n_eval=0, progress=False)
    assert "\n" not in str(info.value) and "do not fit this SAC" in str(info.value)


def test_sigint_from_the_command_line_stops_sac_between_updates_with_one_line_and_it_resumes_the_same(tmp_path,
                                                                                                     whole):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "handreach", "train", "--out", str(out), *SETS, "--n-eval", "0"]
    # the learning curve's first row after the start: the loop is under way
    code, rest, lines = sigint_once_under_way(cmd, "baseline: ")
    assert code == 130
    assert len(lines) == 1 and "its state is saved, continue with 'handreach train --out" in lines[0]
    assert "Traceback" not in rest
    with np.load(out / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert 80 <= state["counters"][0] < 240
    assert main(["train", "--out", str(out), "--resume", "--n-eval", "0", "--quiet"]) == 0
    assert (whole / "policy.npz").read_bytes() == (out / "policy.npz").read_bytes()
