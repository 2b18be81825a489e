"""Shared fixtures: small trained runs, made once per test session."""
import pytest

from handreach.config import Config
from handreach.learning.training import train

SMALL_TRIALS = 3000


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A run folder trained for a few thousand trials (seconds): for commands that read a run."""
    out = tmp_path_factory.mktemp("runs") / "tiny"
    config = Config().replace("training", trials=SMALL_TRIALS, seed=7, log_block=1000, checkpoint_every=1000)
    train(out, config, progress=False)
    return out


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """A run trained long enough to reach most targets (about 100k trials, ~5 s)."""
    out = tmp_path_factory.mktemp("runs") / "trained"
    config = Config().replace("training", trials=100_000, seed=1, log_block=10_000)
    train(out, config, progress=False)
    return out
