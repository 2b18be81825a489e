"""The red team's method (test_learners.py's, for the gradient learner) on PPO and SAC through
``handreach train``: SIGINT, SIGTERM or SIGKILL at a moment of a tiny run, then the folder
either resumes with ``--resume`` (or, where nothing was saved, reruns) to the bytes of a run
never stopped; never a half folder that blocks it, never a traceback, and one line at SIGINT or
SIGTERM."""
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from handreach.cli import main

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from handreach.rl import learner_folder  # noqa: E402
from test_learners import curve_without_times  # noqa: E402

# Tiny runs of a few seconds; a checkpoint every 0.1 s, so that a moment often falls after one.
TINY = {"ppo": dict(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, steps=512, curve_pairs=3),
        "sac": dict(n_envs=2, buffer_size=120, learning_starts=100, batch_size=16, steps=240, eval_every=80,
                    curve_pairs=3)}


def args(learner, out, **changed):
    sets = sum((["--set", f"{learner}.{k}={v}"] for k, v in {**TINY[learner], **changed}.items()), [])
    return ["train", "--out", str(out), "--set", f"training.learner={learner}", *sets,
            "--set", f"{learner}.checkpoint_seconds=0.1"]


def cli(learner, out, *extra, **changed):
    return [sys.executable, "-m", "handreach", *args(learner, out, **changed), *extra]


def assert_same_run(whole, out):
    assert (whole / "policy.npz").read_bytes() == (out / "policy.npz").read_bytes()
    assert curve_without_times(whole) == curve_without_times(out)


def saved_steps(path) -> int:
    if not path.exists():
        return -1
    with np.load(path, allow_pickle=False) as state:   # replaced atomically: never read half-written
        return int(state["counters"][0])


def wait_for_state(proc, path, after: int = -1, timeout=300):
    """Until ``path`` holds a state later than step ``after``."""
    end = time.monotonic() + timeout
    while saved_steps(path) <= after:
        assert proc.poll() is None, f"the run ended ({proc.returncode}) before {path.name} passed step {after}"
        assert time.monotonic() < end, f"{path.name} did not pass step {after} in {timeout} s"
        time.sleep(0.005)


def wait_for_handlers(proc, timeout=300):
    """Until handreach's command line catches SIGTERM (Linux's /proc shows it), which it does
    from its first line on. Before then a signal is not handreach's to handle: one in the
    interpreter's start kills it silently, and one during ``import handreach`` (Gymnasium's
    import, about half a second) is Python's KeyboardInterrupt with its traceback, a known gap
    that the moments here leave out rather than fail on by chance."""
    status = f"/proc/{proc.pid}/status"
    if not os.path.exists("/proc/self/status"):
        pytest.skip("needs Linux's /proc to see when the command line catches signals")
    end = time.monotonic() + timeout
    while True:
        assert proc.poll() is None, f"the run ended ({proc.returncode}) before it caught signals"
        with open(status) as f:
            caught = int(next(line for line in f if line.startswith("SigCgt:")).split()[1], 16)
        if caught >> (signal.SIGTERM - 1) & 1:
            return
        assert time.monotonic() < end, f"no handler for SIGTERM after {timeout} s"
        time.sleep(0.002)


def test_kill_9_once_ppo_saved_its_state_leaves_a_folder_that_resumes_to_the_same_bytes(tmp_path):
    # 8 rollouts: a checkpoint 0.1 s after the one at the first rollout's end comes well before the end
    whole, out = tmp_path / "whole", tmp_path / "killed"
    assert main([*args("ppo", whole, steps=1024), "--n-eval", "0", "--quiet"]) == 0
    proc = subprocess.Popen(cli("ppo", out, "--n-eval", "0", steps=1024), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    wait_for_state(proc, out / learner_folder.STATE_FILE, after=0)
    proc.kill()
    proc.wait(timeout=60)
    assert not (out / "baseline.json").exists()
    with np.load(out / learner_folder.STATE_FILE, allow_pickle=False) as state:
        assert 0 < state["counters"][0] < 1024
    assert main(["train", "--out", str(out), "--resume", "--n-eval", "0", "--quiet"]) == 0
    assert_same_run(whole, out)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """Per learner, the run never stopped and the lines it printed on stderr (the moments to hit)."""
    runs = {}

    def get(learner):
        if learner not in runs:
            out = tmp_path_factory.mktemp(learner) / "whole"
            result = subprocess.run(cli(learner, out, "--n-eval", "3"), capture_output=True, text=True, timeout=600)
            assert result.returncode == 0, result.stderr[-2000:]
            runs[learner] = out, result.stderr.splitlines()
        return runs[learner]
    return get


@pytest.mark.slow
@pytest.mark.parametrize("learner", ["ppo", "sac"])
@pytest.mark.parametrize("moment", range(5))
def test_a_signal_or_kill_at_a_random_moment_of_an_sb3_run_leaves_a_folder_that_finishes_the_same(
        tmp_path, learner, moment, uninterrupted):
    """A seeded draw of the signal and the moment: a short wait after the command line caught
    signals (the imports of SB3 and torch, the config's write), after the k-th line the uninterrupted run printed (the steps, the learning
    curve's rows, the evaluation, the last writes) or after the first checkpoint."""
    whole, lines = uninterrupted(learner)
    rng = random.Random(f"{learner}-{moment}")
    sig = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
    anchor = rng.choice(["start", "checkpoint", *range(len(lines))])
    out = tmp_path / "hit"
    proc = subprocess.Popen(cli(learner, out, "--n-eval", "3"), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    if anchor == "start":
        wait_for_handlers(proc)
        time.sleep(rng.uniform(0.0, 5.0))
    elif anchor == "checkpoint":
        wait_for_state(proc, out / learner_folder.STATE_FILE)
    else:
        for _ in range(anchor + 1):
            proc.stderr.readline()
        time.sleep(rng.uniform(0.0, 0.3))
    proc.send_signal(sig)
    err = proc.communicate(timeout=300)[1]
    assert "Traceback" not in err, err[-2000:]
    assert proc.returncode in (0, {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGKILL: -9}[sig]), err[-2000:]
    saved = (out / "config.toml").is_file()
    if proc.returncode > 0:
        said = [line for line in err.splitlines() if "interrupted" in line]
        assert len(said) == 1 and err.splitlines()[-1] == said[0], err[-2000:]
        assert ("--resume" in said[0]) == saved, said[0]
    again = subprocess.run(cli(learner, out, "--n-eval", "3", *(["--resume"] if saved else [])),
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    assert_same_run(whole, out)
