"""The run folder's guarantees: one writer, always resumable, learning.csv never
ahead of the checkpoint, true messages, one-line errors for disk trouble."""
import errno
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from handreach.runtime import files
from handreach.cli import main
from handreach.config import Config
from handreach.errors import HandreachError
from handreach.learning.training import TrainingInterrupted, train
from helpers import assert_same_run, fails

CMD = [sys.executable, "-m", "handreach.cli", "train"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def _config(trials=2000, **training):
    settings = dict(trials=trials, seed=3, log_block=500, checkpoint_every=1000)
    settings.update(training)
    return Config().replace("training", **settings)


def _arrays(path):
    with np.load(path / "checkpoint.npz") as data:
        return {k: data[k].copy() for k in data.files}






# ---- 1. interrupted before the first periodic checkpoint -------------------------------

def test_a_new_run_is_resumable_from_its_first_moment(tmp_path):
    """Config and the trial-0 checkpoint are on disk before the loop starts: a run stopped
    right then (as kill -9 during the compile would) resumes to the uninterrupted run."""
    config = _config(checkpoint_every=10**6)
    train(tmp_path / "whole", config, progress=False)
    cut = tmp_path / "cut"
    train(cut, config.replace("training", trials=1), progress=False)   # stands in for a run cut at once
    (cut / "train.json").unlink()   # a killed run writes no train.json
    train(cut, resume=True, trials=2000, progress=False)
    assert_same_run(tmp_path / "whole", cut)


def test_a_folder_with_only_a_config_restarts_from_trial_0(tmp_path):
    """kill -9 between the config and the first checkpoint: resume draws the same start."""
    config = _config()
    train(tmp_path / "whole", config, progress=False)
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "config.toml").write_text(config.to_toml())
    train(cut, resume=True, progress=False)
    assert_same_run(tmp_path / "whole", cut)


def test_a_lost_checkpoint_of_a_trained_run_is_not_silently_restarted(tmp_path):
    train(tmp_path / "r", _config(), progress=False)
    (tmp_path / "r" / "checkpoint.npz").unlink()
    with pytest.raises(HandreachError, match="no checkpoint here, although"):
        train(tmp_path / "r", resume=True, progress=False)


