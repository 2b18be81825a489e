"""Defects found by fault injection: each test fails on the code before its fix."""
import pytest

import handreach
import handreach.cli
from handreach.errors import HandreachError
from helpers import fails


# ---- a run killed while its config.toml was first written -------------------------------------

def _killed_while_writing_the_config(folder):
    """What kill -9 leaves when it lands inside config.toml's atomic write: the lock file and a temporary."""
    folder.mkdir()
    (folder / ".lock").write_text("handreach train (pid 99999 on gone, since 2024-01-01 00:00:00)")
    (folder / ".config.toml.k2j3h4.tmp").write_text("[task]\ndt = 0.0")


def test_resume_of_a_run_killed_before_its_config_says_how_to_start_again(tmp_path, capsys):
    run = tmp_path / "run"
    _killed_while_writing_the_config(run)
    fails(capsys, ["train", "--out", str(run), "--resume"], "holds no run", "without --resume")
    assert list(run.iterdir()) == []   # its leftovers are gone: the folder is empty, as a new run needs


def test_a_run_killed_before_its_config_starts_again_without_resume(tmp_path, capsys):
    run = tmp_path / "run"
    _killed_while_writing_the_config(run)
    assert handreach.cli.main(["train", "--out", str(run), "--trials", "20", "--quiet"]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in run.iterdir()) == ["checkpoint.npz", "config.toml", "learning.csv", "train.json"]


# ---- the API's errors spell its own keywords ----------------------------------------------------

def test_the_api_says_resume_true_for_a_used_folder(tiny_run):
    with pytest.raises(HandreachError, match="resume = True") as caught:
        handreach.train(tiny_run, tiny_run / "config.toml")
    assert "--resume" not in str(caught.value)


def test_the_api_says_resume_true_for_a_folder_with_no_run(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(HandreachError, match="without resume = True"):
        handreach.train(tmp_path / "empty", resume=True)
