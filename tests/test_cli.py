"""The command line on a tiny budget: train, evaluate, reproduce."""
import json

import pytest

from handreach.cli import main


def test_train_writes_the_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--trials", "1500", "--seed", "3", "--quiet", "--n-eval", "20"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("trained the paper learner: 1,500 trials (") and "us per learning step) in " in last
    assert "; success " in last and " human-like " in last and "(the movement rule) on 20 pairs -> " in last
    assert {p.name for p in out.iterdir()} == {"config.toml", "checkpoint.npz", "learning.csv", "train.json",
                                               "evaluation.json", "evaluation.reaches.csv"}
    info = json.loads((out / "train.json").read_text())
    assert info["trials"] == 1500 and info["finished"] and info["steps"] > 1500
    assert info["us_per_step"] > 0
    header, *rows = (out / "learning.csv").read_text().splitlines()
    assert header.split(",")[:5] == ["trial_end", "trials", "success", "penalty", "timeout"]
    assert [r.split(",")[0] for r in rows] == ["1500"]  # one partial block of the 10,000-trial log block
    success, penalty, timeout = (float(v) for v in rows[0].split(",")[2:5])
    assert success + penalty + timeout == pytest.approx(1.0)
    assert "seed = 3" in (out / "config.toml").read_text()
    assert "trials = 1500" in (out / "config.toml").read_text()


def test_evaluate_writes_summary_and_rows(tiny_run, tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["evaluate", str(tiny_run), "--n", "20", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    for key in ("n", "success_rate", "penalty_rate", "timeout_rate", "mean_time_s", "path_length_ratio",
                "single_peak_fraction", "peak_speed_mean"):
        assert key in summary
    assert summary["n"] == 20 and summary["dt"] == 0.01
    assert summary["success_rate"] + summary["penalty_rate"] + summary["timeout_rate"] == pytest.approx(1.0)
    rows = (tmp_path / "eval.reaches.csv").read_text().splitlines()
    assert len(rows) == 21 and rows[0].startswith("index,hand_x,hand_y,target_x,target_y,outcome")


def test_evaluate_with_pairs_file(tiny_run, tmp_path):
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("hand_x,hand_y,target_x,target_y\n0.06,0.06,0.24,0.24\n0.24,0.06,0.06,0.24\n")
    out = tmp_path / "e.json"
    assert main(["evaluate", str(tiny_run), "--pairs", str(pairs), "--json", str(out), "--dt", "0.02"]) == 0
    summary = json.loads(out.read_text())
    assert summary["n"] == 2 and summary["dt"] == 0.02
    rows = (tmp_path / "e.reaches.csv").read_text().splitlines()[1:]
    assert [r.split(",")[1:5] for r in rows] == [["0.06", "0.06", "0.24", "0.24"], ["0.24", "0.06", "0.06", "0.24"]]


def test_same_pairs_every_time(tiny_run, tmp_path):
    main(["evaluate", str(tiny_run), "--n", "5", "--json", str(tmp_path / "a.json")])
    main(["evaluate", str(tiny_run), "--n", "5", "--json", str(tmp_path / "b.json")])
    assert (tmp_path / "a.reaches.csv").read_text() == (tmp_path / "b.reaches.csv").read_text()


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """``handreach reproduce`` on a tiny budget into a new folder, then again with a larger one
    (it resumes its run): one run folder for the tests of both (each reproduce evaluates 1,000
    pairs and draws every figure of its report); (folder, [(stdout, evaluation.json, train.json)
    after each])."""
    import contextlib
    import io
    out = tmp_path_factory.mktemp("reproduce") / "rep"
    seen = []
    for trials in ("300", "600"):
        with contextlib.redirect_stdout(io.StringIO()) as text:
            assert main(["reproduce", "--out", str(out), "--trials", trials, "--quiet"]) == 0
        seen.append((text.getvalue(), json.loads((out / "evaluation.json").read_text()),
                     json.loads((out / "train.json").read_text())))
    return out, seen


def test_reproduce_on_a_tiny_budget(reproduced):
    _, [(text, evaluation, info), _] = reproduced          # the first reproduce, into a new folder
    assert "success" in text and "reproduce took" in text
    assert info["trials"] == 300
    assert evaluation["n"] == 1000


def test_reproduce_resumes_its_own_run_and_refuses_another_seed(reproduced, capsys):
    out, [_, (_, _, info)] = reproduced                     # the second: 300 trials on disk, to 600
    assert info["trials"] == 600
    capsys.readouterr()
    assert main(["reproduce", "--out", str(out), "--trials", "900", "--seed", "5", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "training.seed" in err and len(err.strip().splitlines()) == 1
