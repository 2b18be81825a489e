"""experiments/learner_screen.py: per-folder measures and per-condition means on hand-made evaluations."""
import csv
import json
import runpy
from pathlib import Path

import pytest

from handreach.errors import HandreachError

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "learner_screen.py"
MEDIANS = ("movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio", "movement_peak_to_mean_speed_ratio",
           "movement_bell_rmse", "path_length_ratio")


def _folder(root, name, success, ends, pairs="random"):
    folder = root / name
    folder.mkdir()
    summary = dict(n=len(ends), dt=0.01, pairs=pairs, success_rate=success, human_like_fraction=0.1,
                   human_like_t0_fraction=0.2, mean_time_s=0.4,
                   **{m: {"mean": 9.0, "median": 0.5, "p90": 9.0} for m in MEDIANS})
    (folder / "evaluation.json").write_text(json.dumps(summary))
    with open(folder / "evaluation.reaches.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["index", "outcome", "movement_end_speed_ratio"])
        writer.writerows([i, outcome, ratio] for i, (outcome, ratio) in enumerate(ends))
    return folder


def _main():
    return runpy.run_path(str(SCRIPT), run_name="not_main")["main"]


def test_rows_and_means_count_the_reached_reaches_that_end_at_rest(tmp_path, capsys):
    # at rest: below 5 % of the peak speed; a timeout is not a reached reach and is not counted
    a = _folder(tmp_path, "a-s0", 0.5, [("reached", 0.01), ("reached", 0.2), ("timeout", 0.0)])
    b = _folder(tmp_path, "a-s1", 1.0, [("reached", 0.01), ("reached", 0.049), ("reached", 0.05)])
    _main()([str(a), f"a={b}"])
    lines = capsys.readouterr().out.splitlines()
    row_a = next(line for line in lines if "a-s0" in line).split(" | ")
    row_b = next(line for line in lines if "a-s1" in line).split(" | ")
    assert row_a[2:5] == ["50.0 %", "10.0 %", "20.0 %"] and row_a[5:10] == ["0.500"] * 5
    assert row_a[10] == "50.0 %" and row_b[10] == "66.7 %"
    mean = next(line for line in lines if line.startswith("| a | 2 |")).split(" | ")
    assert mean[2].startswith("75.0 % [") and mean[3] == "10.0 %"   # equal seeds: no interval


def test_folders_evaluated_on_different_pairs_are_refused(tmp_path):
    a = _folder(tmp_path, "a-s0", 1.0, [("reached", 0.0)])
    b = _folder(tmp_path, "b-s0", 1.0, [("reached", 0.0)], pairs="other.csv")
    with pytest.raises(HandreachError, match="different pairs"):
        _main()([str(a), str(b)])


def test_a_folder_without_an_evaluation_names_the_command(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(HandreachError, match="handreach evaluate"):
        _main()([str(tmp_path / "x")])


def test_csv_holds_every_folder_with_fractions_as_fractions(tmp_path, capsys):
    a = _folder(tmp_path, "a-s0", 0.5, [("reached", 0.01), ("reached", 0.2), ("timeout", 0.0)])
    b = _folder(tmp_path, "b-s0", 0.0, [("timeout", 0.0)] * 3)    # no reached reach: at rest undefined
    out = tmp_path / "screen.csv"
    _main()([str(a), str(b), "--csv", str(out)])
    rows = list(csv.DictReader(out.open()))
    assert [(r["condition"], r["folder"]) for r in rows] == [("a", a.as_posix()), ("b", b.as_posix())]
    assert (rows[0]["success_rate"], rows[0]["at_rest"], rows[0]["movement_bell_rmse"]) == ("0.5", "0.5", "0.5")
    assert rows[1]["at_rest"] == ""
