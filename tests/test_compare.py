"""The comparison: the Fig. 3 pairs, the comparison metrics on known curves, and
``handreach compare`` end to end (a failure is a per-pair status, never a number)."""
import csv
import importlib.util
import json
import math

import numpy as np
import pytest

from handreach.analysis import metrics
from handreach.human import compare
from handreach.model.pairs import FIG3_POINTS, fig3_pairs


def test_fig3_pairs_are_the_twelve_combinations():
    pairs = fig3_pairs()
    assert pairs.shape == (12, 4)
    assert len({tuple(r) for r in pairs}) == 12
    points = {tuple(p) for p in FIG3_POINTS}
    assert points == {(0.06, 0.06), (0.24, 0.06), (0.06, 0.24), (0.24, 0.24)}
    for hx, hy, tx, ty in pairs:
        assert (hx, hy) in points and (tx, ty) in points and (hx, hy) != (tx, ty)
    assert tuple(pairs[1]) == (0.06, 0.06, 0.06, 0.24)   # by start, then by target, in FIG3_POINTS order


def test_max_deviation_of_known_paths():
    line = np.column_stack([np.linspace(0, 0.2, 50), np.linspace(0, 0.1, 50)])
    assert metrics.max_deviation(line) == pytest.approx(0.0, abs=1e-15)
    a = np.linspace(0, math.pi, 2001)
    half_circle = np.column_stack([0.05 * np.cos(a), 0.05 * np.sin(a)])   # chord is the diameter
    assert metrics.max_deviation(half_circle) == pytest.approx(0.05, rel=1e-6)


def test_speed_rmse_on_normalised_and_absolute_time():
    t1, t2 = np.linspace(0, 1.0, 101), np.linspace(0, 0.5, 101)   # samples at the same s
    bell1, bell2 = np.sin(np.pi * t1 / 1.0), np.sin(np.pi * t2 / 0.5)
    # The same shape over different durations: identical on normalised time.
    assert compare.speed_rmse_normalised(t1, bell1, t2, bell2) == pytest.approx(0.0, abs=1e-12)
    # On absolute time they differ; against a zero curve the RMSE is the curve's RMS, sqrt(1/2) for sin.
    zero = np.zeros_like(t1)
    assert compare.speed_rmse_absolute(t1, bell1, t1, zero, 0.001) == pytest.approx(math.sqrt(0.5), rel=1e-3)
    # A curve that ends earlier counts as 0 after its end: sin over [0, 0.5] vs 0 over [0, 1] -> sqrt(1/4).
    assert compare.speed_rmse_absolute(t2, bell2, t1, zero, 0.001) == pytest.approx(0.5, rel=1e-2)
    # Constant offset of 0.1 m/s -> RMSE 0.1.
    assert compare.speed_rmse_normalised(t1, bell1 + 0.1, t2, bell2) == pytest.approx(0.1, rel=1e-9)


def test_path_rmse_of_a_shifted_path():
    t = np.linspace(0, 1, 11)
    path = np.column_stack([t, t ** 2])
    assert compare.path_rmse_normalised(t, path, 2 * t, path + [0.003, 0.004]) == pytest.approx(0.005, rel=1e-9)


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


NUMERIC_SUFFIXES = compare.CURVE_METRICS + compare.VERSUS_METRICS


def _assert_no_silent_numbers(rows):
    """Every model cell is filled only where that model's status is 'ok'."""
    for r in rows:
        for prefix, _ in compare.MODELS:
            status = r[f"{prefix}_status"]
            assert status, "every model has a status"
            cells = [r[f"{prefix}_{m}"] for m in compare.CURVE_METRICS]
            if status == "ok":
                assert all(c != "" for c in cells)
                assert all(math.isfinite(float(c)) for c in cells)
            else:
                assert all(c == "" for c in cells), (prefix, status)


needs_casadi = pytest.mark.skipif(importlib.util.find_spec("casadi") is None, reason="casadi not installed")


