"""What training tells while it runs, and what it records: a line per tenth off a
terminal, learning.csv appended (not rewritten) per block, versions in train.json."""
import json
import re
import subprocess
import sys

from handreach.learning import training
from handreach.config import Config
from handreach.learning.training import tenth_boundary, train


def test_tenth_boundaries_are_exact():
    assert [tenth_boundary(d, 20_000) for d in (0, 1999, 2000, 14_999, 15_000, 19_999)] == [
        2000, 2000, 4000, 16_000, 16_000, 20_000]
    assert tenth_boundary(0, 7) == 1 and tenth_boundary(6, 7) == 7


def test_off_a_terminal_one_line_per_tenth_none_skipped(tmp_path):
    result = subprocess.run([sys.executable, "-m", "handreach.cli", "train", "--out", str(tmp_path / "r"),
                             "--trials", "20000", "--set", "training.log_block=3000", "--n-eval", "0"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    counts = [int(m.group(1).replace(",", "")) for m in map(re.compile(r"^train: ([\d,]+)/20,000 trials").match,
                                                          result.stderr.splitlines()) if m]
    assert counts == list(range(2000, 20001, 2000))
    assert "nan" not in result.stderr
    assert "recent success" in result.stderr.splitlines()[-1]


def test_learning_csv_is_appended_per_block_not_rewritten(tmp_path, monkeypatch):
    writes = []
    real = training.atomic_write_text

    def counting(path, text):
        writes.append(path.name)
        return real(path, text)

    monkeypatch.setattr(training, "atomic_write_text", counting)
    config = Config().replace("training", trials=2000, seed=1, log_block=10, checkpoint_every=500)
    train(tmp_path / "r", config, progress=False)
    assert writes.count("learning.csv") == 1          # the header, once; rows are appended
    rows = (tmp_path / "r" / "learning.csv").read_text().splitlines()
    assert len(rows) == 1 + 200
    assert [int(r.split(",")[0]) for r in rows[1:]] == list(range(10, 2001, 10))


def test_train_json_records_what_exact_resumption_depends_on(tmp_path):
    import llvmlite
    import numba
    import numpy
    train(tmp_path / "r", Config().replace("training", trials=50), progress=False)
    info = json.loads((tmp_path / "r" / "train.json").read_text())
    assert (info["numpy"], info["numba"], info["llvmlite"]) == (numpy.__version__, numba.__version__,
                                                               llvmlite.__version__)
    inside_git = subprocess.run(["git", "-C", str(training.Path(training.__file__).parent), "rev-parse", "HEAD"],
                                capture_output=True, text=True)
    if inside_git.returncode == 0:
        assert info["git_commit"] == inside_git.stdout.strip()
        assert isinstance(info["git_dirty"], bool)
