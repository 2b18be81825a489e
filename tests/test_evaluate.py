"""handreach evaluate's outputs: never a run's own file, one-line errors, nothing half-written."""
import errno
import json
import re
import shutil

import numpy as np
import pytest

from handreach.analysis import evaluation
from handreach.cli import main
from helpers import fails

RUN_FILES = ("config.toml", "checkpoint.npz", "learning.csv", "train.json")




@pytest.fixture
def run(tiny_run, tmp_path):
    """A private copy of the tiny run, so that a test may try to damage it."""
    path = tmp_path / "run"
    shutil.copytree(tiny_run, path)
    return path


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.parametrize("name, words", [
    ("learning.json", []),                      # fine: its rows go to learning.reaches.csv, not learning.csv
    ("config.toml", [".json"]),
    ("checkpoint.json", []),                    # fine: nothing there has that name
    ("train.json", ["train.json", "run's own file"]),
])
def test_outputs_never_replace_a_run_file(run, capsys, name, words):
    before = _snapshot(run)
    argv = ["evaluate", str(run), "--n", "3", "--json", str(run / name)]
    if not words:
        assert main(argv) == 0
        after = _snapshot(run)
        stem = name.removesuffix(".json")
        assert set(after) == set(before) | {f"{stem}.json", f"{stem}.reaches.csv"}
        assert all(after[k] == v for k, v in before.items())
        return
    fails(capsys, argv, *words)
    assert _snapshot(run) == before


def test_a_file_evaluate_did_not_write_is_not_replaced(run, tmp_path, capsys):
    notes = tmp_path / "notes.reaches.csv"
    notes.write_text("my,own\n1,2\n")
    mine = tmp_path / "notes.json"
    fails(capsys, ["evaluate", str(run), "--n", "3", "--json", str(mine)], "notes.reaches.csv", "did not write")
    assert notes.read_text() == "my,own\n1,2\n" and not mine.exists()
    mine.write_text('{"mine": 1}')
    notes.unlink()
    fails(capsys, ["evaluate", str(run), "--n", "3", "--json", str(mine)], "notes.json", "did not write")
    assert mine.read_text() == '{"mine": 1}' and not notes.exists()


def test_evaluate_replaces_its_own_outputs(run):
    assert main(["evaluate", str(run), "--n", "3"]) == 0
    assert main(["evaluate", str(run), "--n", "4"]) == 0
    assert json.loads((run / "evaluation.json").read_text())["n"] == 4
    assert len((run / "evaluation.reaches.csv").read_text().splitlines()) == 5


def test_a_folder_is_refused(run, tmp_path, capsys):
    folder = tmp_path / "out"
    folder.mkdir()
    fails(capsys, ["evaluate", str(run), "--n", "3", "--json", str(folder)], str(folder), "folder")
    assert list(folder.iterdir()) == [] and not (tmp_path / "out.reaches.csv").exists()
    (tmp_path / "x.reaches.csv").mkdir()   # the CSV path is a folder
    fails(capsys, ["evaluate", str(run), "--n", "3", "--json", str(tmp_path / "x.json")], "x.reaches.csv",
          "folder")
    assert not (tmp_path / "x.json").exists()


def test_a_top_level_folder_is_refused(run, capsys):
    fails(capsys, ["evaluate", str(run), "--n", "3", "--json", "/tmp"], "/tmp", "folder")


@pytest.mark.parametrize("name", ["e.txt", "e", "e.JSON.bak"])
def test_the_summary_path_must_end_in_json(run, tmp_path, capsys, name):
    fails(capsys, ["evaluate", str(run), "--n", "3", "--json", str(tmp_path / name)], ".json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("failing_call, code", [(0, errno.EROFS), (1, errno.ENOSPC)])
def test_a_failed_write_is_one_line_and_leaves_nothing(run, tmp_path, capsys, monkeypatch, failing_call, code):
    calls = []
    real_write = evaluation.atomic_write_text

    def write(path, text):
        calls.append(path)
        if len(calls) - 1 == failing_call:
            raise OSError(code, __import__("os").strerror(code), str(path))
        real_write(path, text)

    from handreach.learning import evaluation_files
    monkeypatch.setattr(evaluation_files, "atomic_write_text", write)
    out = tmp_path / "e.json"
    failed = ("e.reaches.csv", "e.json")[failing_call]
    fails(capsys, ["evaluate", str(run), "--n", "3", "--quiet", "--json", str(out)], failed, __import__("os").strerror(code))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_full_disk_during_the_summary_leaves_neither_file(run, tmp_path, capsys, monkeypatch):
    # Through the real atomic writes: the second fsync (the JSON's) finds the disk full.
    import os
    real_fsync, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    fails(capsys, ["evaluate", str(run), "--n", "3", "--quiet", "--json", str(tmp_path / "e.json")], "e.json",
           os.strerror(errno.ENOSPC))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]   # no CSV, no .tmp


