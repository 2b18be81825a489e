"""Every learner through one ``handreach train``: the config names it (``training.learner``),
the folder contract is the same (progress, a last line with success and the human-like share,
checkpoints, a resume that is bit for bit an uninterrupted run, one true line on a signal)."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from handreach import learners
from handreach.cli import main
from handreach.config import Config
from handreach.errors import HandreachError
from helpers import sigint_once_under_way

torch = pytest.importorskip("torch")

from handreach.gradient import controller  # noqa: E402
from handreach.rl import learner_folder  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(steps=6, batch=4, hidden="8,8", horizon=0.1, hold=0.05, curve_rows=3, curve_pairs=2)
TINY_SET = [f"gradient.{k}={v!r}" if isinstance(v, str) else f"gradient.{k}={v}" for k, v in TINY.items()]


def tiny_config(**gradient):
    return Config().replace(gradient={**TINY, **gradient}, training={"learner": "gradient", "seed": 3})


def same_weights(a: Path, b: Path) -> bool:
    with np.load(a / "policy.npz") as x, np.load(b / "policy.npz") as y:
        return x.files == y.files and all(np.array_equal(x[k], y[k]) for k in x.files)


def curve_without_times(folder: Path) -> list:
    """learning.csv less its wall-time column (train_seconds), which no two runs share."""
    lines = (folder / "learning.csv").read_text().splitlines()
    drop = lines[0].split(",").index("train_seconds")
    return [[v for i, v in enumerate(line.split(",")) if i != drop] for line in lines]


def test_the_gradient_learner_trains_evaluates_and_says_both_from_handreach_train(tmp_path, capsys):
    out = tmp_path / "g"
    code = main(["train", "--out", str(out), "--set", "training.learner=gradient", *sum(
        (["--set", t] for t in TINY_SET), []), "--seed", "3", "--n-eval", "4"])
    assert code == 0
    captured = capsys.readouterr()
    last = captured.out.strip().splitlines()[-1]
    assert last.startswith("trained the gradient learner: 6 gradient steps")
    assert "success" in last and "human-like" in last and "(the movement rule) on 4 pairs" in last
    # progress from the first second: what it does before torch is imported, then the counted steps
    err = captured.err.splitlines()
    assert err[0] == "train: gradient learner; importing torch"
    assert any(line.startswith("train: 6/6 gradient steps (100%)") for line in err)
    record = json.loads((out / "baseline.json").read_text())
    assert record["algo"] == record["learner"] == "gradient" and record["gradient_steps"] == 6
    saved = Config.load(out / "config.toml")
    assert saved.training.learner == "gradient" and saved.gradient.hidden == "8,8"
    assert (out / learner_folder.STATE_FILE).is_file() and not (out / ".lock").exists()
    assert main(["evaluate", str(out), "--n", "3", "--quiet"]) == 0
    # resumed when finished: the same folder, untouched
    before = (out / "policy.npz").read_bytes()
    assert main(["train", "--out", str(out), "--resume", "--n-eval", "0"]) == 0
    assert "already has 6 gradient steps" in capsys.readouterr().out
    assert (out / "policy.npz").read_bytes() == before


def test_a_gradient_run_stopped_by_its_plateau_rule_says_so_in_its_last_line(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["train", "--out", str(out), "--set", "training.learner=gradient", *sum(
        (["--set", t] for t in TINY_SET), []), "--set", "gradient.plateau_steps=2", "--set",
        "gradient.plateau_tol=1", "--n-eval", "0"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines()[-1].startswith(
        "trained the gradient learner: 4 gradient steps (stopped by the plateau rule) in ")
    assert "train: stopped at gradient step 4 of 6 by the plateau rule" in captured.err


def test_a_gradient_run_stopped_by_a_signal_resumes_to_the_bits_of_one_never_stopped(tmp_path, monkeypatch):
    stopped_then_resumed(tmp_path, monkeypatch, {})


def test_a_gru_run_with_a_clock_and_the_plateau_rule_resumes_to_the_bits_of_one_never_stopped(tmp_path,
                                                                                              monkeypatch):
    """The GRU's weights and Adam's moments, and the losses of the steps before the signal, which
    the plateau rule (blocks of 2, any fall a plateau: it ends both runs at step 4) reads after it."""
    whole = stopped_then_resumed(tmp_path, monkeypatch, dict(policy="gru", gru_size=8, clock="elapsed+left",
                                                              plateau_steps=2, plateau_tol=1.0))
    record = json.loads((whole / "baseline.json").read_text())
    assert (record["stopped_at"], record["reason"]) == (4, "plateau")
    with np.load(whole / "policy.npz") as saved:
        assert "gru/weight_hh" in saved.files and "clock/mode" in saved.files


def stopped_then_resumed(tmp_path, monkeypatch, gradient: dict) -> Path:
    """Train once whole, once stopped by a SIGINT in the second step and resumed; the two folders
    must hold the same bits. Returns the whole run's folder."""
    def tiny_config():
        return globals()["tiny_config"](**gradient)

    whole = tmp_path / "whole"
    controller.train_folder(whole, tiny_config(), n_eval=0, progress=False)
    calls = []
    real = controller.batch_outcomes

    def outcomes_then_signal(*args):
        calls.append(1)
        if len(calls) == 2:   # a Ctrl-C during the second gradient step
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args)

    monkeypatch.setattr(controller, "batch_outcomes", outcomes_then_signal)
    split = tmp_path / "split"
    with pytest.raises(learner_folder.LearnerInterrupted) as stop:
        controller.train_folder(split, tiny_config(), n_eval=0, progress=False)
    assert stop.value.trials == 2 and stop.value.unit == "gradient step"
    assert "at gradient step 2" in learner_folder.interrupted_line(stop.value)
    assert not (split / "baseline.json").exists() and (split / learner_folder.STATE_FILE).is_file()
    monkeypatch.setattr(controller, "batch_outcomes", real)
    with pytest.raises(HandreachError, match="already holds a run; continue it with"):
        controller.train_folder(split, tiny_config(), n_eval=0, progress=False)
    controller.train_folder(split, None, resume=True, n_eval=0, progress=False)
    assert same_weights(whole, split)
    assert curve_without_times(whole) == curve_without_times(split)
    with np.load(whole / learner_folder.STATE_FILE) as a, np.load(split / learner_folder.STATE_FILE) as b:
        for key in a.files:   # Adam's moments, its step, the pair stream, the counters (not the times)
            if key not in ("totals", "rows"):
                assert np.array_equal(a[key], b[key]), key
        assert np.array_equal(np.delete(a["rows"], 8, axis=1), np.delete(b["rows"], 8, axis=1))
    return whole


