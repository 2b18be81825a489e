"""Training N trials then resuming to 2N equals training 2N in one go, bit for bit,
also when the run is cut by Ctrl-C."""
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from handreach.config import Config
from handreach.errors import HandreachError
from handreach.learning.training import train
from helpers import assert_same_run






def _config(trials):
    # log_block and checkpoint_every that do not divide N, so a resume starts mid-block.
    return Config().replace("training", trials=trials, seed=2, log_block=700, checkpoint_every=900)


def test_resume_to_2n_equals_2n_in_one_go(tmp_path):
    n = 2500
    train(tmp_path / "straight", _config(2 * n), progress=False)
    train(tmp_path / "split", _config(n), progress=False)
    train(tmp_path / "split", resume=True, trials=2 * n, progress=False)
    assert_same_run(tmp_path / "straight", tmp_path / "split")


def test_resume_with_a_matching_config_file_is_allowed(tmp_path):
    train(tmp_path / "r", _config(1000), progress=False)
    summary = train(tmp_path / "r", _config(1200), resume=True, progress=False)
    assert summary["trials"] == 1200


def test_resume_refuses_a_budget_below_what_is_done(tmp_path):
    train(tmp_path / "r", _config(1000), progress=False)
    with pytest.raises(HandreachError, match="below the 1,000 trials"):
        train(tmp_path / "r", resume=True, trials=500, progress=False)


def test_ctrl_c_saves_a_whole_checkpoint_and_resume_equals_uninterrupted(tmp_path):
    total = 40_000
    config_path = tmp_path / "config.toml"
    config_path.write_text(Config().replace("training", seed=4, log_block=1000,
                                            checkpoint_every=100_000).to_toml())
    cmd = [sys.executable, "-m", "handreach.cli", "train", "--config", str(config_path),
           "--trials", str(total)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "cut")], stderr=subprocess.PIPE, text=True, env=env)
    # The progress line at the first tenth proves training is under way; cut it there.
    for line in proc.stderr:
        if line.startswith("train: ") and " trials (" in line:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err
    cut = Config.load(tmp_path / "cut" / "config.toml")
    with np.load(tmp_path / "cut" / "checkpoint.npz") as data:
        done = int(data["learner.trials"])
    assert 0 < done < total, "the run should have been cut before its end"
    assert cut.training.trials == total
    resumed = subprocess.run(cmd[:4] + ["--out", str(tmp_path / "cut"), "--resume", "--quiet"],
                             capture_output=True, text=True, env=env)
    assert resumed.returncode == 0, resumed.stderr
    straight = subprocess.run(cmd + ["--out", str(tmp_path / "straight"), "--quiet"],
                              capture_output=True, text=True, env=env)
    assert straight.returncode == 0, straight.stderr
    assert_same_run(tmp_path / "straight", tmp_path / "cut")