@needs_casadi
def test_compare_command_on_the_fig3_pairs(trained_run, tmp_path):
    from handreach.cli import main
    out = tmp_path / "cmp"
    assert main(["compare", str(trained_run), "--out", str(out), "--intervals", "20", "--no-figures"]) == 0
    rows = _read_csv(out / "compare.csv")
    assert len(rows) == 12
    assert [(float(r["hand_x"]), float(r["hand_y"]), float(r["target_x"]), float(r["target_y"]))
            for r in rows] == [tuple(p) for p in fig3_pairs()]
    _assert_no_silent_numbers(rows)
    reached = [r for r in rows if r["outcome"] == "reached"]
    assert len(reached) >= 6
    for r in reached:
        assert r["mj_status"] == "ok"
        # Minimum jerk over the learned time: peak 1.875 D / T, straight, peak at T/2 (to the sampling).
        d, duration = float(r["distance_m"]), float(r["duration_s"])
        assert float(r["mj_peak_speed"]) == pytest.approx(1.875 * d / duration, rel=1e-6)
        assert float(r["mj_path_length_ratio"]) == pytest.approx(1.0, abs=1e-9)
        assert float(r["mj_duration_s"]) == pytest.approx(duration)
        if r["mtc_status"] == "ok":
            assert float(r["mtc_torque_change_cost"]) <= float(r["mj_torque_change_cost"])
        if r["mt_status"] == "ok":
            assert float(r["mt_time_over_min"]) >= 1.0
            assert float(r["mt_time_over_min"]) == pytest.approx(duration / float(r["mt_duration_s"]))
    data = json.loads((out / "compare.json").read_text())
    assert data["summary"]["n"] == 12 and data["summary"]["reached"] == len(reached)
    assert len(data["rows"]) == 12 and len(data["solver"]) == 12
    md = (out / "compare.md").read_text()
    assert md.count("\n| ") >= 13 and "| mean |" in md


@needs_casadi
def test_unreached_pair_skips_the_models_that_need_its_time(tiny_run, tmp_path):
    """A barely trained policy: unreached pairs get the reason, not numbers; minimum time
    needs no learned reach and is still solved; figures are written."""
    from handreach.cli import main
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("hand_x,hand_y,target_x,target_y\n0.06,0.06,0.24,0.24\n0.24,0.24,0.06,0.06\n")
    out = tmp_path / "cmp"
    assert main(["compare", str(tiny_run), "--pairs", str(pairs), "--no-fig3", "--out", str(out),
                 "--intervals", "20"]) == 0
    rows = _read_csv(out / "compare.csv")
    assert [r["source"] for r in rows] == ["pairs", "pairs"]
    _assert_no_silent_numbers(rows)
    unreached = [r for r in rows if r["outcome"] != "reached"]
    assert unreached, "a 3000-trial policy should miss these long reaches"
    for r in unreached:
        assert r["mj_status"].startswith("skipped") and r["outcome"] in r["mj_status"]
        assert r["mtc_status"].startswith("skipped")
        assert r["duration_s"] == "" and r["mt_time_over_min"] == ""
        assert r["mt_status"] == "ok" and float(r["mt_duration_s"]) > 0
    assert "Models without a result" in (out / "compare.md").read_text()
    for name in ("pair_00.png", "pair_01.png", "summary.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@needs_casadi
def test_bad_arguments_are_one_line_errors(tiny_run, tmp_path, capsys):
    from handreach.cli import main
    assert main(["compare", str(tiny_run), "--no-fig3", "--out", str(tmp_path)]) == 2
    assert "no pairs" in capsys.readouterr().err
    assert main(["compare", str(tiny_run), "--intervals", "5", "--out", str(tmp_path)]) == 2
    assert "--intervals" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "nope")]) == 2


