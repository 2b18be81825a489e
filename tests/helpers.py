"""Checks shared by the test files: a one-line CLI error, and two run folders being the same run."""
import numpy as np

from handreach.cli import main


def fails(capsys, argv, *words, code=2):
    """``handreach ARGV`` exits with ``code`` and one line on stderr that holds every word."""
    returned = main(argv)
    err = capsys.readouterr().err.strip()
    assert returned == code, err
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err
    return err


def run_files(path):
    """(learning.csv, config.toml, checkpoint arrays) of a run folder."""
    with np.load(path / "checkpoint.npz") as data:
        arrays = {k: data[k].copy() for k in data.files}
    return (path / "learning.csv").read_text(), (path / "config.toml").read_text(), arrays


def assert_same_run(a, b):
    """Two run folders hold the same run, bit for bit."""
    csv_a, cfg_a, ck_a = run_files(a)
    csv_b, cfg_b, ck_b = run_files(b)
    assert csv_a == csv_b
    assert cfg_a == cfg_b
    assert ck_a.keys() == ck_b.keys()
    for key in ck_a:
        assert np.array_equal(ck_a[key], ck_b[key]), key
