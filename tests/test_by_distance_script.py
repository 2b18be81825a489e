"""experiments/by_distance.py: a plan's reaches by band of distance, on hand-made run folders."""
import csv
import math
import runpy
from pathlib import Path

import numpy as np
import pytest

from handreach.analysis import metrics
from handreach.errors import HandreachError

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "by_distance.py"


def _script():
    return runpy.run_path(str(SCRIPT), run_name="not_main")


def _bell(cut=1.0):
    """The metrics of a minimum-jerk reach of 0.2 m in 0.5 s, sampled up to ``cut`` of it."""
    t = np.linspace(0.0, 0.5, 101)
    s = t / 0.5
    x = 0.2 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    speed = 0.2 / 0.5 * 30 * s**2 * (1 - s) ** 2
    keep = s <= cut + 1e-12
    return metrics.movement_metrics(t[keep], np.c_[x, 0 * x][keep], speed[keep])


def _run(root, condition, seed, reaches, trials=(1000, 2000)):
    """A run folder whose latest evaluation holds ``reaches``: (distance m, outcome, metrics, end error m)."""
    folder = root / "runs" / condition / f"seed{seed}" / "evaluations"
    folder.mkdir(parents=True)
    names = sorted(metrics.METRIC_NAMES)
    for n in trials[:-1]:   # an earlier evaluation, which must not be read
        (folder / f"trials-{n}.csv").write_text("index,outcome\n")
    with open(folder / f"trials-{trials[-1]}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "hand_x", "hand_y", "target_x", "target_y", "outcome", *names])
        for i, (distance, outcome, m, end) in enumerate(reaches):
            values = dict(m, endpoint_error_m=end)
            w.writerow([i, 0.1, 0.2, 0.1 + 0.6 * distance, 0.2 + 0.8 * distance, outcome,   # |(0.6, 0.8)| = 1
                        *["" if isinstance(values[k], float) and math.isnan(values[k]) else values[k] for k in names]])


def test_bands_count_successes_flags_of_the_reached_and_the_misses_end(tmp_path):
    bell, cut = _bell(), _bell(0.8)
    assert bell["human_like"] and bell["ended_at_rest"] and not cut["ended_at_rest"]
    _run(tmp_path, "fixed", 0, [(0.05, "reached", bell, 0.01), (0.05, "reached", cut, 0.01),
                                (0.35, "reached", bell, 0.01), (0.35, "timeout", cut, 0.08),
                                (0.40, "timeout", cut, 0.10)])
    rows = _script()["collect"](tmp_path, [0.0, 0.1, 0.3, math.inf])
    short, middle, long = rows
    assert (short["pairs"], short["success"], short["ended_at_rest_of_reached"]) == (2, 1.0, 0.5)
    assert short["human_like_of_reached"] == 0.5 * (1 + cut["human_like"])
    assert (middle["pairs"], math.isnan(middle["success"]), middle["misses"]) == (0, True, 0)
    assert (long["pairs"], long["reached"], long["misses"]) == (3, 1, 2)
    assert long["success"] == pytest.approx(1 / 3) and long["miss_end_distance_median_m"] == pytest.approx(0.09)
    assert (long["band_low_m"], long["band_high_m"]) == (0.3, math.inf)


def test_csv_and_table_of_two_seeds(tmp_path, capsys):
    bell = _bell()
    for seed in (3, 4):
        _run(tmp_path, "fitts", seed, [(0.05, "reached", bell, 0.0), (0.25, "reached", bell, 0.0)])
    out = tmp_path / "bands.csv"
    assert _script()["main"]([str(tmp_path), "--bands", "0.1", "--csv", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [(r["seed"], r["band_low_m"], r["pairs"], r["success"]) for r in rows] == [
        ("3", "0.0", "1", "1.0"), ("3", "0.1", "1", "1.0"), ("4", "0.0", "1", "1.0"), ("4", "0.1", "1", "1.0")]
    assert rows[0]["miss_end_distance_median_m"] == ""
    table = capsys.readouterr().out
    assert "| fitts | 0-0.1 | 2 | 1 | 100.0 % [100.0, 100.0] |" in table and "| fitts | ≥ 0.1 | 2 |" in table


@pytest.mark.parametrize("bands", ["0.2,0.1", "x", "0,0.1", "0.1,0.1"])
def test_bad_bands_are_refused_naming_the_allowed(bands):
    with pytest.raises(HandreachError, match=rf"^--bands '{bands}': allowed: increasing distances"):
        _script()["parse_bands"](bands)


def test_a_folder_that_is_not_a_plans_or_an_unevaluated_run_is_named(tmp_path):
    with pytest.raises(HandreachError, match="no runs/CONDITION/seedS folders"):
        _script()["collect"](tmp_path, [0.0, math.inf])
    (tmp_path / "runs" / "a" / "seed0").mkdir(parents=True)
    with pytest.raises(HandreachError, match=r"seed0: no evaluations/trials-N.csv"):
        _script()["collect"](tmp_path, [0.0, math.inf])
