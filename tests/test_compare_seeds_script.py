"""experiments/compare_seeds.py: two per-seed columns compared, on hand-made tables."""
import csv
import runpy
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "compare_seeds.py"


def _script():
    return runpy.run_path(str(SCRIPT), run_name="not_main")


def _table(path, column, values):
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["seed", column])
        writer.writerows(enumerate(values))
    return path


def test_the_difference_welch_and_mann_whitney_of_a_hand_computed_case(tmp_path, capsys):
    # A = 4, 5, 6 and B = 1, 2, 3: means 5 and 2, both variances 1, so Welch's
    # t = 3 / sqrt(1/3 + 1/3) = 3.674 on 4 degrees of freedom, two-sided p = 0.0213; the groups
    # do not overlap, so the exact Mann-Whitney p is 2 / C(6, 3) = 0.1.
    a = _table(tmp_path / "a.csv", "gap_median", [4.0, 5.0, 6.0])
    b = _table(tmp_path / "b.csv", "human_like_fraction", [1.0, 2.0, 3.0])
    assert _script()["main"]([f"{a}:gap_median", f"{b}:human_like_fraction", "--names", "new,old"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("| new (n) | old (n) | new − old [95 % BCa CI] |")
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[0] == "5 (3)" and cells[1] == "2 (3)"
    assert cells[2].startswith("3 [")
    low, high = (float(x) for x in cells[2][3:-1].split(", "))
    assert 1 <= low < 3 < high <= 5           # a resampled difference lies between 4 - 3 and 6 - 1
    assert cells[3] == "0.021" and cells[4] == "0.1"


def test_a_missing_file_a_missing_column_and_a_bad_spec_are_one_line_errors(tmp_path, capsys):
    a = _table(tmp_path / "a.csv", "gap_median", [1.0, 2.0])
    main = _script()["main"]
    assert main([f"{a}:gap", f"{a}:gap_median"]) == 2
    assert "no column 'gap'; its columns: seed, gap_median" in capsys.readouterr().err
    assert main([f"{tmp_path}/none.csv:gap_median", f"{a}:gap_median"]) == 2
    assert "none.csv: no such file" in capsys.readouterr().err
    assert main([str(a), f"{a}:gap_median"]) == 2
    assert "expected FILE.csv:COLUMN" in capsys.readouterr().err
    assert main([f"{a}:seed", f"{a}:gap_median", "--names", "one"]) == 2
    assert "--names 'one': expected two names" in capsys.readouterr().err
