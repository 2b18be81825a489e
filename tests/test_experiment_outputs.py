"""What an experiment writes (handreach.experiment.report.write_outputs): exact runs.csv on a hand case,
summary and comparison tables, figures, a self-contained report.html, and nothing written on bad input."""
import csv
import io
import math
import random
import re

import numpy as np
import pytest

from handreach.errors import HandreachError
from handreach.experiment import figures, report, tables
from handreach.experiment.report import write_outputs

HIDDEN = "learner.hidden"
FACTORS = {HIDDEN: [20, 40]}
CONDITIONS = {"control": {HIDDEN: 20}, "big": {HIDDEN: 40}}
PLAN = '[factors]\n"learner.hidden" = [20, 40]\n# a <b>plan</b>\n'


def hand_runs():
    """2 conditions x 2 seeds x 2 evaluation points; 'success_rate' and 'mean_time_s' with a NaN."""
    runs = []
    for name, level in (("control", 20), ("big", 40)):
        for seed in (0, 1):
            for trials in (100, 300):
                runs.append({"condition": name, HIDDEN: level, "seed": seed, "trials": trials,
                             "success_rate": 0.1 * (seed + 1) + (0.5 if name == "big" else 0.0) + trials / 1000,
                             "mean_time_s": float("nan") if (name, seed, trials) == ("big", 1, 100) else 1 / 3,
                             "folder": f"{name}/seed{seed}"})
    return runs


RUNS_CSV = """condition,learner.hidden,seed,trials,success_rate,mean_time_s
control,20,0,100,0.2,0.3333333333333333
control,20,0,300,0.4,0.3333333333333333
control,20,1,100,0.30000000000000004,0.3333333333333333
control,20,1,300,0.5,0.3333333333333333
big,40,0,100,0.7,0.3333333333333333
big,40,0,300,0.8999999999999999,0.3333333333333333
big,40,1,100,0.7999999999999999,nan
big,40,1,300,1.0,0.3333333333333333
"""


def curves(conditions=CONDITIONS, seeds=(0, 1)):
    x = np.array([100, 200, 300])
    return {(name, seed): {"trial_end": x, "success": np.array([0.2, 0.6, 0.9]) + 0.05 * seed,
                           "mean_steps": np.array([80.0, 40.0, 20.0]) - seed}
            for name in conditions for seed in seeds}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiment")
    runs = hand_runs()
    random.Random(1).shuffle(runs)                       # the order runs finish in must not matter
    paths = write_outputs(out, runs, curves(), FACTORS, CONDITIONS, "control", PLAN)
    return out, paths


