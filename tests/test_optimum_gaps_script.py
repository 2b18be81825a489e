"""experiments/optimum_gaps.py: per-folder gaps and their mean over folders, on hand-made tables."""
import csv
import runpy
from pathlib import Path

import pytest

from handreach.errors import HandreachError

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "optimum_gaps.py"
HEADER = ["index", "gap", "learner_human_like", "optimum_trial_human_like", "learner_position", "optimum_position"]


def _script():
    return runpy.run_path(str(SCRIPT), run_name="not_main")


def _table(folder, rows):
    folder.mkdir(parents=True)
    with open(folder / "pairs.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(HEADER)
        writer.writerows([i, *row] for i, row in enumerate(rows))
    return folder


def test_medians_and_shares_per_folder_and_the_mean_over_folders(tmp_path, capsys):
    a = _table(tmp_path / "a", [(0.9, True, True, 2.0, 1.0), (2.0, False, True, 30.0, 3.0), (3.0, True, True, 1.0, 1.0)])
    b = _table(tmp_path / "b", [(1.5, True, False, 4.0, 2.0)])
    out = tmp_path / "gaps.csv"
    assert _script()["main"]([str(a), str(b), "--csv", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [(r["pairs"], r["gap_median"], r["gap_below_1_fraction"], r["hold_distance_ratio_median"]) for r in rows] \
        == [("3", "2.0", str(1 / 3), "2.0"), ("1", "1.5", "0.0", "2.0")]
    assert float(rows[0]["learner_human_like_fraction"]) == pytest.approx(2 / 3)
    assert rows[1]["optimum_human_like_fraction"] == "0.0"
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("| mean of 2 [95 % CI] | 1/3 | 1.75 [1.5, 2] |")   # (2.0 + 1.5) / 2 with its CI


def test_a_folder_without_a_learners_table_is_named(tmp_path):
    with pytest.raises(HandreachError, match=r"no readable pairs.csv"):
        _script()["folder_row"](tmp_path)
    (tmp_path / "pairs.csv").write_text("index,gap\n0,1.0\n")
    with pytest.raises(HandreachError, match=r"no column learner_human_like, optimum_trial_human_like"):
        _script()["folder_row"](tmp_path)