def test_a_folder_killed_before_its_config_was_whole_is_taken_as_empty(tmp_path):
    out = tmp_path / "g"
    out.mkdir()
    (out / ".lock").write_text("handreach train (pid 1)")
    (out / ".config.toml.abc.tmp").write_text("[arm")
    with pytest.raises(HandreachError, match="holds no run to resume"):
        controller.train_folder(out, None, resume=True, n_eval=0, progress=False)
    controller.train_folder(out, tiny_config(steps=1), n_eval=0, progress=False)
    assert (out / "baseline.json").is_file() and not list(out.glob("*.tmp"))


def test_a_corrupt_or_foreign_training_state_is_a_one_line_error(tmp_path):
    out = tmp_path / "g"
    controller.train_folder(out, tiny_config(steps=1), n_eval=0, progress=False)
    (out / "baseline.json").unlink()
    (out / learner_folder.STATE_FILE).write_bytes(b"not a zip")
    with pytest.raises(HandreachError, match="training-state.npz: not a readable training state") as info:
        controller.train_folder(out, None, resume=True, n_eval=0, progress=False)
    assert "\n" not in str(info.value)
    np.savez(out / learner_folder.STATE_FILE, format=np.array(1))
    with pytest.raises(HandreachError, match="no 'config' array"):
        controller.train_folder(out, None, resume=True, n_eval=0, progress=False)


