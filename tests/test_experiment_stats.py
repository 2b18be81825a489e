"""Statistics of an experiment (handreach.experiment.stats), checked against independent facts:
hand-computed cases, closed-form intervals, known differences and trends in synthetic per-run metrics."""
import math
import random

import numpy as np
import pytest
from scipy import stats as sps

from handreach.errors import HandreachError
from handreach.experiment import stats

HIDDEN = "learner.hidden"


def make_runs(groups, trials=1000):
    """groups: {condition: (hidden level, per-seed values of metric 'm')} -> rows of the input contract."""
    return [{"condition": name, HIDDEN: level, "seed": seed, "trials": trials, "m": float(v)}
            for name, (level, values) in groups.items() for seed, v in enumerate(values)]


def analyse(groups, control, trials=1000):
    factors = {HIDDEN: [level for level, _ in groups.values()]}
    conditions = {name: {HIDDEN: level} for name, (level, _) in groups.items()}
    return stats.analyse(stats.experiment(make_runs(groups, trials), factors, conditions, control))


# ---- one group ------------------------------------------------------------------------------------

def test_mean_and_sd_of_a_hand_case():
    d = stats.describe([1.0, 2.0, 3.0, 4.0])
    assert d["n"] == 4 and d["n_missing"] == 0
    assert d["mean"] == 2.5
    assert d["sd"] == pytest.approx(math.sqrt(5 / 3), rel=1e-12)     # sum of squares 5, n - 1 = 3
    assert d["ci_low"] < 2.5 < d["ci_high"]


def test_bootstrap_ci_of_a_normal_sample_is_close_to_the_t_interval():
    x = np.random.default_rng(7).normal(5.0, 2.0, size=40)
    d = stats.describe(x)
    t_low, t_high = sps.t.interval(0.95, x.size - 1, loc=x.mean(), scale=sps.sem(x))
    half = (t_high - t_low) / 2
    # A bootstrap interval of the mean is a little narrower than t's (about sqrt((n-1)/n) * z / t = 0.96 here).
    assert abs(d["ci_low"] - t_low) < 0.15 * half
    assert abs(d["ci_high"] - t_high) < 0.15 * half


def test_nan_values_are_left_out_and_counted():
    d = stats.describe([1.0, float("nan"), 3.0, float("nan"), 5.0])
    assert (d["n"], d["n_missing"], d["mean"]) == (3, 2, 3.0)
    assert d["sd"] == pytest.approx(2.0)


@pytest.mark.parametrize("values, note", [([], "no seed"), ([float("nan")], "no seed"), ([0.7], "one seed"),
                                          ([0.95] * 3, "all seeds equal")])
def test_too_few_or_constant_values_give_a_nan_ci_with_a_note(values, note):
    d = stats.describe(values)
    assert math.isnan(d["ci_low"]) and math.isnan(d["ci_high"])
    assert note in d["note"]
    if values and not math.isnan(values[0]):
        assert d["mean"] == values[0]
    if len(values) > 1:
        assert d["sd"] == 0.0        # exactly, though np.std of three 0.95 is 1.4e-16 (and their np.mean 0.95 + 1 ulp)


def test_intervals_are_reproducible_and_depend_on_their_name_only():
    x = np.random.default_rng(3).normal(size=10)
    a = stats.describe(x, name=("mean", "c", 1000, "m"))
    b = stats.describe(x, name=("mean", "c", 1000, "m"))
    c = stats.describe(x, name=("mean", "other", 1000, "m"))
    assert a == b
    assert (a["ci_low"], a["ci_high"]) != (c["ci_low"], c["ci_high"])   # an independent random stream


# ---- against the control ------------------------------------------------------------------------------

def test_a_known_difference_is_covered_by_the_ci_and_detected():
    rng = np.random.default_rng(2026)
    control, shifted = rng.normal(0.0, 1.0, 10), rng.normal(2.0, 1.0, 10)
    r = analyse({"control": (20, control), "shifted": (40, shifted)}, "control")
    (c,) = r.comparisons
    assert c.ci_low < 2.0 < c.ci_high and c.ci_low > 0
    assert c.difference == pytest.approx(shifted.mean() - control.mean())
    assert c.welch_p < 0.05 and c.mwu_p < 0.05
    assert c.holm_p == c.welch_p          # a family of one
    assert c.verdict == stats.DIFFERS


