"""PPO through ``handreach train`` keeps the learner-folder contract: its whole state is saved
between two rollouts (training-state.npz, plain arrays), and a run stopped by a signal then
resumed is, to the bits, the run never stopped."""
import os
import signal
import subprocess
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

# 2 environments x 64 steps: 4 rollouts of 128 steps; a curve row after each rollout.
TINY = dict(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, steps=512, curve_pairs=5)
SETS = sum((["--set", f"ppo.{k}={v}"] for k, v in TINY.items()), ["--set", "training.learner=ppo"])


def train(out, *extra):
    return main(["train", "--out", str(out), *SETS, "--n-eval", "0", "--quiet", *extra])


def test_a_ppo_run_stopped_by_a_signal_resumes_to_the_bits_of_one_never_stopped(tmp_path, monkeypatch, capsys):
    import stable_baselines3
    whole = tmp_path / "whole"
    assert train(whole) == 0
    real = stable_baselines3.PPO.train
    calls = []

    def train_then_signal(self):
        calls.append(1)
        if len(calls) == 2:   # a Ctrl-C during the second update: it stops at the next rollout's start
            os.kill(os.getpid(), signal.SIGINT)
        return real(self)

    monkeypatch.setattr(stable_baselines3.PPO, "train", train_then_signal)
    split = tmp_path / "split"
    capsys.readouterr()
    assert train(split, "--set", "ppo.checkpoint_seconds=0.1") == 130   # saves on the way change nothing
    err = capsys.readouterr().err
    assert "interrupted by SIGINT at environment step 256; its state is saved, continue with" in err
    assert not (split / "baseline.json").exists() and not (split / ".lock").exists()
    with np.load(split / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert state["counters"][0] == 256 and len(state["curve/rows"]) == 3
    monkeypatch.setattr(stable_baselines3.PPO, "train", real)
    assert main(["train", "--out", str(split), "--resume", "--n-eval", "0", "--quiet"]) == 0
    assert (whole / "policy.npz").read_bytes() == (split / "policy.npz").read_bytes()
    assert curve_without_times(whole) == curve_without_times(split)
    with np.load(whole / learner_folder.STATE_FILE) as a, np.load(split / learner_folder.STATE_FILE) as b:
        assert a.files == b.files
        for key in a.files:   # Adam, the environments, the random streams, the counters (not the times)
            if key not in ("config", "curve/rows", "curve/train_seconds"):   # config: checkpoint_seconds
                assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key


def test_a_ppo_state_of_other_settings_or_corrupt_is_a_one_line_error(tmp_path):
    out = tmp_path / "p"
    assert train(out, "--set", "ppo.steps=128") == 0
    (out / "baseline.json").unlink()
    state = out / learner_folder.STATE_FILE
    with np.load(state) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez(state, **{**arrays, "config": np.array("other")})
    with pytest.raises(HandreachError, match="saved for other settings"):
        baselines.train_folder(out, None, resume=True, n_eval=0, progress=False)
    state.write_bytes(b"not a zip")
    with pytest.raises(HandreachError, match="training-state.npz: not a readable training state") as info:
        baselines.train_folder(out, None, resume=True, n_eval=0, progress=False)
    assert "\n" not in str(info.value)


def test_sigint_from_the_command_line_stops_ppo_between_rollouts_with_one_line(tmp_path):
    out = tmp_path / "p"
    sets = sum((["--set", f"ppo.{k}={v}"] for k, v in {**TINY, "steps": 20_000}.items()),
               ["--set", "training.learner=ppo"])
    # the first row after a rollout: the loop is under way
    code, rest, lines = sigint_once_under_way(
        [sys.executable, "-m", "handreach", "train", "--out", str(out), *sets, "--n-eval", "0"], "baseline: ")
    assert code == 130
    assert len(lines) == 1 and "its state is saved, continue with 'handreach train --out" in lines[0]
    assert "Traceback" not in rest
    with np.load(out / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert 0 < state["counters"][0] < 20_000 and state["counters"][0] % 128 == 0


def test_the_env_state_put_back_replays_the_same_steps_and_resets():
    from handreach.rl.hand_reach import HandReachEnv
    env = HandReachEnv()
    env.reset(seed=4)
    actions = np.random.default_rng(0).uniform(-1, 1, (400, 2))

    def play(env):
        out = []
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(a)
            out.append((obs.tobytes(), reward))
            if terminated or truncated:
                out.append(env.reset()[0].tobytes())   # the reset stream (np_random) is part of the state
        return out

    for a in actions[:7]:
        env.step(a)
    saved = env.get_state()
    assert all(isinstance(v, np.ndarray) and v.dtype != object for v in saved.values())
    first = play(env)
    assert any(isinstance(x, bytes) for x in first)   # an episode ended and the next was reset
    other = HandReachEnv()
    other.set_state(saved)
    assert play(other) == first