def _compiled_equals_python(policy, pairs, dt):
    """evaluate_learned's rows and summary equal evaluate_policy(policy.reach)'s; returns the rows."""
    fast_summary, fast = evaluation.evaluate_learned(policy, pairs, dt)
    slow_summary, slow = evaluation.evaluate_policy(policy.reach, pairs, dt)
    assert [r["outcome"] for r in fast] == [r["outcome"] for r in slow]
    for a, b in zip(fast, slow):
        assert list(a) == list(b) == list(evaluation.ROW_KEYS)
        for key in a:
            if isinstance(b[key], float):
                assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-12, nan_ok=True), key
            else:
                assert a[key] == b[key], key
    assert json.dumps(fast_summary) == json.dumps(slow_summary)
    return fast


def test_the_compiled_evaluation_equals_the_python_one(tiny_run):
    # evaluate_learned (rollout, kinematics and metrics in one compiled loop) against Policy.reach
    # and metrics.movement_metrics one reach at a time, for reached, penalised and timed-out reaches.
    from handreach.model.pairs import fig3_pairs
    from handreach.learning.policy import Policy
    policy = Policy.load(tiny_run)
    pairs = np.vstack([fig3_pairs(), evaluation.random_pairs(policy.config, 8, 3)])
    for dt in (0.01, 0.02):
        _compiled_equals_python(policy, pairs, dt)