def test_runs_csv_is_exact_and_independent_of_input_order(written, tmp_path):
    out, _ = written
    assert (out / "runs.csv").read_bytes() == RUNS_CSV.encode()
    again = tmp_path / "again"
    write_outputs(again, list(reversed(hand_runs())), {}, FACTORS, CONDITIONS, "control", PLAN)
    assert (again / "runs.csv").read_bytes() == RUNS_CSV.encode()
    for name in ("summary.csv", "summary.md", "comparisons.csv", "training.csv", "trends.csv", "comparisons.md"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name


def test_written_paths(written):
    out, paths = written
    names = sorted(p.relative_to(out).as_posix() for p in paths)
    assert names == sorted(["runs.csv", "summary.csv", "summary.md", "comparisons.csv", "training.csv", "trends.csv",
                            "comparisons.md", "figures/metric_success_rate.png", "figures/metric_mean_time_s.png",
                            "figures/learning_curves.png", "report.md", "report.html"])
    assert all(p.is_file() for p in paths)
    assert not [p for p in out.rglob(".*")]              # no temporary file left behind


def test_rewriting_removes_the_figure_of_a_metric_that_is_gone(tmp_path):
    write_outputs(tmp_path, hand_runs(), {}, FACTORS, CONDITIONS, "control", PLAN)
    runs = [{k: v for k, v in r.items() if k != "mean_time_s"} for r in hand_runs()]
    (tmp_path / "figures" / "mine.png").write_bytes(b"not ours")
    write_outputs(tmp_path, runs, {}, FACTORS, CONDITIONS, "control", PLAN)
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["metric_success_rate.png", "mine.png"]
    assert "evaluated at 100 and 300 trials" in (tmp_path / "report.md").read_text()


def test_summary_csv_names_its_columns_by_key_and_has_the_hand_means(written):
    out, _ = written
    rows = list(csv.DictReader(io.StringIO((out / "summary.csv").read_text())))
    assert list(rows[0])[:4] == ["condition", HIDDEN, "trials", "n_seeds"]
    assert "value" not in rows[0]
    assert [(r["condition"], r["trials"]) for r in rows] == [("control", "100"), ("control", "300"),
                                                             ("big", "100"), ("big", "300")]
    big100 = rows[2]
    assert float(big100["success_rate.mean"]) == pytest.approx(0.75)                # (0.7 + 0.8) / 2
    assert float(big100["success_rate.sd"]) == pytest.approx(math.sqrt(0.005))      # two values 0.1 apart
    assert (big100["mean_time_s.n"], big100["mean_time_s.sd"]) == ("1", "nan")      # one seed has no value
    assert big100["n_seeds"] == "2"


def test_summary_md_shows_mean_and_ci_and_why_a_cell_has_none(written):
    text = (written[0] / "summary.md").read_text()
    at100 = text[text.index("## At 100 trials"):text.index("## At 300 trials")]
    lines = [line for line in at100.splitlines() if line.startswith("|")]
    assert lines[0] == "| metric | control (control) | big |"
    assert lines[2:4] == ["| seeds | 2 | 2 |", "| learner.hidden | 20 | 40 |"]
    assert re.fullmatch(r"\| success_rate \| 0\.25 \[0\.2, 0\.3\] \| 0\.75 \[0\.7, 0\.8\] \|", lines[4])
    assert lines[5] == "| mean_time_s | 0.3333 (all 2 equal) | 0.3333 (n = 1) |"
    assert "With as few as 2 seeds a bootstrap interval is too narrow" in text



def test_a_one_seed_cell_is_its_value_and_a_lacking_seed_is_counted():
    from handreach.experiment.stats import Summary
    nan = math.nan
    one_seed = Summary("c", 0, "success_rate", n=1, n_missing=0, mean=0.965, sd=nan, ci_low=nan, ci_high=nan)
    one_of_two = Summary("c", 0, "mean_time_s", n=1, n_missing=1, mean=0.5, sd=nan, ci_low=nan, ci_high=nan)
    none = Summary("c", 0, "mean_time_s", n=0, n_missing=1, mean=nan, sd=nan, ci_low=nan, ci_high=nan)
    assert [tables.summary_cell(s) for s in (one_seed, one_of_two, none)] == ["0.965", "0.5 (n = 1)", "— (n = 0)"]

def test_comparisons_have_difference_ci_p_values_holm_and_verdict(written):
    out, _ = written
    rows = list(csv.DictReader(io.StringIO((out / "comparisons.csv").read_text())))
    assert [(r["metric"], r["trials"]) for r in rows] == [("success_rate", "100"), ("success_rate", "300"),
                                                          ("mean_time_s", "100"), ("mean_time_s", "300")]
    first = rows[0]
    assert float(first["difference"]) == pytest.approx(0.5)                          # 0.75 - 0.25
    assert set(first) >= {"difference_ci95_low", "difference_ci95_high", "welch_p", "mann_whitney_p",
                          "holm_welch_p", "verdict"}
    assert rows[2]["verdict"] == "not tested"                                        # one seed with a value
    md = (out / "comparisons.md").read_text()
    assert "| metric | condition | trials | n / n control | mean | control mean | difference [95 % CI] |" in md
    assert "Trend tests" in md and "No factor with at least 3 numeric levels" in md
    training = list(csv.DictReader(io.StringIO((out / "training.csv").read_text())))
    assert [(r["metric"], r["condition"], r["trials_from"], r["trials_to"]) for r in training] == [
        ("success_rate", "control", "100", "300"), ("success_rate", "big", "100", "300"),
        ("mean_time_s", "control", "100", "300"), ("mean_time_s", "big", "100", "300")]
    assert float(training[0]["mean_change"]) == pytest.approx(0.2)     # every control seed rose by 0.2
    assert "| metric | condition | from → to trials |" in md


def test_a_known_difference_reads_differs_and_no_difference_reads_so(tmp_path):
    # Fixed seed. (With seed 2026 the unchanged metric is one of the 5 % chance rejections: p = 0.046.)
    rng = np.random.default_rng(1)
    runs = []
    for name, level, shift in (("control", 20, 0.0), ("big", 40, 2.0)):
        for seed in range(10):
            runs.append({"condition": name, HIDDEN: level, "seed": seed, "trials": 10,
                         "shifted": float(rng.normal(shift, 1.0)), "unchanged": float(rng.normal(0.0, 1.0))})
    write_outputs(tmp_path, runs, {}, FACTORS, CONDITIONS, "control", PLAN)
    verdicts = {r["metric"]: r["verdict"] for r in csv.DictReader(io.StringIO((tmp_path / "comparisons.csv")
                                                                             .read_text()))}
    assert verdicts == {"shifted": "differs", "unchanged": "no difference detected"}
    write_outputs(tmp_path, runs, {}, FACTORS, CONDITIONS, "control", PLAN, margins={"unchanged": 5.0})
    rows = {r["metric"]: r for r in csv.DictReader(io.StringIO((tmp_path / "comparisons.csv").read_text()))}
    assert rows["unchanged"]["verdict"] == "equivalent within ±5" and rows["unchanged"]["equivalence_margin"] == "5.0"
    assert rows["shifted"]["verdict"] == "differs" and rows["shifted"]["equivalence_margin"] == "nan"
    assert "the margin given for the metric (unchanged 5" in (tmp_path / "comparisons.md").read_text()


def test_trend_table_for_an_ordered_factor(tmp_path):
    rng = np.random.default_rng(3)
    levels = [20, 40, 80, 160]
    conditions = {f"h{h}": {HIDDEN: h} for h in levels}
    runs = [{"condition": f"h{h}", HIDDEN: h, "seed": s, "trials": 5, "time": h / 100 + float(rng.normal(0, 0.2))}
            for h in levels for s in range(6)]
    write_outputs(tmp_path, runs, {}, {HIDDEN: levels}, conditions, "h20", PLAN)
    (row,) = csv.DictReader(io.StringIO((tmp_path / "trends.csv").read_text()))
    assert (row["factor"], row["other_factors_fixed"], row["metric"], row["n"], row["n_levels"]) == \
        (HIDDEN, "—", "time", "24", "4")
    assert float(row["spearman_rho"]) > 0.5 and row["verdict"] == "increasing"


def test_report_html_is_self_contained(written):
    out, paths = written
    html = (out / "report.html").read_text()
    n_png = sum(p.suffix == ".png" for p in paths)
    assert html.count('src="data:image/png;base64,') == n_png
    assert not re.search(r'src="(?!data:)', html)                                 # nothing outside the file
    assert "a &lt;b&gt;plan&lt;/b&gt;" in html                                    # the plan, escaped
    assert "Summary per condition" in html and "Comparisons with the control" in html
    md = (out / "report.md").read_text()
    assert "![success [%] (`success_rate`) against the factors' levels](figures/metric_success_rate.png)" in md
    assert '<div class="grid">' in html                                         # the metrics' figures side by side


def test_figures_are_png(written):
    out, paths = written
    for p in paths:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_named_conditions_show_their_settings(tmp_path):
    conditions = {"paper": {}, "effort": {"learner.effort": 0.5, "task.dt": 0.01}}
    runs = [{"condition": name, "seed": s, "trials": 7, "m": float(s)} for name in conditions for s in range(3)]
    write_outputs(tmp_path, runs, {}, {}, conditions, "paper", PLAN)
    md = (tmp_path / "summary.md").read_text()
    assert "| metric | paper (control) | effort |\n|---|---|---|\n| seeds | 3 | 3 |\n" \
           "| settings | — | learner.effort = 0.5, task.dt = 0.01 |\n| m | 1 [0, 2] | 1 [0, 2] |" in md
    rows = list(csv.DictReader(io.StringIO((tmp_path / "summary.csv").read_text())))
    assert [r["settings"] for r in rows] == ["", "learner.effort = 0.5, task.dt = 0.01"]


def test_figures_without_factors_and_with_text_levels():
    """An E1-like plan (one condition, several evaluation points) and a factor with text levels both draw."""
    from handreach.experiment import stats
    runs = [{"condition": "default", "seed": s, "trials": t, "m": float(s + t)} for s in range(3)
            for t in (100_000, 300_000, 1_000_000)]
    exp = stats.experiment(runs, {}, {"default": {}}, "default")
    files = figures.figure_files(stats.analyse(exp), curves({"default": {}}, seeds=(0, 1, 2)))
    assert set(files) == {"figures/metric_m.png", figures.LEARNING_FIGURE}
    runs = [{"condition": rule, "learner.critic": rule, "seed": s, "trials": 1, "m": float(s)}
            for rule in ("ts", "td") for s in range(3)]
    exp = stats.experiment(runs, {"learner.critic": ["ts", "td"]}, {r: {"learner.critic": r} for r in ("ts", "td")},
                           "ts")
    assert list(figures.figure_files(stats.analyse(exp))) == ["figures/metric_m.png"]


def test_bad_input_writes_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(HandreachError, match="control 'nope' is not a condition"):
        write_outputs(out, hand_runs(), curves(), FACTORS, CONDITIONS, "nope", PLAN)
    with pytest.raises(HandreachError, match=r"learning curve \('ghost', 0\)"):
        write_outputs(out, hand_runs(), {("ghost", 0): {"trial_end": np.arange(3)}}, FACTORS, CONDITIONS,
                      "control", PLAN)
    assert not out.exists()


def test_unwritable_folder_is_a_one_line_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(HandreachError, match="cannot write there"):
        write_outputs(blocker / "out", hand_runs(), {}, FACTORS, CONDITIONS, "control", PLAN)


def test_cells_are_exact_text():
    assert [tables.csv_cell(v) for v in (0.1, 1 / 3, float("nan"), 3, np.int64(4), np.float64(0.5), True, None,
                                         "ts")] == ["0.1", "0.3333333333333333", "nan", "3", "4", "0.5", "true",
                                                    "", "ts"]
    assert report.REPORT_HTML == "report.html"


def test_trials_tick_labels():
    assert [figures.trials_label(t) for t in (300_000, 1_000_000, 3_000_000, 2_500, 100_000, 50)] == \
        ["300k", "1M", "3M", "2.5k", "100k", "50"]


def test_the_report_is_titled_by_the_plan_s_name(tmp_path):
    named = '[plan]\nname = "Hidden sizes"\n' + PLAN
    write_outputs(tmp_path / "out", hand_runs(), {}, FACTORS, CONDITIONS, "control", named)
    assert (tmp_path / "out" / "report.md").read_text().startswith("# handreach experiment: Hidden sizes\n")
    assert "<title>handreach experiment: Hidden sizes</title>" in (tmp_path / "out" / "report.html").read_text()
    assert report.report_title({"plan": {"name": "E5 levers"}}, tmp_path) == "handreach experiment: E5 levers"
    # A plan without a name: the folder's.
    assert report.report_title(PLAN, tmp_path / "study") == "handreach experiment: study"


def test_metric_labels_are_words_with_units():
    assert figures.metric_label("human_like_fraction") == ("human-like [% of reached pairs]", True)
    assert figures.metric_label("success_rate") == ("success [%]", True)
    assert figures.metric_label("mean_time_s") == ("mean movement time [s]", False)
    assert figures.metric_label("initial_direction_error_deg_median") == ("median initial direction error [deg]", False)
    assert figures.metric_label("fig3_path_length_ratio_median") == ("Fig. 3 pairs: median path length / chord", False)
    assert figures.metric_label("some_new_metric") == ("some new metric", False)


def _named_results(values):
    """Named conditions, 3 seeds each, one evaluation point, metric values ``values[condition]``."""
    from handreach.experiment import stats
    conditions = {name: {} for name in values}
    runs = [{"condition": name, "seed": s, "trials": 300_000, **{m: v[s] for m, v in metrics.items()}}
            for name, metrics in values.items() for s in range(3)]
    return stats.analyse(stats.experiment(runs, {}, conditions, next(iter(values))))


def test_a_fraction_is_drawn_in_percent_from_zero():
    results = _named_results({"paper": {"human_like_fraction": [0.0, 0.0, 0.0], "sparc_median": [-1.7, -1.6, -1.8]},
                              "effort": {"human_like_fraction": [0.0, 0.0, 0.0], "sparc_median": [-1.5, -1.4, -1.6]}})
    ax = figures.metric_figure(results, "human_like_fraction").axes[0]
    assert ax.get_ylim() == (0.0, 100.0)              # all zero: on the axis of a whole fraction, not below 0
    assert ax.get_ylabel() == "human-like [% of reached pairs]"
    results = _named_results({"paper": {"human_like_fraction": [0.01, 0.02, 0.03]},
                              "effort": {"human_like_fraction": [0.05, 0.06, 0.07]}})
    ax = figures.metric_figure(results, "human_like_fraction").axes[0]
    low, high = ax.get_ylim()
    assert low == 0.0 and 7.0 <= high <= 100.0        # percent, from 0, up to the data
    assert ax.lines[0].get_ydata().tolist() == pytest.approx([2.0, 6.0])


def _texts_near_the_edge(fig, margin_px):
    from test_figures import drawn_texts
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    near = []
    for text in drawn_texts(fig):
        box = text.get_window_extent(renderer)
        if box.x0 < margin_px or box.y0 < margin_px or box.x1 > width - margin_px or box.y1 > height - margin_px:
            near.append(text.get_text())
    return near


def test_experiment_figures_have_one_legend_words_for_labels_and_a_margin(written):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from test_figures import overlapping_texts

    from handreach.experiment import stats
    exp = stats.experiment(hand_runs(), FACTORS, CONDITIONS, "control")
    results = stats.analyse(exp)
    learning = figures.learning_figure(stats.curve_bands(curves(), exp), exp)
    metric = figures.metric_figure(results, "mean_time_s")
    named = figures.metric_figure(_named_results({"paper": {"time_to_peak_accel_ratio_median": [0.1, 0.2, 0.3]},
                                                  "effort": {"time_to_peak_accel_ratio_median": [0.2, 0.3, 0.4]}}),
                                  "time_to_peak_accel_ratio_median")
    legends = [ax.get_legend() for ax in learning.axes if ax.get_legend() is not None] + list(learning.legends)
    assert len(legends) == 1                          # the same two conditions in every panel: named once
    assert [t.get_text() for t in legends[0].get_texts()] == ["control (n = 2)", "big (n = 2)"]
    for fig in (learning, metric, named):
        FigureCanvasAgg(fig)                          # as figures.png_bytes draws them
        assert not [ax.get_ylabel() for ax in fig.axes if "_" in ax.get_ylabel()]
        assert overlapping_texts(fig) == []
        # 8 px at 110 dpi: a label or title clear of the figure's edge (the layout's pad is 0.12 in = 13 px)
        assert _texts_near_the_edge(fig, 8) == []
    assert metric.axes[0].get_ylabel() == "mean movement time [s]"
