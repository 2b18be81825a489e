"""handreach compare-runs: folders grouped per condition with the seed as the unit, the
experiments' statistics over them, and the refusals (no evaluation, other pairs, a seed twice)."""
import json
import re

import numpy as np
import pytest

from handreach.cli import main
from handreach.commands.compare_runs import compare_runs, compare_runs_text
from handreach.config import Config
from handreach.reachers import evaluate_run
from handreach.experiment import stats
from handreach.learning.training import train
from test_figures import make_baseline_folder

N = 12   # evaluation pairs per folder


@pytest.fixture(scope="module")
def folders(tiny_run, tmp_path_factory):
    """Three seeds of the paper's learner and three of a (random-weight) PPO baseline, each evaluated."""
    root = tmp_path_factory.mktemp("compare-runs")
    paper, ppo = [], []
    for seed in range(3):
        run = root / f"paper{seed}"
        train(run, Config().replace("training", trials=2000, seed=seed, log_block=1000, checkpoint_every=1000),
              progress=False)
        baseline = make_baseline_folder(tiny_run, root / f"ppo{seed}", seed=seed)
        (baseline / "baseline.json").write_text(json.dumps({"algo": "ppo", "steps": 3000, "seed": seed,
                                                            "settings": {"n_envs": 8}}))
        for folder in (run, baseline):
            evaluate_run(folder, n=N)
        paper.append(run)
        ppo.append(baseline)
    return paper, ppo


def _success(folder):
    return json.loads((folder / "evaluation.json").read_text())["success_rate"]


def test_folders_that_differ_in_the_seed_form_one_condition(folders):
    paper, ppo = folders
    results, members, shared = compare_runs([str(f) for f in paper + ppo])
    exp = results.experiment
    assert list(exp.conditions) == ["paper", "ppo"] and exp.control == "paper"
    assert [seed for _, seed in members["paper"]] == [0, 1, 2] == [seed for _, seed in members["ppo"]]
    assert shared == {"n": N, "dt": 0.01, "pairs": "random (seed 12345)"}
    cells = {(s.condition, s.metric): s for s in results.summaries}
    for name, group in (("paper", paper), ("ppo", ppo)):
        values = [_success(f) for f in group]
        assert cells[(name, "success_rate")].n == 3
        assert cells[(name, "success_rate")].mean == pytest.approx(np.mean(values), abs=1e-15)
    assert {"human_like_fraction", "bell_shaped_fraction", "time_to_peak_ratio_median", "sparc_median"} \
        <= set(exp.metrics)
    (success,) = [c for c in results.comparisons if c.metric == "success_rate"]
    assert (success.condition, success.control, success.n, success.n_control) == ("ppo", "paper", 3, 3)
    assert success.difference == pytest.approx(np.mean([_success(f) for f in ppo])
                                               - np.mean([_success(f) for f in paper]), abs=1e-15)


def test_names_set_the_conditions_and_the_table_reads_in_words(folders, capsys):
    paper, ppo = folders
    specs = [f"early={paper[0]}", f"early={paper[1]}", f"late={paper[2]}", str(ppo[0])]
    results, members, _ = compare_runs(specs)
    assert list(results.experiment.conditions) == ["early", "late", "ppo"]
    assert main(["compare-runs", *specs]) == 0
    out = capsys.readouterr().out
    assert "| metric | early (2 seeds) (control) | late (1 seed) | ppo (1 seed) |" in out
    assert "| human-like (of the successful) |" in out and "| SPARC (median) |" in out
    assert "no difference is tested" in out
    text = compare_runs_text([str(f) for f in paper + ppo])
    assert "## Against paper" in text and stats.BOOTSTRAP_METHOD in text


