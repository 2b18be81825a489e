"""experiments/criteria.py: the human-like criteria one by one, by both rules, on hand-made per-reach rows."""
import csv
import runpy
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "criteria.py"
T0_COLUMNS = ("outcome", "n_peaks", "time_to_peak_ratio", "time_to_peak_accel_ratio", "peak_to_mean_speed_ratio",
              "path_length_ratio")
MOVEMENT_COLUMNS = ("movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio",
                    "movement_peak_to_mean_speed_ratio", "movement_bell_rmse")
# The t0 rule's columns, then the movement rule's own.
ROWS = [("reached", 1, 0.5, 0.21, 1.875, 1.0, 0.5, 0.17, 1.66, 0.0),      # a bell: passes all of both
        ("reached", 1, 0.5, 0.21, 1.875, 1.2, 0.5, 0.17, 1.66, 0.0),      # fails only the path
        ("reached", 2, 0.3, 0.0, 1.5, 1.2, 0.3, 0.0, 2.0, 0.2),           # fails everything
        ("reached", 1, 0.5, 0.21, 1.875, 1.05, 0.5, 0.45, 1.84, 0.07),    # a lagged bang-bang: t0 passes
        ("timeout", 1, 0.5, 0.21, 1.875, 1.0, 0.5, 0.17, 1.66, 0.0)]      # not reached: not counted


def _run(tmp_path, capsys, columns, rows):
    path = tmp_path / "trials.csv"
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(rows)
    runpy.run_path(str(SCRIPT), run_name="not_main")["main"]([str(path)])
    return capsys.readouterr().out.splitlines()


def test_each_criterion_and_all_but_one_by_both_rules(tmp_path, capsys):
    head, movement, t0 = _run(tmp_path, capsys, T0_COLUMNS + MOVEMENT_COLUMNS, ROWS)
    assert head.endswith("4 reached")
    assert t0.strip().startswith("rule t0:")
    assert "single peak 75%" in t0 and "path <= 1.05 50%" in t0
    assert "all: 50.0%" in t0 and "but path <= 1.05 75.0%" in t0 and "but single peak 50.0%" in t0
    assert movement.strip().startswith("rule movement:")
    assert "peak accel at 0.08-0.3 50%" in movement and "bell rmse <= 0.05 50%" in movement
    assert "all: 25.0%" in movement and "but path <= 1.05 50.0%" in movement
    assert "but bell rmse <= 0.05 25.0%" in movement


def test_a_csv_from_before_the_movement_rule_reports_it_missing(tmp_path, capsys):
    head, movement, t0 = _run(tmp_path, capsys, T0_COLUMNS, [r[:6] for r in ROWS])
    assert movement.strip().startswith("rule movement: no column(s) movement_time_to_peak_ratio")
    assert "all: 50.0%" in t0