def test_sigint_during_the_compile_leaves_a_true_message_and_a_resumable_run(tmp_path):
    """A cold numba cache makes the compile last seconds; SIGINT then stops at once."""
    cache = tmp_path / "numba-cache"
    env = dict(ENV, NUMBA_CACHE_DIR=str(cache))
    out = tmp_path / "cut"
    proc = subprocess.Popen(CMD + ["--out", str(out), "--trials", "600", "--seed", "3"], env=env,
                            stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:   # announced, since a cold compile takes a while: stop it right there
        if "compiling the learning loop" in line:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "at trial 0" in err and "checkpoint saved" in err and "--resume" in err
    assert int(_arrays(out)["learner.trials"]) == 0
    assert subprocess.run(CMD + ["--out", str(out), "--resume", "--quiet"], env=ENV).returncode == 0
    assert subprocess.run(CMD + ["--out", str(tmp_path / "whole"), "--trials", "600", "--seed", "3", "--quiet"],
                          env=ENV).returncode == 0
    assert_same_run(tmp_path / "whole", out)


def test_a_signal_during_the_compile_raises_nothing_inside_it_and_stops_after_it(tmp_path, monkeypatch):
    """From the API, SIGINT during the warm-up raises nothing where it lands (inside numba's
    compiler an exception is unsafe: swallowed by a C callback, or a crash on the way out);
    the compile runs to its end, then the run stops at trial 0 with its checkpoint, and
    resumes to the whole run."""
    from handreach.learning import training
    real = training.learner_core.run_trials
    compiled_to_the_end = []

    def compile_hit_by_a_signal(n_trials, *args):
        if n_trials == 0:                          # the warm-up
            signal.raise_signal(signal.SIGINT)     # the old handler raised here
            compiled_to_the_end.append(True)
        return real(n_trials, *args)

    monkeypatch.setattr(training.learner_core, "run_trials", compile_hit_by_a_signal)
    # The caller's handler: Python's default_int_handler, or SIG_IGN where the suite was started
    # in the background of a shell without job control (which starts it with SIGINT ignored).
    callers = signal.getsignal(signal.SIGINT)
    with pytest.raises(TrainingInterrupted) as stopped:
        train(tmp_path / "cut", _config(600), progress=False)
    assert compiled_to_the_end == [True]
    assert stopped.value.signum == signal.SIGINT and stopped.value.trials == 0
    assert signal.getsignal(signal.SIGINT) is callers        # put back
    monkeypatch.setattr(training.learner_core, "run_trials", real)
    assert int(_arrays(tmp_path / "cut")["learner.trials"]) == 0
    train(tmp_path / "cut", resume=True, progress=False)
    train(tmp_path / "whole", _config(600), progress=False)
    assert_same_run(tmp_path / "whole", tmp_path / "cut")


def test_sigterm_saves_a_checkpoint_and_exits_143(tmp_path):
    out = tmp_path / "cut"
    proc = subprocess.Popen(CMD + ["--out", str(out), "--trials", "60000", "--seed", "3"], env=ENV,
                            stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:
        if line.startswith("train: ") and " trials (" in line:
            break
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "SIGTERM" in err and "checkpoint saved" in err
    done = int(_arrays(out)["learner.trials"])
    assert 0 < done < 60000
    assert not json.loads((out / "train.json").read_text())["finished"]


# ---- 2. one writer ---------------------------------------------------------------------

def test_a_second_writer_is_refused_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    holder = files.FolderLock(out, "handreach train").acquire()
    try:
        err = fails(capsys, ["train", "--out", str(out), "--trials", "10"], "in use by", f"pid {os.getpid()}")
        assert "handreach train" in err
    finally:
        holder.release()
    assert main(["train", "--out", str(out), "--trials", "10", "--quiet"]) == 0


def test_a_lock_left_by_a_killed_process_does_not_block(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    code = ("import sys, os; from handreach.runtime.files import FolderLock; "
            f"FolderLock({str(out)!r}, 'x').acquire(); os.kill(os.getpid(), 9)")
    subprocess.run([sys.executable, "-c", code])
    assert (out / ".lock").exists()          # the file stays, its flock died with the process
    train(out, _config(trials=10), progress=False)
    assert not (out / ".lock").exists()


def test_two_concurrent_trainers_one_wins_and_the_run_is_whole(tmp_path):
    out = tmp_path / "run"
    argv = CMD + ["--out", str(out), "--trials", "20000", "--seed", "3", "--quiet"]
    procs = [subprocess.Popen(argv, env=ENV, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=180), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    loser = [err for code, err in results if code == 2][0]
    assert "in use by" in loser or "already holds this run" in loser
    train(tmp_path / "alone", Config().replace("training", trials=20000, seed=3), progress=False)
    assert_same_run(tmp_path / "alone", out)


# ---- 5. finished means finished ----------------------------------------------------------

def test_an_interrupted_run_inside_one_block_is_not_finished(tmp_path, monkeypatch):
    """Ctrl-C while the whole budget fits in one log block used to mark the run finished
    with a header-only learning.csv."""
    from handreach.learning import training
    real = training.learner_core.run_trials

    def interrupt_after_first_chunk(*args):
        status = real(*args)
        if args[0] > 0:
            os.kill(os.getpid(), signal.SIGINT)
        return status

    monkeypatch.setattr(training.learner_core, "run_trials", interrupt_after_first_chunk)
    config = _config(trials=3000, log_block=10_000)
    with pytest.raises(TrainingInterrupted) as stop:
        train(tmp_path / "r", config, progress=False)
    assert 0 < stop.value.trials < 3000
    summary = json.loads((tmp_path / "r" / "train.json").read_text())
    assert summary["finished"] is False and summary["trials"] == stop.value.trials
    monkeypatch.undo()
    train(tmp_path / "r", resume=True, progress=False)
    train(tmp_path / "whole", config, progress=False)
    assert_same_run(tmp_path / "whole", tmp_path / "r")
    assert len((tmp_path / "r" / "learning.csv").read_text().splitlines()) == 2


# ---- 7. disk trouble is a one-line error, and learning.csv stays with the checkpoint ------

def _failing_replace(after_n, error):
    calls = {"n": 0}
    real = os.replace

    def replace(src, dst):
        calls["n"] += 1
        if calls["n"] > after_n:
            raise OSError(error, os.strerror(error))
        return real(src, dst)
    return replace


@pytest.mark.parametrize("error", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_a_write_failure_is_one_line_and_leaves_no_temporary(tmp_path, capsys, monkeypatch, error):
    monkeypatch.setattr(files.os, "replace", _failing_replace(0, error))
    err = fails(capsys, ["train", "--out", str(tmp_path / "r"), "--trials", "10", "--quiet"],
                 "cannot write", os.strerror(error))
    assert not list((tmp_path / "r").glob(".*.tmp")) if (tmp_path / "r").exists() else True
    assert "Traceback" not in err


def test_a_full_disk_during_resume_keeps_learning_csv_with_the_checkpoint(tmp_path, monkeypatch):
    out = tmp_path / "r"
    train(out, _config(trials=2000), progress=False)
    before_csv, before_ckpt = (out / "learning.csv").read_text(), _arrays(out)
    # config.toml is rewritten first; the next replace is the first checkpoint of the resumed run.
    monkeypatch.setattr(files.os, "replace", _failing_replace(1, errno.ENOSPC))
    with pytest.raises(HandreachError, match="No space left"):
        train(out, resume=True, trials=4000, progress=False)
    monkeypatch.undo()
    assert (out / "learning.csv").read_text() == before_csv
    after = _arrays(out)
    assert all(np.array_equal(before_ckpt[k], after[k]) for k in after)
    assert not list(out.glob(".*.tmp"))
    train(out, resume=True, trials=4000, progress=False)
    train(tmp_path / "whole", _config(trials=4000), progress=False)
    assert_same_run(tmp_path / "whole", out)


def test_out_naming_a_file(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    fails(capsys, ["train", "--out", str(tmp_path / "f"), "--trials", "10"], "is a file")


def test_learning_csv_with_non_utf8_bytes(tmp_path, capsys):
    out = tmp_path / "r"
    train(out, _config(trials=1000), progress=False)
    (out / "learning.csv").write_bytes(b"\xff\xfe garbage")
    fails(capsys, ["train", "--out", str(out), "--resume", "--trials", "2000"], "learning.csv", "UTF-8")


def test_stale_temporaries_of_a_killed_write_are_removed(tmp_path):
    out = tmp_path / "r"
    train(out, _config(trials=1000), progress=False)
    (out / ".checkpoint.npz.abc123.tmp").write_bytes(b"half")
    train(out, resume=True, trials=1500, progress=False)
    assert not list(out.glob(".*.tmp"))


# ---- 9. flags with --resume apply to the saved config -------------------------------------

def test_resume_flags_apply_to_the_saved_config(tmp_path, capsys):
    out = str(tmp_path / "r")
    assert main(["train", "--out", out, "--trials", "500", "--set", "learner.zeta=2", "--quiet"]) == 0
    assert main(["train", "--out", out, "--resume", "--seed", "0", "--trials", "800", "--quiet"]) == 0
    assert main(["train", "--out", out, "--resume", "--set", "learner.zeta=2", "--trials", "900", "--quiet"]) == 0
    fails(capsys, ["train", "--out", out, "--resume", "--set", "learner.zeta=3"], "learner.zeta", "2.0 vs 3.0")


def test_reproduce_into_another_seeds_folder_names_no_missing_flag(tmp_path, capsys):
    out = str(tmp_path / "r")
    assert main(["train", "--out", out, "--trials", "300", "--quiet"]) == 0   # reproduce's config, seed 0
    capsys.readouterr()
    err = fails(capsys, ["reproduce", "--out", out, "--seed", "1", "--trials", "300", "--quiet"],
                 "training.seed", "another folder")
    assert "--resume" not in err


# ---- a run folder's files edited or damaged by hand ------------------------------------------

def _small_run(tmp_path):
    out = tmp_path / "z"
    train(out, _config(1000).replace("learner", zeta=2.0).replace("training", seed=9), progress=False)
    return out


@pytest.mark.parametrize("command", [["train", "--out", "{run}", "--resume"], ["evaluate", "{run}", "--n", "3"]])
def test_an_empty_config_is_refused_and_left_as_it_is(tmp_path, capsys, command):
    """Never 'all defaults': the run's real settings would be silently replaced."""
    out = _small_run(tmp_path)
    (out / "config.toml").write_text("")
    fails(capsys, [a.format(run=out) for a in command], "config.toml", "empty", "restore")
    assert (out / "config.toml").read_text() == ""


def test_a_config_missing_a_key_is_refused_naming_it(tmp_path, capsys):
    out = _small_run(tmp_path)
    text = (out / "config.toml").read_text()
    (out / "config.toml").write_text("".join(line + "\n" for line in text.splitlines()
                                             if not line.startswith("zeta ")))
    fails(capsys, ["train", "--out", str(out), "--resume"], "config.toml", "learner.zeta")


def test_a_config_replaced_by_another_whole_one_is_refused_by_the_checkpoint(tmp_path, capsys):
    out = _small_run(tmp_path)
    (out / "config.toml").write_text(Config().replace("training", seed=9).to_toml())   # zeta back to 1.0
    fails(capsys, ["train", "--out", str(out), "--resume"], "checkpoint.npz", "config.toml", "other settings")


@pytest.mark.parametrize("slot, value", [("trials", -100.0), ("trials", 2500.5), ("steps", 3.5)])
def test_a_checkpoint_with_an_impossible_counter_is_refused(tmp_path, capsys, slot, value):
    out = _small_run(tmp_path)
    arrays = _arrays(out)
    arrays[f"learner.{slot}"] = np.array(value)
    np.savez(out / "checkpoint.npz", **arrays)
    learning = (out / "learning.csv").read_text()
    fails(capsys, ["train", "--out", str(out), "--resume", "--trials", "2000"], "checkpoint.npz", repr(value),
          "whole number")
    assert (out / "learning.csv").read_text() == learning


@pytest.mark.parametrize("slot, value, words", [
    ("trials", 1e300, ("trial counter = 1e+300", "0..2**53")),
    ("steps", 10.0, ("step counter = 10.0 is below the trial counter",)),
])
def test_a_checkpoint_names_the_counter_that_is_wrong(tmp_path, capsys, slot, value, words):
    out = _small_run(tmp_path)
    arrays = _arrays(out)
    arrays[f"learner.{slot}"] = np.array(value)
    np.savez(out / "checkpoint.npz", **arrays)
    err = fails(capsys, ["train", "--out", str(out), "--resume", "--trials", "2000"], "checkpoint.npz", *words)
    assert slot != "trials" or "step counter" not in err


@pytest.mark.parametrize("command", [["train", "--out", "{long}"], ["evaluate", "{long}"],
                                     ["experiment", "{plan}", "--out", "{long}"]])
def test_a_path_part_longer_than_the_file_system_allows_is_one_line(tmp_path, capsys, command):
    plan = tmp_path / "plan.toml"
    plan.write_text('[plan]\nname = "p"\ntrials = 100\nseeds = [0]\n[factors]\n"learner.zeta" = [1.0]\n')
    long = str(tmp_path / ("x" * 300) / "run")
    err = fails(capsys, [a.format(long=long, plan=plan) for a in command], "x" * 30)
    assert "Traceback" not in err


# ---- the checkpoint saves the learner's state by name -------------------------------------

def test_the_checkpoint_holds_the_learner_state_and_block_statistics_by_name(tmp_path):
    from handreach.core import learner as learner_core
    from handreach.learning.runs import load_checkpoint, load_config
    out = _small_run(tmp_path)
    arrays = _arrays(out)
    assert int(arrays["format"]) == 2 and "learner_state" not in arrays and "block_stats" not in arrays
    assert {f"learner.{n}" for n in learner_core.LEARNER_STATE_NAMES} <= set(arrays)
    assert {f"block.{n}" for n in learner_core.STATS_NAMES} <= set(arrays)
    ckpt = load_checkpoint(out, load_config(out))
    assert ckpt.learner["trials"] == 1000 == ckpt.trials and ckpt.learner["steps"] == ckpt.steps
    assert ckpt.learner["n_max"] == float(arrays["learner.n_max"])
    assert list(ckpt.learner_state) == [float(arrays[f"learner.{n}"]) for n in learner_core.LEARNER_STATE_NAMES]


def test_a_checkpoint_of_the_older_positional_format_is_read_and_resumes_the_same(tmp_path):
    """Format 1 saved the two records as arrays in the core's slot order."""
    from handreach.core import learner as learner_core
    out = _small_run(tmp_path)
    arrays = _arrays(out)
    old = {k: v for k, v in arrays.items() if not k.startswith(("learner.", "block."))}
    old["format"] = np.array(1)
    old["learner_state"] = np.array([arrays[f"learner.{n}"] for n in learner_core.LEARNER_STATE_NAMES])
    old["block_stats"] = np.array([arrays[f"block.{n}"] for n in learner_core.STATS_NAMES])
    legacy = tmp_path / "legacy"
    import shutil
    shutil.copytree(out, legacy)
    np.savez(legacy / "checkpoint.npz", **old)
    train(out, _config(2000).replace("learner", zeta=2.0).replace("training", seed=9), resume=True, progress=False)
    train(legacy, _config(2000).replace("learner", zeta=2.0).replace("training", seed=9), resume=True,
          progress=False)
    assert (legacy / "learning.csv").read_bytes() == (out / "learning.csv").read_bytes()
    assert int(_arrays(legacy)["format"]) == 2   # rewritten in the current format


@pytest.mark.parametrize("edit, words", [
    (lambda a: a.update(format=np.array(7)), ["checkpoint format 7", "allowed: 1, 2"]),
    (lambda a: a.pop("learner.gain"), ["corrupt checkpoint", "no 'learner.gain' value"]),
    (lambda a: a.update({"block.reached": np.array([1.0, 2.0])}), ["'block.reached'", "expected one float"]),
    (lambda a: a.update({"learner.gain": np.array(np.nan)}), ["'learner.gain'", "NaN or infinity"]),
])
def test_a_checkpoint_of_an_unknown_format_or_missing_a_named_slot_is_refused(tmp_path, capsys, edit, words):
    out = _small_run(tmp_path)
    arrays = _arrays(out)
    edit(arrays)
    np.savez(out / "checkpoint.npz", **arrays)
    fails(capsys, ["train", "--out", str(out), "--resume", "--trials", "2000"], "checkpoint.npz", *words)


def test_settings_added_later_keep_the_runs_saved_before_them(tmp_path, monkeypatch):
    """A setting marked ``added`` may be absent from a run's config.toml (it is then its
    default) and is left out of the fingerprint at its default: the checkpoints saved so
    far keep their fingerprints (the default run's and configs/human-like.toml's)."""
    import dataclasses

    from handreach.config import ActuatorConfig
    from handreach.learning.runs import config_fingerprint, load_config
    assert config_fingerprint(Config()) == "b9dd88b46021ecae"
    assert config_fingerprint(Config.load("configs/human-like.toml")) == "fd805f1cba621901"
    seen = next(f for f in dataclasses.fields(ActuatorConfig) if f.name == "seen")
    monkeypatch.setattr(seen, "metadata", {**seen.metadata, "added": True})
    text = Config().replace("learner", zeta=2.0).to_toml()
    (tmp_path / "config.toml").write_text("".join(line + "\n" for line in text.splitlines()
                                                  if not line.startswith("seen ")))
    assert load_config(tmp_path) == Config().replace("learner", zeta=2.0)