@pytest.mark.parametrize("argv, message", [
    (["--set", "training.learner=gradient", "--trials", "5"], "--trials is the paper's learner's budget; the "
                                                             "gradient learner's is --steps"),
    (["--steps", "5"], "--steps is the budget of the ppo, sac and gradient learners"),
    (["--n-eval", "-1"], "--n-eval -1: allowed: a whole number from 0"),
    (["--set", "training.learner=gradient", "--set", "gradient.hidden=²"], "gradient.hidden ² is not allowed"),
    (["--set", "training.learner=gradient", "--set", "gradient.dt=1e-6"], "gradient.dt 1e-06 is out of range"),
    (["--set", "training.learner=tabular"], "training.learner tabular is not allowed; allowed: paper, ppo, sac, "
                                            "gradient"),
])
def test_bad_train_requests_are_refused_before_anything_is_written(tmp_path, capsys, argv, message):
    out = tmp_path / "r"
    assert main(["train", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_the_api_trains_any_learner_and_loads_its_folder(tmp_path):
    import handreach
    run = handreach.train(tmp_path / "g", tiny_config(steps=2))
    assert run.config.training.learner == "gradient" and run.summary["gradient_steps"] == 2
    assert len(run.learning.to_pandas()) >= 1
    assert run.policy().reach((0.05, 0.2), (0.2, 0.1)).outcome in ("reached", "penalty", "timeout")
    with pytest.raises(HandreachError, match="trials = 5: not the gradient learner's budget; give steps = N"):
        handreach.train(tmp_path / "h", tiny_config(), trials=5)


def test_sigint_from_the_command_line_gives_one_line_and_a_folder_that_resumes(tmp_path):
    out = tmp_path / "g"
    sets = sum((["--set", t] for t in TINY_SET if not t.startswith(("gradient.steps", "gradient.curve_rows"))), [])
    cmd = [sys.executable, "-m", "handreach", "train", "--out", str(out), "--set", "training.learner=gradient",
           *sets, "--steps", "400", "--set", "gradient.curve_rows=1", "--n-eval", "0"]
    # the first tenth of the steps is done: the loop is under way
    code, rest, lines = sigint_once_under_way(cmd, "train: 40/400 gradient steps")
    assert code == 130
    assert len(lines) == 1 and "its state is saved, continue with 'handreach train --out" in lines[0]
    assert "Traceback" not in rest
    assert (out / "config.toml").is_file() and (out / learner_folder.STATE_FILE).is_file()
    with np.load(out / learner_folder.STATE_FILE) as state:
        assert 40 <= state["counters"][0] < 400


def _gradient_cmd(out, steps):
    sets = sum((["--set", t] for t in TINY_SET if not t.startswith(("gradient.steps", "gradient.curve_rows"))), [])
    return [sys.executable, "-m", "handreach", "train", "--out", str(out), "--set", "training.learner=gradient",
            *sets, "--seed", "3", "--steps", str(steps), "--set", "gradient.curve_rows=1",
            "--set", "gradient.checkpoint_seconds=0.1", "--n-eval", "0"]


def test_kill_9_in_the_middle_leaves_a_gradient_folder_that_resumes_to_the_same_weights(tmp_path):
    whole = tmp_path / "whole"
    controller.train_folder(whole, tiny_config(steps=60, curve_rows=1, checkpoint_seconds=0.1), n_eval=0,
                            progress=False)
    out = tmp_path / "killed"
    proc = subprocess.Popen(_gradient_cmd(out, 60), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    for line in proc.stderr:
        if line.startswith("train: 12/60 gradient steps"):
            break
    proc.kill()
    proc.wait(timeout=60)
    assert not (out / "baseline.json").exists()
    result = subprocess.run(_gradient_cmd(out, 60)[:-2] + ["--n-eval", "0", "--resume"], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert same_weights(whole, out)
    assert curve_without_times(whole) == curve_without_times(out)


@pytest.mark.slow
@pytest.mark.parametrize("moment", range(8))
def test_a_signal_or_kill_at_a_random_moment_of_a_gradient_run_leaves_a_folder_that_finishes_the_same(
        tmp_path, moment):
    """The red team's method on the gradient learner: SIGINT, SIGTERM or SIGKILL at a random
    moment from the start (the import of torch, the first compile, the steps, the final writes);
    then ``--resume`` (or a plain rerun where nothing was saved) ends in the uninterrupted weights."""
    import random
    import time
    rng = random.Random(moment)
    whole = tmp_path / "whole"
    controller.train_folder(whole, tiny_config(steps=30, curve_rows=1, checkpoint_seconds=0.1), n_eval=0,
                            progress=False)
    out = tmp_path / "hit"
    sig = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
    proc = subprocess.Popen(_gradient_cmd(out, 30), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    time.sleep(rng.uniform(0.0, 12.0))
    proc.send_signal(sig)
    err = proc.communicate(timeout=120)[1]
    assert "Traceback" not in err
    if proc.returncode in (130, 143):
        assert len([line for line in err.splitlines() if "interrupted" in line]) == 1
    again = _gradient_cmd(out, 30) + (["--resume"] if (out / "config.toml").exists() else [])
    result = subprocess.run(again, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert same_weights(whole, out)


@pytest.mark.slow
def test_a_compiled_gradient_run_killed_and_resumed_ends_in_the_uninterrupted_bits(tmp_path):
    """gradient.compile = true: kill -9 after a checkpoint, then --resume in a fresh process (which
    compiles the step again or loads it from inductor's cache) ends in the weights and learning
    curve of the compiled run never stopped."""
    whole = tmp_path / "whole"
    controller.train_folder(whole, tiny_config(steps=60, curve_rows=1, checkpoint_seconds=0.1, compile=True),
                            n_eval=0, progress=False)
    out = tmp_path / "killed"
    cmd = _gradient_cmd(out, 60)[:-2] + ["--set", "gradient.compile=true", "--n-eval", "0"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    for line in proc.stderr:
        if line.startswith("train: 12/60 gradient steps"):
            break
    proc.kill()
    proc.wait(timeout=60)
    assert not (out / "baseline.json").exists()
    result = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert same_weights(whole, out)
    assert curve_without_times(whole) == curve_without_times(out)
