"""One seed fixes a run bit for bit; another seed gives another run."""
import numpy as np

from handreach.config import Config
from handreach.learning.training import train


def _train(path, seed):
    config = Config().replace("training", trials=4000, seed=seed, log_block=1000)
    train(path, config, progress=False)
    with np.load(path / "checkpoint.npz") as data:
        arrays = {k: data[k].copy() for k in data.files}
    return (path / "learning.csv").read_bytes(), arrays


def test_same_seed_same_run(tmp_path):
    csv_a, ckpt_a = _train(tmp_path / "a", seed=5)
    csv_b, ckpt_b = _train(tmp_path / "b", seed=5)
    assert csv_a == csv_b
    assert ckpt_a.keys() == ckpt_b.keys()
    for key in ckpt_a:
        assert np.array_equal(ckpt_a[key], ckpt_b[key]), key


def test_other_seed_other_run(tmp_path):
    csv_a, ckpt_a = _train(tmp_path / "a", seed=5)
    csv_c, ckpt_c = _train(tmp_path / "c", seed=6)
    assert csv_a != csv_c
    assert not np.array_equal(ckpt_a["w_in"], ckpt_c["w_in"])


def test_the_papers_default_run_is_unchanged(tmp_path):
    """A 30,000-trial seed-0 run of the default config gives the same learning.csv, byte for
    byte, as before the variants (sensor, critic, effort, actuator, noise, stopping) existed:
    every new setting at its default leaves the paper's run alone."""
    import hashlib
    train(tmp_path / "r", Config().replace("training", trials=30_000, seed=0), progress=False)
    digest = hashlib.md5((tmp_path / "r" / "learning.csv").read_bytes()).hexdigest()
    assert digest == "24d354ef3aefa360e757b83ad761e9dd"
