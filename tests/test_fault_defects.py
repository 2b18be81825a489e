"""Defects found by fault injection: each test fails on the code before its fix."""
import os
import shutil
from pathlib import Path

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
    assert handreach.cli.main(["train", "--out", str(run), "--trials", "20", "--quiet", "--n-eval", "0"]) == 0, capsys.readouterr().err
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


# ---- files that never end, or are no files ------------------------------------------------------

def test_a_config_that_is_a_device_is_refused_in_one_line(tmp_path, capsys):
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", "/dev/zero"],
          "/dev/zero", "is a device, not a regular file")
    assert not (tmp_path / "r").exists()


def test_a_config_folder_or_pipe_is_refused_in_one_line(tmp_path, capsys):
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(tmp_path)], "is a folder")
    pipe = tmp_path / "pipe.toml"
    os.mkfifo(pipe)   # no writer: a blocking open would wait forever
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(pipe)], "pipe.toml", "is a pipe")


def test_a_config_over_one_mebibyte_is_refused_naming_the_limit(tmp_path, capsys):
    big = tmp_path / "big.toml"
    big.write_text("# padding\n" * 110_000)   # 1.1 MB of comments: valid TOML, too long to be a config
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(big)],
          "big.toml", "larger than 1 MiB, the most a config file may hold")


def test_a_plan_that_is_a_device_is_refused_in_one_line(tmp_path, capsys):
    fails(capsys, ["experiment", "/dev/zero", "--out", str(tmp_path / "x"), "--dry-run"],
          "/dev/zero", "not a regular file", "plan")
    assert not (tmp_path / "x").exists()


def test_a_runs_config_that_is_a_device_is_refused_in_one_line(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (run / "config.toml").unlink()
    (run / "config.toml").symlink_to("/dev/zero")
    fails(capsys, ["evaluate", str(run), "--n", "2"], "config.toml", "not a regular file")
    fails(capsys, ["train", "--out", str(run), "--resume", "--trials", "4000"], "config.toml", "not a regular file")


def test_a_run_summary_that_is_a_device_is_refused_in_one_line(tiny_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (run / "train.json").unlink()
    (run / "train.json").symlink_to("/dev/zero")
    with pytest.raises(HandreachError, match="train.json: is a device, not a regular file"):
        handreach.Run.load(run)


# ---- an --out where nothing can be written: refused before any work -----------------------------

def _unwritable(monkeypatch, folder):
    """``folder`` refuses new files, as a read-only mount does even to root."""
    from handreach.runtime import files
    real = files.tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if Path(dir).resolve() == Path(folder).resolve():
            raise PermissionError(13, "Permission denied")
        return real(*args, dir=dir, **kwargs)
    monkeypatch.setattr(files.tempfile, "mkstemp", mkstemp)


def test_train_into_an_unwritable_folder_is_refused_before_the_config(tmp_path, capsys, monkeypatch):
    _unwritable(monkeypatch, tmp_path)
    fails(capsys, ["train", "--out", str(tmp_path / "run"), "--trials", "10"],
          f"--out {tmp_path / 'run'}: cannot write in {tmp_path}", "Permission denied")
    assert list(tmp_path.iterdir()) == []


def test_an_experiment_into_an_unwritable_folder_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    from test_experiment import _plan
    plan = _plan(tmp_path)
    out = tmp_path / "x"
    out.mkdir()
    _unwritable(monkeypatch, out)
    for dry in ([], ["--dry-run"]):
        fails(capsys, ["experiment", str(plan), "--out", str(out), *dry], f"--out {out}: cannot write in {out}")
    assert list(out.iterdir()) == []


# ---- handreach experiment: the dry run checks what the run checks --------------------------------

def test_the_dry_run_refuses_the_evaluation_count_the_run_refuses(tmp_path, capsys):
    from test_experiment import _plan
    plan = _plan(tmp_path)
    plan.write_text(plan.read_text().replace("n = 4", "n = 1e10"))
    for dry in (["--dry-run"], []):
        fails(capsys, ["experiment", str(plan), "--out", str(tmp_path / "x"), *dry],
              "evaluation.n = 10,000,000,000", "the limit is 1,000,000 pairs")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("address", [":", "host", "host:port", "127.0.0.1:99999", "http://h:1", "ray://:10001"])
def test_a_malformed_ray_address_is_one_line_and_leaves_no_folder(tmp_path, capsys, address):
    pytest.importorskip("ray")
    from test_experiment import _plan
    plan = _plan(tmp_path)
    for dry in (["--dry-run"], []):
        fails(capsys, ["experiment", str(plan), "--out", str(tmp_path / "x"), "--engine", "ray",
                       "--address", address, *dry], f"--address {address!r}: not a Ray address", "allowed: auto")
    assert not (tmp_path / "x").exists()
