"""experiments/criteria.py: the human-like criteria one by one, on hand-made per-reach rows."""
import csv
import runpy
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "criteria.py"
COLUMNS = ("outcome", "n_peaks", "time_to_peak_ratio", "time_to_peak_accel_ratio", "peak_to_mean_speed_ratio",
           "path_length_ratio")


def test_each_criterion_and_all_but_one(tmp_path, capsys):
    rows = [("reached", 1, 0.5, 0.21, 1.875, 1.0),     # a bell: passes all
            ("reached", 1, 0.5, 0.21, 1.875, 1.2),     # fails only the path
            ("reached", 2, 0.3, 0.0, 1.5, 1.2),        # fails everything
            ("reached", 1, 0.5, 0.21, 1.875, 1.05),    # on the path limit: passes
            ("timeout", 1, 0.5, 0.21, 1.875, 1.0)]     # not reached: not counted
    path = tmp_path / "trials.csv"
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        writer.writerows(rows)
    runpy.run_path(str(SCRIPT), run_name="not_main")["main"]([str(path)])
    out = capsys.readouterr().out
    assert "4 reached" in out
    assert "single peak 75%" in out and "path <= 1.05 50%" in out
    assert "all: 50.0%" in out and "but path <= 1.05 75.0%" in out and "but single peak 50.0%" in out