def test_progress_lines_off_a_terminal_and_none_when_quiet(run, capsys):
    assert main(["evaluate", str(run), "--n", "3"]) == 0
    # (a load or a draw that outlasts the notice's delay on a busy machine adds its own lines)
    lines = [line for line in capsys.readouterr().err.splitlines() if "reaches" in line]
    assert len(lines) == 1 and re.fullmatch(r"evaluate: 3/3 reaches \(100%\), [\d.]+ s", lines[0]), lines
    assert main(["evaluate", str(run), "--n", "3", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_summary_has_mean_median_p90_of_every_metric(run):
    summary = json.loads(main(["evaluate", str(run), "--n", "6", "--quiet"]) == 0 and
                         (run / "evaluation.json").read_text())
    for key in ("path_length_ratio", "single_peak_fraction", "straight_fraction", "bell_shaped_fraction",
                "success_rate", "penalty_rate", "timeout_rate", "mean_time_s"):
        assert key in summary
    from handreach.analysis.metrics import METRIC_NAMES
    for name in METRIC_NAMES:
        assert set(summary[name]) == {"mean", "median", "p90"}, name
    header = (run / "evaluation.reaches.csv").read_text().splitlines()[0].split(",")
    assert header == list(evaluation.ROW_KEYS)


def test_noisy_evaluation_is_seeded_by_the_pair(tiny_run):
    """[noise] in_evaluation: the compiled evaluation and Policy.reach draw the same noise for a pair
    (whatever its place in the list), a second evaluation repeats it exactly, and it moves the reach."""
    from handreach.model.pairs import fig3_pairs
    from handreach.learning.policy import Policy
    quiet = Policy.load(tiny_run)
    noisy_config = quiet.config.replace("noise", signal_dependent=0.3, constant=0.05, in_evaluation=True)
    noisy = Policy(noisy_config, quiet.w_in, quiet.w_out)
    pairs = fig3_pairs()
    rows = _compiled_equals_python(noisy, pairs, 0.01)
    again = evaluation.evaluate_learned(noisy, pairs[::-1], 0.01)[1][::-1]
    assert [r["time_s"] for r in again] == [r["time_s"] for r in rows]
    a, b = quiet.reach(pairs[0][:2], pairs[0][2:]), noisy.reach(pairs[0][:2], pairs[0][2:])
    assert not np.array_equal(a.states[:5], b.states[:5])
    # Learning-only noise (the default) leaves evaluation as without noise.
    learning_only = Policy(noisy_config.replace("noise", in_evaluation=False), quiet.w_in, quiet.w_out)
    assert np.array_equal(learning_only.reach(pairs[0][:2], pairs[0][2:]).states, a.states)


def test_a_noisy_and_a_quiet_reach_share_one_compilation(tiny_run):
    """Motor noise in evaluation is a run-time choice of the compiled reach, not a type: a noisy
    evaluation or reach after a quiet one compiles nothing new (each specialisation of the
    evaluation's kernel is a compile of tens of seconds)."""
    from handreach.core import metrics as metrics_kernels, rollout
    from handreach.learning.policy import Policy
    from handreach.model.pairs import fig3_pairs
    quiet = Policy.load(tiny_run)
    noisy = Policy(quiet.config.replace("noise", signal_dependent=0.3, in_evaluation=True), quiet.w_in, quiet.w_out)
    pair = fig3_pairs()[:1]
    evaluation.evaluate_learned(quiet, pair, 0.01)
    quiet.reach(pair[0, :2], pair[0, 2:], dt=0.01)
    compiled = set(metrics_kernels.reach_pairs.signatures), set(rollout.rollout.signatures)
    evaluation.evaluate_learned(noisy, pair, 0.01)
    noisy.reach(pair[0, :2], pair[0, 2:], dt=0.01)
    assert (set(metrics_kernels.reach_pairs.signatures), set(rollout.rollout.signatures)) == compiled


def test_the_compiled_evaluation_trims_the_dwell_like_policy_reach(tiny_run):
    """Under a [stopping] dwell both paths measure the movement up to the dwell's first sample."""
    from handreach.model.pairs import fig3_pairs
    from handreach.learning.policy import Policy
    base = Policy.load(tiny_run)
    held = Policy(base.config.replace("stopping", dwell=0.05, speed=0.5), base.w_in, base.w_out)
    rows = _compiled_equals_python(held, fig3_pairs(), 0.01)
    assert any(r["outcome"] == "reached" for r in rows)


def test_the_per_reach_file_never_takes_the_name_of_a_pairs_file_beside_the_summary(run, tmp_path, capsys):
    # X.csv given as the pairs and X.json as the summary: the rows go to X.reaches.csv, the pairs stay.
    pairs = tmp_path / "x.csv"
    pairs.write_text("hand_x,hand_y,target_x,target_y\n0.06,0.06,0.24,0.24\n0.24,0.06,0.06,0.24\n")
    before = pairs.read_text()
    assert main(["evaluate", str(run), "--pairs", str(pairs), "--json", str(tmp_path / "x.json")]) == 0
    out = capsys.readouterr().out
    assert pairs.read_text() == before
    assert len((tmp_path / "x.reaches.csv").read_text().splitlines()) == 3
    assert f"-> {tmp_path / 'x.json'} (summary), {tmp_path / 'x.reaches.csv'} (one row per reach)" in out
    # A per-reach file is a valid pairs file, but not one this evaluation writes over.
    fails(capsys, ["evaluate", str(run), "--pairs", str(tmp_path / "x.reaches.csv"), "--json",
                   str(tmp_path / "x.json")], "--pairs", "x.reaches.csv", "would replace")
    assert len((tmp_path / "x.reaches.csv").read_text().splitlines()) == 3


def test_the_help_names_the_per_reach_file(capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    assert "OUT.reaches.csv" in " ".join(capsys.readouterr().out.split())


def test_a_first_evaluate_says_it_compiles_and_then_how_far(run, capsys, monkeypatch):
    # A cold compile (and a long draw) stand in as waits that outlast the notice's delay (0 here):
    # each waits until its notice is out.
    import time

    import handreach.runtime.progress
    real_init = handreach.runtime.progress.Waiting.__init__
    notices = []

    def no_delay(self, label, hint="", **kw):
        real_init(self, label, hint, **{**kw, "after_s": 0.0})
        notices.append(self)

    def until_shown():
        deadline = time.monotonic() + 60
        while not notices[-1].shown:
            assert time.monotonic() < deadline, "the notice never came"
            time.sleep(0.01)

    def slow(real, first_only):
        def call(*args):
            if not first_only or args[0].shape[0] == 0:   # the kernel's warm-up reaches no pair
                until_shown()
            return real(*args)
        return call

    monkeypatch.setattr(handreach.runtime.progress.Waiting, "__init__", no_delay)
    import handreach.reachers
    monkeypatch.setattr(handreach.reachers, "load_any", slow(handreach.reachers.load_any, False))
    monkeypatch.setattr(handreach.reachers, "random_pairs", slow(evaluation.random_pairs, False))
    monkeypatch.setattr(evaluation.metrics_kernels, "reach_pairs",
                        slow(evaluation.metrics_kernels.reach_pairs, True))
    assert main(["evaluate", str(run), "--n", "1200"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "evaluate: loading the run and checking its config (compiled once; numba caches it) ..."
    assert re.fullmatch(r"evaluate: loading the run and checking its config: done in [\d.]+ s", lines[1])
    assert lines[2] == "evaluate: drawing 1,200 random pairs ..."
    assert re.fullmatch(r"evaluate: drawing 1,200 random pairs: done in [\d.]+ s", lines[3])
    assert lines[4] == "evaluate: compiling the reach and its metrics (once; numba caches it) ..."
    assert re.fullmatch(r"evaluate: compiling the reach and its metrics: done in [\d.]+ s", lines[5])
    # then one line per tenth reached: the chunks of 500 end at 500, 1000 and 1200 pairs
    counts = [re.match(r"evaluate: ([\d,]+)/1,200 reaches \((\d+)%\)", line).groups() for line in lines[6:]]
    assert counts == [("500", "41"), ("1,000", "83"), ("1,200", "100")]
