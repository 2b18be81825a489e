"""handreach experiment --reuse-runs OTHER: the finished runs of another experiment folder that the
plan would make the same are copied in, not trained again, and the result is the plan's own."""
import shutil

import pytest

from handreach.cli import main
from helpers import without_figures

# Two plans sharing one run under different condition names (the control, the defaults), each
# with one run of its own; 200 trials, 4 evaluation pairs: a few seconds each.
PLAN = """
[plan]
seeds = [0]
trials = 200
control = "{control}"

[base]
training.log_block = 100

[conditions.{control}]

[conditions.{other}]
"learner.zeta" = {zeta}

[evaluation]
n = {n}
"""


@pytest.fixture
def no_figures(monkeypatch):
    without_figures(monkeypatch)     # runs.csv is what is compared


def _plan(tmp_path, name, control="control", other="zeta_3", zeta=3.0, n=4):
    path = tmp_path / f"{name}.toml"
    path.write_text(PLAN.format(control=control, other=other, zeta=zeta, n=n))
    return str(path)


@pytest.fixture
def first(tmp_path, no_figures):
    """An experiment folder holding the shared run as condition ``paper`` and one other."""
    out = tmp_path / "A"
    assert main(["experiment", _plan(tmp_path, "a", control="paper", other="zeta_2", zeta=2.0), "--out", str(out)]) == 0
    return out


def test_the_shared_run_is_copied_in_and_the_plan_equals_one_trained_whole(tmp_path, first, capsys):
    plan = _plan(tmp_path, "b")
    capsys.readouterr()
    assert main(["experiment", plan, "--out", str(tmp_path / "reused"), "--reuse-runs", str(first)]) == 0
    err = capsys.readouterr().err
    assert f"reused 1 finished run from {first}" in err
    assert "2 runs in the plan, 1 complete, 1 to do" in err
    reused = tmp_path / "reused" / "runs" / "control" / "seed0"
    assert (reused / "checkpoint.npz").read_bytes() == (first / "runs" / "paper" / "seed0" / "checkpoint.npz").read_bytes()
    assert not list(reused.parent.glob(".reusing-*"))
    assert main(["experiment", plan, "--out", str(tmp_path / "whole")]) == 0
    assert (tmp_path / "reused" / "runs.csv").read_text() == (tmp_path / "whole" / "runs.csv").read_text()


def test_dry_run_names_the_runs_it_would_reuse_and_copies_nothing(tmp_path, first, capsys):
    capsys.readouterr()
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(tmp_path / "B"), "--reuse-runs", str(first),
                 "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"runs/control/seed0  reused from {first / 'runs' / 'paper' / 'seed0'}" in out
    assert "runs/zeta_3/seed0  trials 200" in out
    assert not (tmp_path / "B").exists()


def test_an_unfinished_run_and_a_run_this_folder_has_are_not_reused(tmp_path, first, capsys):
    unfinished = tmp_path / "unfinished"
    shutil.copytree(first, unfinished)
    (unfinished / "runs" / "paper" / "seed0" / "evaluations" / "trials-200.json").unlink()
    capsys.readouterr()
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(tmp_path / "B"), "--reuse-runs", str(unfinished),
                 "--dry-run"]) == 0
    assert "reused" not in capsys.readouterr().out
    # A run folder DIR already has is left as it is; a copy cut short by a kill is made again.
    out = tmp_path / "C"
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(out)]) == 0
    run = out / "runs" / "control" / "seed0"
    stamp = (run / "checkpoint.npz").stat().st_mtime_ns
    capsys.readouterr()
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(out), "--reuse-runs", str(first)]) == 0
    assert "reused" not in capsys.readouterr().err
    assert (run / "checkpoint.npz").stat().st_mtime_ns == stamp
    shutil.rmtree(run)
    cut_short = run.with_name(".reusing-seed0")
    cut_short.mkdir()
    (cut_short / "checkpoint.npz").write_text("half a copy")
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(out), "--reuse-runs", str(first)]) == 0
    assert "reused 1 finished run" in capsys.readouterr().err
    assert not cut_short.exists()
    assert (run / "checkpoint.npz").read_bytes() == (first / "runs" / "paper" / "seed0" / "checkpoint.npz").read_bytes()


def test_a_folder_evaluated_otherwise_or_no_experiment_is_refused_with_one_line(tmp_path, first, capsys):
    other_pairs = _plan(tmp_path, "b8", n=8)
    capsys.readouterr()
    assert main(["experiment", other_pairs, "--out", str(tmp_path / "B"), "--reuse-runs", str(first)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "its evaluation pairs are not this plan's" in err[0] and str(first) in err[0]
    assert not (tmp_path / "B").exists()
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(tmp_path / "B"), "--reuse-runs", str(tmp_path)]) == 2
    assert "not an experiment folder (no plan.toml and plan.json)" in capsys.readouterr().err
    assert main(["experiment", _plan(tmp_path, "b"), "--out", str(first), "--partial", "--reuse-runs", str(first)]) == 2
    assert "give one or the other" in capsys.readouterr().err