@pytest.mark.parametrize("case, words", [
    ("no evaluation", "evaluation.json: missing; evaluate the folder first: handreach evaluate"),
    ("other pairs", "evaluated with n = 5, but"),
    ("seed twice", "both seed 0 of condition 'paper'"),
    ("given twice", "given twice"),
    ("not a folder", "no such folder"),
])
def test_refusals_are_one_line(folders, tmp_path, capsys, case, words):
    paper, _ = folders
    specs = [str(paper[0]), str(paper[1])]
    if case == "no evaluation":
        bare = tmp_path / "bare"
        train(bare, Config().replace("training", trials=1000, seed=5, log_block=1000), progress=False)
        specs.append(str(bare))
    elif case == "other pairs":
        other = tmp_path / "other"
        train(other, Config().replace("training", trials=1000, seed=6, log_block=1000), progress=False)
        evaluate_run(other, n=5)
        specs.append(str(other))
    elif case == "seed twice":
        specs.append(str(_copy_of(paper[0], tmp_path / "copy")))   # the same settings and seed
    elif case == "given twice":
        specs.append(f"again={paper[0]}")
    else:
        specs.append(str(tmp_path / "nothing"))
    assert main(["compare-runs", *specs]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1 and words in captured.err


def _copy_of(folder, to):
    import shutil
    shutil.copytree(folder, to)
    return to


# ---- values that are no numbers, values that are missing, and the table's form -----------------

def _edited_copy(folder, to, **changes):
    copy = _copy_of(folder, to)
    path = copy / "evaluation.json"
    summary = json.loads(path.read_text())
    for key, value in changes.items():
        if value is _DROP:
            summary.pop(key)
        else:
            summary[key] = value
    path.write_text(json.dumps(summary))
    return copy


_DROP = object()


@pytest.mark.parametrize("key, value, words", [
    ("human_like_fraction", "abc", "human_like_fraction = 'abc' is not a number"),
    ("success_rate", True, "success_rate = True is not a number"),
    ("sparc", {"median": "abc"}, "sparc median = 'abc' is not a number"),
])
def test_a_metric_that_is_no_number_is_refused_in_one_line(folders, tmp_path, capsys, key, value, words):
    paper, _ = folders
    bad = _edited_copy(paper[2], tmp_path / "bad", **{key: value})
    assert main(["compare-runs", str(paper[0]), str(bad)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1, captured.err
    assert lines[0].startswith(f"handreach compare-runs: error: {bad / 'evaluation.json'}: "), lines
    assert words in captured.err and "allowed" in captured.err


def test_flag_fractions_missing_from_the_summary_come_from_its_reaches_csv(folders, tmp_path):
    paper, _ = folders
    from handreach.analysis.metrics import FLAG_NAMES
    keys = [f"{flag}_fraction" for flag in FLAG_NAMES]   # what an evaluation before these classes lacks
    assert "human_like_fraction" in keys
    old = _edited_copy(paper[2], tmp_path / "old", **{k: _DROP for k in keys})
    whole, _, _ = compare_runs([str(paper[0]), str(paper[1]), str(paper[2])])
    again, _, _ = compare_runs([str(paper[0]), str(paper[1]), str(old)])
    cell = {s.metric: s for s in whole.summaries}
    for s in again.summaries:
        assert s.n == cell[s.metric].n == 3, s.metric
        assert s.mean == pytest.approx(cell[s.metric].mean, nan_ok=True), s.metric


def test_a_missing_value_is_said_and_the_table_has_one_precision(folders, tmp_path):
    paper, _ = folders
    gap = _edited_copy(paper[2], tmp_path / "gap", human_like_fraction=float("nan"))
    text = compare_runs_text([str(paper[0]), str(paper[1]), str(gap)])
    row = next(line for line in text.splitlines() if line.startswith("| human-like (of the successful) |"))
    assert row.endswith(" * |"), row
    assert f"no value in `{gap}` (human-like (of the successful)" in text
    table = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line][1:]
    numbers = [n for line in table for n in re.findall(r"-?\d+\.\d+", line.split("|", 2)[2])]
    assert numbers and all(len(n.split(".")[1]) == 3 for n in numbers), numbers
    assert "(n = " not in text


def test_help_prints_a_plain_percent(capsys):
    with pytest.raises(SystemExit):
        main(["compare-runs", "--help"])
    out = capsys.readouterr().out
    assert "95 % bootstrap" in " ".join(out.split()) and "%%" not in out
