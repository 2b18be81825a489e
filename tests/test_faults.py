"""Fault injection: ``kill -9`` at random moments of a small run, during the compile,
before the first checkpoint, during checkpoint writes and between them. After every
kill the folder resumes (or restarts) to a run bit-identical to an uninterrupted one.

The default run kills 6 times; ``-m slow`` runs the 20-kill version.
"""
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from handreach.config import Config
from handreach.learning.training import train
from helpers import assert_same_run

TRIALS = 6000


def _config():
    # Checkpoints every 200 trials (a few ms apart), so that kills often land inside a write.
    return Config().replace("training", trials=TRIALS, seed=5, log_block=500, checkpoint_every=200)






def _state(run):
    """What a kill left behind."""
    if not run.exists() or not [p for p in run.iterdir() if p.name != ".lock"]:
        return "nothing"
    if list(run.glob(".*.tmp")):
        return "inside a write"
    if not (run / "checkpoint.npz").exists():
        return "config only"
    with np.load(run / "checkpoint.npz") as data:
        done = int(data["learner.trials"])
    return "trial 0" if done == 0 else ("finished" if done >= TRIALS else "mid-run")


def _kill_and_check(tmp_path, n_kills):
    reference = tmp_path / "reference"
    train(reference, _config(), progress=False)
    config_file = tmp_path / "config.toml"
    config_file.write_text(_config().to_toml())
    run = tmp_path / "run"
    rng = random.Random(20261216)
    cold_cache = tmp_path / "cold-numba-cache"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    seen = []
    for kill in range(n_kills):
        resume = (run / "config.toml").exists()
        argv = [sys.executable, "-m", "handreach.cli", "train", "--out", str(run), "--quiet"]
        argv += ["--resume"] if resume else ["--config", str(config_file)]
        mode = "compile" if kill == 0 else ("start" if kill % 2 else "training")
        # The first kill uses an empty numba cache: the process spends seconds compiling.
        proc = subprocess.Popen(argv, env=dict(env, NUMBA_CACHE_DIR=str(cold_cache)) if mode == "compile" else env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if mode in ("training", "compile"):   # a random moment after the first checkpoint appeared
            deadline = time.time() + 120
            while not (run / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
                time.sleep(0.005)
            # Cold, the learning loop then compiles for many seconds: a kill within 2 s lands in it.
            time.sleep(rng.uniform(0.2, 2.0) if mode == "compile" else rng.uniform(0.0, 0.8))
        else:                    # a random moment from the start: imports, config, first checkpoint
            time.sleep(rng.uniform(0.0, 2.5))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        state = _state(run)
        seen.append((mode, state))
        if state == "finished":
            shutil.rmtree(run)   # nothing left to interrupt: start over
            continue
        # This very folder, resumed (or restarted) to the end, equals the reference.
        copy = tmp_path / f"after-kill-{kill}"
        shutil.copytree(run, copy) if run.exists() else None
        if state == "nothing":
            train(copy, _config(), progress=False)
        else:
            train(copy, resume=True, progress=False)
        assert_same_run(reference, copy)
        assert not list(copy.glob(".*.tmp"))
    return seen


def _report(seen):
    counts = {}
    for _, state in seen:
        counts[state] = counts.get(state, 0) + 1
    print("kills:", len(seen), counts)
    return counts


def test_kill_9_six_times_every_folder_resumes_to_the_same_run(tmp_path):
    seen = _kill_and_check(tmp_path, 6)
    counts = _report(seen)
    assert sum(counts.values()) == 6
    assert seen[0] == ("compile", "trial 0")   # killed while compiling, after the trial-0 checkpoint


@pytest.mark.slow
def test_kill_9_twenty_times_every_folder_resumes_to_the_same_run(tmp_path):
    counts = _report(_kill_and_check(tmp_path, 20))
    assert sum(counts.values()) == 20
    # The kills must have hit the run at different stages, not only before or after it.
    assert counts.get("mid-run", 0) + counts.get("inside a write", 0) >= 3


@pytest.mark.parametrize("nth_replace", [1, 2, 3, 5, 9])
def test_kill_9_inside_a_write_leaves_a_folder_that_resumes_to_the_same_run(tmp_path, nth_replace):
    """SIGKILL with a file's new version written and synced but not yet renamed into place:
    the 1st replace is config.toml, the 2nd the trial-0 checkpoint, the 3rd learning.csv's
    header, then checkpoints, each after its rows were appended."""
    reference = tmp_path / "reference"
    train(reference, _config(), progress=False)
    config_file = tmp_path / "config.toml"
    config_file.write_text(_config().to_toml())
    run = tmp_path / "run"
    code = ("import os, sys, signal\n"
            "from handreach.runtime import files\n"
            "real, calls = os.replace, [0]\n"
            "def replace(src, dst):\n"
            "    calls[0] += 1\n"
            f"    if calls[0] == {nth_replace}:\n"
            "        os.kill(os.getpid(), signal.SIGKILL)\n"
            "    return real(src, dst)\n"
            "files.os.replace = replace\n"
            "from handreach.cli import main\n"
            f"sys.exit(main(['train', '--out', {str(run)!r}, '--config', {str(config_file)!r}, '--quiet']))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert result.returncode == -signal.SIGKILL
    assert list(run.glob(".*.tmp")), "the kill should leave the half-done write's temporary file"
    if (run / "config.toml").exists():
        train(run, resume=True, progress=False)
    else:
        train(run, _config(), progress=False)
    assert not list(run.glob(".*.tmp"))
    assert_same_run(reference, run)
