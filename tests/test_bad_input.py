"""Bad input: a one-line error naming the culprit, a non-zero exit, nothing half-written."""
import shutil

import numpy as np
import pytest

from helpers import fails




def test_unknown_config_key(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[learner]\nspeed = 1\n")
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(cfg)], "learner.speed", "allowed")
    assert not (tmp_path / "r").exists()


def test_out_of_range_config_value(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[task]\ndt = 5.0\n")
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(cfg)], "task.dt", "0.001..0.1")
    assert not (tmp_path / "r").exists()


def test_resume_on_an_empty_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    fails(capsys, ["train", "--out", str(tmp_path / "empty"), "--resume"], "holds no run")
    assert list((tmp_path / "empty").iterdir()) == []


def test_resume_on_a_missing_folder(tmp_path, capsys):
    fails(capsys, ["train", "--out", str(tmp_path / "nope"), "--resume"], "does not exist")


def test_train_into_a_folder_with_a_different_run(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    fails(capsys, ["train", "--out", str(run), "--seed", "99", "--trials", "10"], "different run", "training.seed")
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_train_into_a_folder_with_the_same_run_needs_resume(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    fails(capsys, ["train", "--out", str(run), "--config", str(tiny_run / "config.toml")], "--resume")


def test_train_into_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    fails(capsys, ["train", "--out", str(tmp_path / "full")], "not empty")


def test_missing_checkpoint(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (run / "checkpoint.npz").unlink()
    fails(capsys, ["evaluate", str(run)], "checkpoint.npz", "no checkpoint")
    fails(capsys, ["train", "--out", str(run), "--resume"], "checkpoint.npz")
    assert not (run / "evaluation.json").exists()


@pytest.mark.parametrize("damage", ["truncate", "garbage", "wrong_shape", "nan", "pickle"])
def test_corrupt_checkpoint(tiny_run, tmp_path, capsys, damage):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    path = run / "checkpoint.npz"
    good = dict(np.load(path))
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[:200])
    elif damage == "garbage":
        path.write_bytes(b"not a zip file at all")
    elif damage == "wrong_shape":
        good["w_out"] = np.zeros((5, 3))
        np.savez(path, **good)
    elif damage == "nan":
        good["w_in"][0, 0] = np.nan
        np.savez(path, **good)
    else:  # an object array needs pickle to load: must be refused, never unpickled
        good["w_in"] = np.array([object()], dtype=object)
        np.savez(path, **good)
    before = path.read_bytes()
    fails(capsys, ["evaluate", str(run)], "checkpoint.npz", "corrupt")
    fails(capsys, ["train", "--out", str(run), "--resume", "--trials", "4000"], "corrupt")
    assert path.read_bytes() == before
    assert not (run / "evaluation.json").exists()


def test_evaluate_a_folder_that_is_not_a_run(tmp_path, capsys):
    fails(capsys, ["evaluate", str(tmp_path / "nothing")], "no such run folder")


@pytest.mark.parametrize("text, words", [
    ("hand_x,hand_y,target_x\n0.1,0.1,0.2\n", ["missing column", "target_y"]),
    ("hand_x,hand_y,target_x,target_y\n0.1,abc,0.2,0.2\n", ["line 2", "hand_y", "not a number"]),
    ("hand_x,hand_y,target_x,target_y\n0.1,0.1,0.2,0.2\n0.1,0.1,0.2,\n", ["line 3", "target_y"]),
    ("hand_x,hand_y,target_x,target_y\n0.6,0.6,0.2,0.2\n", ["line 2", "out of reach"]),
    ("hand_x,hand_y,target_x,target_y\n0.1,0.1,0.5,0.2\n", ["line 2", "outside the visual field"]),
    ("hand_x,hand_y,target_x,target_y\n0.1,nan,0.2,0.2\n", ["line 2", "finite"]),
    ("hand_x,hand_y,target_x,target_y\n", ["no pairs"]),
])
def test_malformed_pairs_file(tiny_run, tmp_path, capsys, text, words):
    pairs = tmp_path / "pairs.csv"
    pairs.write_text(text)
    out = tmp_path / "e.json"
    fails(capsys, ["evaluate", str(tiny_run), "--pairs", str(pairs), "--json", str(out)], str(pairs), *words)
    assert not out.exists() and not (tmp_path / "e.reaches.csv").exists()


def test_missing_pairs_file(tiny_run, tmp_path, capsys):
    fails(capsys, ["evaluate", str(tiny_run), "--pairs", str(tmp_path / "none.csv")], "none.csv", "cannot read")


@pytest.mark.parametrize("slot, value, words", [("n_max", 0.0, ["N_max", ">= 1"]),
                                               ("radius", 0.0, ["start radius", "touch_size"])])
def test_a_hand_edited_checkpoint_that_would_hang_is_refused(tiny_run, tmp_path, capsys, slot, value, words):
    """A start radius of 0 made the start sampler spin forever; N_max 0 divides by zero."""
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    path = run / "checkpoint.npz"
    arrays = dict(np.load(path))
    arrays[f"learner.{slot}"] = np.array(value)
    np.savez(path, **arrays)
    fails(capsys, ["train", "--out", str(run), "--resume", "--trials", "4000"], "corrupt checkpoint", *words)


def test_an_evaluation_too_large_for_memory_says_what_it_would_need(tiny_run, tmp_path, capsys):
    out = tmp_path / "e.json"
    err = fails(capsys, ["evaluate", str(tiny_run), "--n", "1000000000", "--json", str(out)],
                "--n", "1..1000000", "1,000,000,000 pairs would need about 2,861 GiB", "limit is 1,000,000 pairs")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == []
    # Within what the old range allowed (10**7) and still far above what fits.
    fails(capsys, ["evaluate", str(tiny_run), "--n", "5000000", "--json", str(out)], "--n", "14 GiB")


@pytest.mark.parametrize("value", ["1e12", "5000000"])
def test_evaluation_n_of_a_config_file_is_refused_above_its_limit(tmp_path, capsys, value):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[evaluation]\nn = {value}\n")
    fails(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(cfg)],
          str(cfg), "evaluation.n", "allowed: 1..1000000", "GiB of memory")
    assert not (tmp_path / "r").exists()


def test_random_pairs_beyond_the_limit_are_refused_before_any_memory_is_taken():
    # The experiment plan draws its random pairs here, with its own [evaluation] n.
    from handreach.config import Config
    from handreach.errors import HandreachError
    from handreach.analysis.evaluation import random_pairs
    with pytest.raises(HandreachError, match=r"^evaluation pairs: 1,000,000,000,000 pairs would need about"):
        random_pairs(Config(), 10**12, 0)


def test_an_endless_pairs_file_is_read_only_up_to_its_limit(tiny_run, tmp_path, capsys, monkeypatch):
    from handreach.analysis import evaluation
    monkeypatch.setattr(evaluation, "MAX_PAIRS_FILE_BYTES", 4096)
    out = tmp_path / "e.json"
    fails(capsys, ["evaluate", str(tiny_run), "--pairs", "/dev/zero", "--json", str(out)],
          "/dev/zero", "larger than 0.00390625 MiB", "the most a pairs file may hold")
    big = tmp_path / "big.csv"
    big.write_text("hand_x,hand_y,target_x,target_y\n" + "0.06,0.06,0.24,0.24\n" * 300)   # 6 kB
    fails(capsys, ["evaluate", str(tiny_run), "--pairs", str(big), "--json", str(out)], "big.csv", "larger than")
    assert not out.exists()


def test_a_pairs_file_with_more_rows_than_one_evaluation_takes(tiny_run, tmp_path, capsys, monkeypatch):
    from handreach import config
    from handreach.analysis import evaluation
    monkeypatch.setattr(config, "MAX_PAIRS", 2)
    monkeypatch.setattr(evaluation, "MAX_PAIRS", 2)
    pairs = tmp_path / "p.csv"
    pairs.write_text("hand_x,hand_y,target_x,target_y\n" + "0.06,0.06,0.24,0.24\n\n" * 3)
    fails(capsys, ["evaluate", str(tiny_run), "--pairs", str(pairs), "--json", str(tmp_path / "e.json")],
          "p.csv: line 6: more than 2 pairs", "the limit is 2 pairs")
    pairs.write_text("hand_x,hand_y,target_x,target_y\n" + "0.06,0.06,0.24,0.24\n" * 2)
    assert evaluation.read_pairs(pairs, config.Config()).shape == (2, 4)