def test_welch_and_mann_whitney_on_hand_cases():
    # Welch: x = 1..4 (mean 2.5, var 5/3), y = 2, 4, ..., 10 (mean 6, var 10); se² = 5/12 + 2;
    # Welch–Satterthwaite df = se⁴ / ((5/12)² / 3 + 2² / 4).
    se2 = 5 / 12 + 2
    t, df = (2.5 - 6) / math.sqrt(se2), se2 ** 2 / ((5 / 12) ** 2 / 3 + 4 / 4)
    d = stats.compare([1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 8.0, 10.0])
    assert d["difference"] == -3.5
    assert d["welch_p"] == pytest.approx(2 * sps.t.sf(abs(t), df), rel=1e-9)
    # Mann–Whitney: every x below every y, no ties: U = 0, exact two-sided p = 2 / C(6, 3) = 0.1.
    assert stats.compare([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])["mwu_p"] == pytest.approx(0.1)


def test_no_difference_is_not_claimed():
    rng = np.random.default_rng(2026)
    control, same = rng.normal(0.0, 1.0, 10), rng.normal(0.0, 1.0, 10)
    r = analyse({"control": (20, control), "same": (40, same)}, "control")
    (c,) = r.comparisons
    assert c.ci_low < 0.0 < c.ci_high
    assert c.welch_p > 0.05 and c.mwu_p > 0.05
    assert c.verdict == stats.NO_DIFFERENCE


def test_equivalence_within_a_margin_needs_the_whole_ci_inside_it():
    rng = np.random.default_rng(21)
    groups = {"control": (20, rng.normal(0.0, 0.1, 10)), "same": (40, rng.normal(0.0, 0.1, 10))}
    exp = stats.experiment(make_runs(groups), {HIDDEN: [20, 40]}, {"control": {HIDDEN: 20}, "same": {HIDDEN: 40}},
                           "control")
    (c,) = stats.comparisons(exp)
    assert c.verdict == stats.NO_DIFFERENCE and math.isnan(c.margin)
    assert -0.5 < c.ci_low and c.ci_high < 0.5                    # sd 0.1, n 10: the CI is about ±0.1 wide
    (wide,) = stats.comparisons(exp, margins={"m": 0.5})
    assert (wide.verdict, wide.margin) == ("equivalent within ±0.5", 0.5)
    (tight,) = stats.comparisons(exp, margins={"m": 0.001})
    assert tight.verdict == stats.NO_DIFFERENCE
    with pytest.raises(HandreachError, match=r"margin for 'x': not a metric of these runs; metrics: m"):
        stats.comparisons(exp, margins={"x": 1.0})
    with pytest.raises(HandreachError, match=r"margin for 'm': must be a positive number, got -1"):
        stats.comparisons(exp, margins={"m": -1})


def test_coverage_and_false_positives_over_many_synthetic_experiments():
    """200 fixed synthetic experiments of 10 seeds per group: the CI covers the true shift in most of them
    (bootstrap intervals undercover a little at n = 10: about 0.91 expected), and without a shift Welch
    rejects in about 5 %."""
    rng = np.random.default_rng(11)
    covered = rejected_null = 0
    for i in range(200):
        y, x = rng.normal(0, 1, 10), rng.normal(2, 1, 10)
        d = stats.compare(x, y, name=("coverage", i))
        covered += d["ci_low"] < 2.0 < d["ci_high"]
        rejected_null += stats.compare(rng.normal(0, 1, 10), y, name=("null", i))["welch_p"] < 0.05
    assert 0.85 <= covered / 200 <= 0.99
    assert rejected_null / 200 <= 0.10


def test_equal_constant_groups_are_not_tested_and_leave_the_holm_family():
    rng = np.random.default_rng(5)
    runs = make_runs({"control": (20, np.ones(5)), "other": (40, np.ones(5))})
    for i, run in enumerate(runs):
        run["x"] = float(rng.normal(3.0 if run["condition"] == "other" else 0.0, 1.0))
    exp = stats.experiment(runs, {HIDDEN: [20, 40]}, {"control": {HIDDEN: 20}, "other": {HIDDEN: 40}}, "control")
    by_metric = {c.metric: c for c in stats.comparisons(exp)}
    assert math.isnan(by_metric["m"].welch_p) and by_metric["m"].verdict == stats.NOT_TESTED
    assert "same value" in by_metric["m"].note
    assert by_metric["x"].holm_p == by_metric["x"].welch_p    # the untested one did not count


