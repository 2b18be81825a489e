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


def test_the_optima_alone_per_folder_from_a_hand_made_table(tmp_path, capsys):
    folder = tmp_path / "optima"
    folder.mkdir()
    header = ["index", "status", "optimum_loss", "optimum_effort", "optimum_torque_change", "optimum_trial_human_like",
              "optimum_horizon_human_like", "optimum_trial_peak_time", "optimum_trial_accel_time",
              "optimum_trial_bell_rmse", "optimum_trial_path", "resim_error"]
    rows = [(0, "Solve_Succeeded", 1.0, 0.0, 0.005, True, True, 0.5, 0.2, 0.02, 1.00, 1e-12),
            (1, "Solve_Succeeded", 2.0, 0.0, 0.010, False, True, 0.6, 0.1, 0.06, 1.02, 3e-9),
            (2, "Maximum_Iterations_Exceeded", 4.0, 0.0, 0.010, True, False, 0.4, 0.3, 0.04, 1.01, 2e-10)]
    with open(folder / "pairs.csv", "w", newline="") as f:
        csv.writer(f).writerows([header, *rows])
    (folder / "run.json").write_text('{"settings": {"effort": 0.0, "torque_change": 100.0}}')
    out = tmp_path / "optima.csv"
    assert _script()["main"]([str(folder), "--optima", "--csv", str(out)]) == 0
    (row,) = list(csv.DictReader(out.open()))
    # torque change's share: 100 * (0.005, 0.010, 0.010) / (1, 2, 4) = 0.5, 0.5, 0.25 -> median 0.5
    assert {k: row[k] for k in ("pairs", "converged", "optimum_loss_median", "effort_share_median",
                                "torque_change_share_median", "optimum_human_like_trial",
                                "optimum_human_like_horizon", "peak_time_median", "accel_time_median",
                                "bell_rmse_median", "path_median", "resim_error_max")} == dict(
        pairs="3", converged="2", optimum_loss_median="2.0", effort_share_median="0.0",
        torque_change_share_median="0.5", optimum_human_like_trial="2", optimum_human_like_horizon="2",
        peak_time_median="0.5", accel_time_median="0.2", bell_rmse_median="0.04", path_median="1.01",
        resim_error_max="3e-09")
    assert "mean of" not in capsys.readouterr().out   # different losses: no mean row
    (folder / "run.json").unlink()
    with pytest.raises(HandreachError, match=r"no readable run.json"):
        _script()["optima_row"](folder)