@needs_casadi
def test_a_reach_that_is_minimum_jerk_matches_minimum_jerk_exactly():
    """Feed the pipeline a 'learned' reach that is the minimum-jerk reach itself:
    against minimum jerk every RMSE is 0, and the numbers of one curve are the same."""
    from handreach.config import Config
    from handreach.human import minimum_jerk
    from handreach.learning.policy import Reach
    config = Config()
    p, hp = config.arm_params(), config.task_params()
    # 101 samples: the normalised grid of the RMSEs, so no interpolation error enters.
    start, target, duration, dt = (0.24, 0.06), (0.06, 0.24), 0.6, 0.006
    mj = minimum_jerk.minimum_jerk_reach(start, target, duration, p, samples=int(round(duration / dt)) + 1)
    reach = Reach(start=start, target=target, dt=dt, outcome="reached", t=mj.t, states=mj.states, hand=mj.hand,
                  hand_velocity=mj.hand_velocity, torques=mj.torques[:-1], values=np.zeros(len(mj.t) - 1))
    for end in ("reach", "target"):
        models = compare.solve_models(reach, p, hp, end=end, intervals=20)
        row = compare.pair_row(0, "test", reach, models, end=end)
        assert row["mj_status"] == "ok" and row["mtc_status"] == "ok"
        assert row["mj_speed_rmse_norm"] == pytest.approx(0.0, abs=1e-9)
        assert row["mj_speed_rmse_abs"] == pytest.approx(0.0, abs=1e-9)
        assert row["mj_path_rmse_m"] == pytest.approx(0.0, abs=1e-9)
        assert row["distance_m"] == pytest.approx(math.hypot(0.18, 0.18), rel=1e-9)
        assert row["peak_speed"] == pytest.approx(1.875 * row["distance_m"] / duration, rel=1e-9)
        assert row["n_peaks"] == 1 and row["peak_time_frac"] == pytest.approx(0.5)
        # The torque-change optimum is another, curved path (Uno et al.), the jerk optimum straight.
        assert row["mtc_path_rmse_m"] > 1e-3
        assert row["mtc_path_length_ratio"] > row["mj_path_length_ratio"] == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(ValueError, match="end"):
        compare.solve_models(reach, p, hp, end="middle")


@needs_casadi
def test_compare_run_is_the_library_function_and_its_json_is_the_report_s_data(tiny_run, tmp_path):
    """compare_run lives in human/ and returns the data; compare.json reads back to the same table."""
    import handreach.commands.compare as command
    from handreach.human.compare import compare_run, load_comparison, markdown, table
    assert not hasattr(command, "compare_run")   # the CLI layer only wraps it
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("hand_x,hand_y,target_x,target_y\n0.06,0.06,0.24,0.24\n")
    summary, rows, out = compare_run(tiny_run, pairs_path=pairs, fig3=False, out=tmp_path / "cmp", intervals=20,
                                     figures=False, progress=False)
    assert out == tmp_path / "cmp" and summary["n"] == len(rows) == 1
    loaded = load_comparison(out)
    assert table(loaded["rows"], loaded["summary"]) == table(rows, summary)
    md = (out / "compare.md").read_text()
    assert md == markdown(rows, summary, md.split("\n", 1)[0] + "\n")
    header, body, _ = table(rows, summary)
    assert "| " + " | ".join(body[0]) + " |" in md and len(header) == len(body[0])


def test_load_comparison_of_a_missing_or_broken_file(tmp_path):
    from handreach.errors import HandreachError
    from handreach.human.compare import load_comparison
    assert load_comparison(tmp_path) is None
    for text in ("{", "[]", '{"summary": {}, "rows": []}', '{"summary": {"n": 1}, "rows": [{"index": 0}]}'):
        (tmp_path / "compare.json").write_text(text)
        with pytest.raises(HandreachError, match="compare.json: not a readable comparison"):
            load_comparison(tmp_path)


def test_every_line_of_the_comparison_figures_has_a_legend_entry():
    """A 'learned' reach that is the minimum-jerk reach, beside minimum jerk and two failed models."""
    from test_figures import uncovered_lines

    from handreach.config import Config
    from handreach.human import figures as figs
    from handreach.human import minimum_jerk
    from handreach.human.trajectory import failed
    from handreach.learning.policy import Reach
    config = Config()
    p, hp = config.arm_params(), config.task_params()
    mj = minimum_jerk.minimum_jerk_reach((0.24, 0.06), (0.06, 0.24), 0.6, p, samples=101)
    reach = Reach(start=(0.24, 0.06), target=(0.06, 0.24), dt=0.006, outcome="reached", t=mj.t, states=mj.states,
                  hand=mj.hand, hand_velocity=mj.hand_velocity, torques=mj.torques[:-1],
                  values=np.zeros(len(mj.t) - 1))
    models = dict(mj=mj, mtc=failed("minimum_torque_change", "not solved"), mt=failed("minimum_time", "not solved"),
                  mtr=failed("minimum_time_rest", "not solved"))
    rows = [compare.pair_row(0, "test", reach, models), compare.pair_row(1, "test", reach, models)]
    for fig in (figs.draw_pair(reach, models, hp.speed_limit, hp.touch_size, title="t"),
                figs.draw_summary([reach, reach], [models, models], rows, hp.touch_size)):
        assert uncovered_lines(fig) == []