def test_holm_on_a_hand_case():
    # Sorted: 0.005 * 4 = 0.02, 0.01 * 3 = 0.03, 0.03 * 2 = 0.06, 0.04 * 1 = 0.04 -> raised to 0.06 (monotone).
    np.testing.assert_allclose(stats.holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    # NaN is untested: the family is the other two (0.01 * 2, 0.04 * 1).
    np.testing.assert_allclose(stats.holm([0.01, float("nan"), 0.04]), [0.02, float("nan"), 0.04])
    # 0.5 * 2 = 1.0 (capped at 1), then 0.9 * 1 raised to the running maximum 1.0.
    np.testing.assert_allclose(stats.holm([0.5, 0.9]), [1.0, 1.0])


def test_holm_family_is_every_comparison_of_one_metric():
    rng = np.random.default_rng(8)
    groups = {"control": (10, rng.normal(0, 1, 10)), "a": (20, rng.normal(1.2, 1, 10)),
              "b": (30, rng.normal(0.5, 1, 10)), "c": (40, rng.normal(2, 1, 10))}
    comparisons = analyse(groups, "control").comparisons
    p = np.array([c.welch_p for c in comparisons])
    order = np.argsort(p)
    expected = np.empty(3)
    running = 0.0
    for rank, i in enumerate(order):                # Holm by hand: (m - rank) * p, running maximum
        running = max(running, min(1.0, (3 - rank) * p[i]))
        expected[i] = running
    np.testing.assert_allclose([c.holm_p for c in comparisons], expected)
    assert [c.verdict == stats.DIFFERS for c in comparisons] == list(expected < 0.05)


def test_another_metric_does_not_change_a_metrics_holm_p():
    rng = np.random.default_rng(9)
    groups = {"control": (10, rng.normal(0, 1, 10)), "a": (20, rng.normal(1.5, 1, 10))}
    alone = analyse(groups, "control").comparisons
    runs = make_runs(groups)
    for i, run in enumerate(runs):
        run["other"] = float(rng.normal(0, 1))       # a second, unrelated metric
    factors = {HIDDEN: [10, 20]}
    conditions = {"control": {HIDDEN: 10}, "a": {HIDDEN: 20}}
    both = stats.analyse(stats.experiment(runs, factors, conditions, "control")).comparisons
    m = [c for c in both if c.metric == "m"]
    assert len(alone) == len(m) == 1
    assert m[0].holm_p == alone[0].holm_p == alone[0].welch_p    # a family of one: unadjusted


# ---- along training -------------------------------------------------------------------------------------

def test_paired_change_on_a_hand_case():
    # Changes 1, 1, 1, 2: mean 1.25, SD 0.5, t = 1.25 / (0.5 / 2) = 5 with 3 degrees of freedom;
    # Wilcoxon: all 4 changes positive, exact two-sided p = 2 / 2**4.
    d = stats.compare_paired([1.0, 2.0, 3.0, 4.0], [2.0, 3.0, 4.0, 6.0])
    assert (d["n"], d["mean_from"], d["mean_to"], d["change"]) == (4, 2.5, 3.75, 1.25)
    assert d["paired_t_p"] == pytest.approx(2 * sps.t.sf(5.0, 3), rel=1e-9)
    assert d["wilcoxon_p"] == pytest.approx(0.125)
    assert 1.0 <= d["ci_low"] < 1.25 < d["ci_high"] <= 2.0


def test_pairs_with_a_missing_value_are_left_out_and_no_change_is_not_tested():
    d = stats.compare_paired([1.0, float("nan"), 3.0], [2.0, 5.0, 4.0])
    assert (d["n"], d["change"]) == (2, 1.0)
    d = stats.compare_paired([1.0, 2.0], [1.0, 2.0])
    assert math.isnan(d["paired_t_p"]) and "no seed changed" in d["note"]


def test_training_comparisons_pair_by_seed():
    """Seeds differ a lot (SD 5) but each improves by 0.5 +- 0.1: paired, the change is clear; seed 3 has
    no row at the later point and is left out."""
    rng = np.random.default_rng(12)
    base = rng.normal(0, 5, 10)
    runs = [{"condition": "default", "seed": s, "trials": t, "m": float(base[s] + (0.5 + rng.normal(0, 0.1)) * i)}
            for i, t in enumerate((100_000, 300_000)) for s in range(10) if not (s == 3 and i == 1)]
    exp = stats.experiment(runs, {}, {"default": {}}, "default")
    (c,) = stats.training_comparisons(exp)
    assert (c.condition, c.trials_from, c.trials_to, c.n) == ("default", 100_000, 300_000, 9)
    assert c.ci_low < 0.5 < c.ci_high and c.ci_low > 0.3
    assert c.paired_t_p < 1e-6 and c.verdict == stats.CHANGED
    unpaired = sps.ttest_ind(exp.values("default", 300_000, "m"), exp.values("default", 100_000, "m")[~np.isin(
        np.arange(10), [3])], equal_var=False).pvalue
    assert unpaired > 0.5                       # as independent groups the seeds' spread would hide it
    assert stats.comparisons(exp) == []          # one condition: nothing to compare with the control


# ---- trends -------------------------------------------------------------------------------------------

LEVELS = [20, 40, 80, 160]


def test_a_linear_trend_is_detected_and_its_absence_is_not_claimed():
    rng = np.random.default_rng(4)
    rising = {f"h{h}": (h, h / 100 + rng.normal(0, 0.3, 10)) for h in LEVELS}
    flat = {f"h{h}": (h, rng.normal(0, 1, 10)) for h in LEVELS}
    (up,) = analyse(rising, "h20").trends
    assert up.n == 40 and up.n_levels == 4 and up.rho > 0 and up.holm_p < 0.05 and up.verdict == stats.INCREASING
    falling = {name: (h, -v) for name, (h, v) in rising.items()}
    assert analyse(falling, "h20").trends[0].verdict == stats.DECREASING
    (none,) = analyse(flat, "h20").trends
    assert none.p > 0.05 and none.verdict == stats.NO_TREND


def test_spearman_of_a_monotone_hand_case_is_one():
    d = stats.trend([1, 2, 3, 4, 5], [0.1, 0.5, 0.6, 3.0, 9.0])
    assert d["rho"] == pytest.approx(1.0) and d["p"] < 0.05


def test_trend_is_tested_within_slices_of_the_other_factor():
    rng = np.random.default_rng(9)
    runs, conditions = [], {}
    for cells in (5, 10):
        for h in LEVELS:
            name = f"h{h}-c{cells}"
            conditions[name] = {HIDDEN: h, "sensor.cells": cells}
            # Rising with hidden at 5 cells, flat at 10: pooled, the trend would blur.
            for seed in range(10):
                v = (h / 100 if cells == 5 else 0.0) + rng.normal(0, 0.3)
                runs.append({"condition": name, HIDDEN: h, "sensor.cells": cells, "seed": seed, "trials": 1,
                             "m": v})
    exp = stats.experiment(runs, {HIDDEN: LEVELS, "sensor.cells": [5, 10]}, conditions, "h20-c5")
    assert stats.ordered_factors(exp) == [HIDDEN]              # two levels of sensor.cells: no trend test
    trends = {t.fixed: t for t in stats.trends(exp)}
    assert set(trends) == {(("sensor.cells", 5),), (("sensor.cells", 10),)}
    assert trends[(("sensor.cells", 5),)].verdict == stats.INCREASING
    assert trends[(("sensor.cells", 10),)].verdict == stats.NO_TREND


def test_non_numeric_levels_get_no_trend_test():
    groups = {"ts": ("ts", [1.0, 2.0, 3.0]), "td": ("td", [2.0, 3.0, 4.0]), "mc": ("mc", [3.0, 4.0, 5.0])}
    assert analyse(groups, "ts").trends == []


# ---- input --------------------------------------------------------------------------------------------

def test_rows_are_sorted_and_metrics_found_in_order():
    runs = make_runs({"control": (20, [1.0, 2.0]), "big": (40, [3.0, 4.0])})
    for run in runs:
        run.update(folder="runs/x", other=None if run["seed"] else 1)
    random.Random(0).shuffle(runs)
    exp = stats.experiment(runs, {HIDDEN: [20, 40]}, {"control": {HIDDEN: 20}, "big": {HIDDEN: 40}}, "control")
    assert exp.metrics == ("m", "other")                       # 'folder' holds no numbers; None is NaN
    assert [(r["condition"], r["seed"]) for r in exp.runs] == [("control", 0), ("control", 1), ("big", 0),
                                                               ("big", 1)]
    assert exp.values("big", 1000, "m").tolist() == [3.0, 4.0]
    assert np.isnan(exp.values("control", 1000, "other")).tolist() == [False, True]


def _bad(mutate, message):
    runs = make_runs({"control": (20, [1.0, 2.0]), "big": (40, [3.0, 4.0])})
    plan = dict(factors={HIDDEN: [20, 40]}, conditions={"control": {HIDDEN: 20}, "big": {HIDDEN: 40}},
                control="control")
    mutate(runs, plan)
    with pytest.raises(HandreachError, match=message) as err:
        stats.experiment(runs, **plan)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("mutate, message", [
    (lambda runs, plan: plan.update(control="nope"), r"control 'nope' is not a condition; allowed: control, big"),
    (lambda runs, plan: runs.append(dict(runs[0])), r"\('control', seed 0, trials 1000\) appears twice"),
    (lambda runs, plan: runs[0].update(condition="ghost"), r"'ghost'.*condition is not in the plan"),
    (lambda runs, plan: runs[0].update(seed=1.5), r"seed must be a non-negative integer, got 1.5"),
    (lambda runs, plan: runs[0].update(seed=True), r"seed must be a non-negative integer, got True"),
    (lambda runs, plan: runs[0].update(trials="many"), r"trials must be a non-negative integer"),
    (lambda runs, plan: runs[0].pop(HIDDEN), r"no column for factor 'learner.hidden'"),
    (lambda runs, plan: runs[0].update({HIDDEN: 80}), r"learner.hidden = 80, but condition 'control' sets 20"),
    (lambda runs, plan: runs[0].update(m="high"), r"metric 'm': every value must be a number or NaN, got 'high'"),
    (lambda runs, plan: plan["factors"].update({"sensor.cells": []}), r"factor 'sensor.cells': no levels"),
    (lambda runs, plan: runs.clear(), r"no finished runs"),
])
def test_bad_input_is_a_one_line_error_naming_the_culprit(mutate, message):
    _bad(mutate, message)


# ---- learning curves ----------------------------------------------------------------------------------

def test_curve_bands_hand_case():
    x = np.array([100, 200, 300])
    curves = {("c", 0): {"trial_end": x, "success": np.array([0.1, 0.5, 1.0])},
              ("c", 1): {"trial_end": x, "success": np.array([0.3, 0.5, 1.0])},
              ("c", 2): {"trial_end": np.array([100, 200, 300, 400]), "success": np.array([0.2, 0.5, 1.0, 1.0])}}
    exp = stats.experiment(make_runs({"c": (20, [1.0, 2.0, 3.0])}), {HIDDEN: [20]}, {"c": {HIDDEN: 20}}, "c")
    band = stats.curve_bands(curves, exp)["c"]
    assert band["x"].tolist() == [100, 200, 300] and band["n"] == 3         # the points every seed has
    mean, low, high = band["success"]
    np.testing.assert_allclose(mean, [0.2, 0.5, 1.0])
    assert 0.1 <= low[0] < 0.2 < high[0] <= 0.3                             # within the seeds' range
    assert (low[1:], high[1:]) == (pytest.approx([0.5, 1.0]), pytest.approx([0.5, 1.0]))  # no spread


def test_bad_curves_are_one_line_errors():
    exp = stats.experiment(make_runs({"c": (20, [1.0, 2.0])}), {HIDDEN: [20]}, {"c": {HIDDEN: 20}}, "c")
    with pytest.raises(HandreachError, match=r"learning curve \('ghost', 0\)"):
        stats.curve_bands({("ghost", 0): {"trial_end": np.arange(3)}}, exp)
    with pytest.raises(HandreachError, match=r"\('c', seed 0\): no column 'trial_end'; columns: success"):
        stats.curve_bands({("c", 0): {"success": np.arange(3)}}, exp)
    with pytest.raises(HandreachError, match=r"\('c', seed 0\): column 'success' has 2 values, 'trial_end' 3"):
        stats.curve_bands({("c", 0): {"trial_end": np.arange(3), "success": np.arange(2)}}, exp)
