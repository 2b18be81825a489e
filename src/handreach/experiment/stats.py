"""Statistics of an experiment: the training seed is the unit.

The reaches within one run share one network, so they are not independent
samples of the condition; each run contributes one number per metric (its
evaluation summary) and the statistics below are over those numbers, one per
seed. Everything comes from ``scipy.stats`` (and Holm's step-down from
``statsmodels``); nothing here is a hand-written test.

Input (``experiment``): the finished runs as rows (``condition``, one column per
factor named by its config key, ``seed``, ``trials`` = the evaluation point
along training, then one number per metric), the factors with their levels in
plan order, the conditions and the control's name. A metric is every column
that is not one of those and holds numbers (``None``/NaN where undefined, e.g.
the mean time of a run with no successful reach); columns that hold only
non-numbers (e.g. a folder name) are not metrics and are left out.

Per (condition, trials, metric) (``describe``): n seeds with a finite value,
mean, SD (n − 1) and a 95 % bootstrap confidence interval of the mean.

Against the control at the same trials (``compare``): the difference of means
with its 95 % two-sample bootstrap CI (the two groups resampled apart), Welch's
t-test (``ttest_ind(equal_var=False)``) and the Mann–Whitney U test
(two-sided). The family for Holm's correction is one metric's comparisons
(every condition against the control at every evaluation point): each metric
answers its own question, so adding a metric to a plan does not blunt the
others; Holm adjusts the Welch p-values and the verdict is "differs" when the
adjusted p < 0.05. The Mann–Whitney p is shown unadjusted, as a check that does
not assume normal means. "No difference detected" is not "no effect": for a
metric given a margin (``margins``, the largest difference that would not
matter), a comparison that does not differ and whose 95 % CI of the difference
lies inside ±margin reads "equivalent within ±margin" (the confidence-interval
form of two one-sided tests; not Holm-adjusted).

Along training (``training_comparisons``), when the runs were evaluated at
several points: each point against the one before it, within each condition
and paired by seed (the same run resumed, so not independent groups): the mean
of the per-seed changes with its 95 % bootstrap CI, the paired t-test
(``ttest_rel``) and the Wilcoxon signed-rank test; Holm's correction of the
paired-t p-values over one metric's such comparisons; verdict "changed" when the adjusted p < 0.05.

Ordered factors (``trends``): for a factor whose levels are all numbers (at
least 3 of them), Spearman's rank correlation of the per-run metric against the
level, within each slice where the other factors are fixed (so a second factor
cannot confound it), Holm-corrected over one metric's trend tests.

Bootstrap: BCa (bias-corrected and accelerated; scipy's default), 9,999
resamples. BCa rather than percentile because the metrics are bounded and
skewed (success rates piling up at 1, fractions near 0), and BCa corrects both
the bias and the skewness of the bootstrap distribution of the mean
(second-order accurate, Efron & Tibshirani 1993, ch. 14), while the percentile
interval does neither. Like every bootstrap interval it is somewhat narrow for
small n: with 10 normal seeds its half-width is about 0.82 of the t interval's
(√(9/10) · 1.96 / 2.26). Each interval's random stream is seeded from a fixed
number and the interval's own name (condition, trials, metric), so the same
runs give the same intervals and one interval does not change when a condition
is added. An interval is NaN, with a note, when fewer than 2 seeds have a value or
when they are all equal (nothing to resample; BCa is undefined there).
"""
from __future__ import annotations

import math
import numbers
import warnings
import zlib
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import stats as sps

from ..errors import HandreachError

CONFIDENCE = 0.95          # level of every confidence interval
ALPHA = 0.05               # family-wise error rate of the Holm-corrected verdicts
N_RESAMPLES = 9999         # bootstrap resamples per interval
CURVE_RESAMPLES = 999      # per point of a learning-curve band: drawn, not read off (a tenth of the cost)
BOOTSTRAP_METHOD = "BCa"   # see the module docstring
BOOTSTRAP_SEED = 90210     # fixed root of every bootstrap's random stream
MIN_TREND_LEVELS = 3       # distinct numeric levels a factor needs for a trend test

RESERVED = ("condition", "seed", "trials")   # row columns that are never metrics

DIFFERS = "differs"
NO_DIFFERENCE = "no difference detected"
EQUIVALENT = "equivalent within ±{margin:g}"   # with a margin: the CI of the difference lies inside ±margin
CHANGED = "changed"
NO_CHANGE = "no change detected"
NOT_TESTED = "not tested"
ALL_EQUAL = "all seeds equal: no CI"   # the note of a group with no spread
INCREASING = "increasing"
DECREASING = "decreasing"
NO_TREND = "no trend detected"


@dataclass(frozen=True)
class Experiment:
    """Validated runs of one experiment; ``runs`` sorted by plan order of conditions, seed, trials."""
    factors: dict          # config key -> levels in plan order
    conditions: dict       # name -> {config key: level}, plan order (keys that are not factors: its settings)
    control: str
    metrics: tuple         # metric names, in the order they first appear in the rows
    trials_points: tuple   # evaluation points (trials), ascending
    runs: tuple            # dicts; metric values as float (NaN where undefined)

    def __post_init__(self):
        index = {}
        for r in self.runs:
            index.setdefault((r["condition"], r["trials"]), []).append(r)
        object.__setattr__(self, "_index", index)

    def rows(self, condition, trials) -> list:
        """The runs of one condition at one evaluation point, in seed order."""
        return self._index.get((condition, trials), [])

    def levels(self, condition) -> list:
        """The condition's factor levels (factor order), as its runs have them; the plan's where it has none."""
        row = next((r for r in self.runs if r["condition"] == condition), self.conditions[condition])
        return [row.get(k) for k in self.factors]

    def values(self, condition, trials, metric) -> np.ndarray:
        """The per-seed values (seed order), NaN included."""
        return np.array([r[metric] for r in self.rows(condition, trials)], dtype=float)


@dataclass(frozen=True)
class Summary:
    condition: str
    trials: int
    metric: str
    n: int              # seeds with a finite value
    n_missing: int      # seeds whose value is NaN (undefined)
    mean: float
    sd: float
    ci_low: float
    ci_high: float
    note: str = ""


@dataclass(frozen=True)
class Comparison:
    metric: str
    condition: str
    control: str
    trials: int
    n: int
    n_control: int
    mean: float
    mean_control: float
    difference: float   # mean - mean_control
    ci_low: float
    ci_high: float
    welch_p: float
    mwu_p: float
    holm_p: float = math.nan
    verdict: str = NOT_TESTED
    note: str = ""
    margin: float = math.nan   # the equivalence margin of the metric, NaN where none was given


@dataclass(frozen=True)
class TrainingComparison:
    metric: str
    condition: str
    trials_from: int
    trials_to: int
    n: int              # seeds with a value at both points
    mean_from: float
    mean_to: float
    change: float       # mean over seeds of (value at trials_to - value at trials_from)
    ci_low: float
    ci_high: float
    paired_t_p: float
    wilcoxon_p: float
    holm_p: float = math.nan
    verdict: str = NOT_TESTED
    note: str = ""


@dataclass(frozen=True)
class Trend:
    factor: str
    fixed: tuple        # ((other factor key, level), ...) that hold in this slice
    trials: int
    metric: str
    n: int              # runs with a finite value
    n_levels: int       # distinct levels among them
    rho: float          # Spearman's rank correlation of the metric with the level
    p: float
    holm_p: float = math.nan
    verdict: str = NOT_TESTED
    note: str = ""


@dataclass(frozen=True)
class Results:
    experiment: Experiment
    summaries: list = field(default_factory=list)
    comparisons: list = field(default_factory=list)
    training: list = field(default_factory=list)
    trends: list = field(default_factory=list)


# ---- input --------------------------------------------------------------------------------------

def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _is_missing(v) -> bool:
    return v is None or (_is_number(v) and math.isnan(float(v)))


def experiment(runs, factors, conditions, control) -> Experiment:
    """Check the runs against the plan and collect them; a one-line HandreachError names any culprit."""
    factors = {str(k): list(v) for k, v in dict(factors).items()}
    conditions = {str(k): dict(v) for k, v in dict(conditions).items()}
    for key, levels in factors.items():
        if key in RESERVED:
            raise HandreachError(f"factor {key!r}: the name is reserved for a run column; "
                                 f"a factor is a config key such as learner.hidden")
        if not levels:
            raise HandreachError(f"factor {key!r}: no levels; give at least one")
    if not conditions:
        raise HandreachError("no conditions: the plan needs at least one")
    if control not in conditions:
        raise HandreachError(f"control {control!r} is not a condition; allowed: {', '.join(conditions)}")
    runs = list(runs)
    if not runs:
        raise HandreachError("no finished runs to summarise")
    metrics = _metric_columns(runs, factors)
    order = {name: i for i, name in enumerate(conditions)}
    clean = []
    for i, run in enumerate(runs):
        where = f"run {i} ({run.get('condition')!r}, seed {run.get('seed')!r}, trials {run.get('trials')!r})"
        if run.get("condition") not in conditions:
            raise HandreachError(f"{where}: condition is not in the plan; allowed: {', '.join(conditions)}")
        for column in ("seed", "trials"):
            v = run.get(column)
            if not isinstance(v, numbers.Integral) or isinstance(v, (bool, np.bool_)) or v < 0:
                raise HandreachError(f"{where}: {column} must be a non-negative integer, got {v!r}")
        for key in factors:
            if key not in run:
                raise HandreachError(f"{where}: no column for factor {key!r}")
            wanted = conditions[run["condition"]].get(key, run[key])
            if run[key] != wanted:
                raise HandreachError(f"{where}: {key} = {run[key]!r}, but condition {run['condition']!r} "
                                     f"sets {wanted!r}")
        row = {"condition": run["condition"], **{k: run[k] for k in factors},
               "seed": int(run["seed"]), "trials": int(run["trials"])}
        for m in metrics:
            v = run.get(m)
            row[m] = math.nan if _is_missing(v) else float(v)
        clean.append(row)
    clean.sort(key=lambda r: (order[r["condition"]], r["seed"], r["trials"]))
    for a, b in zip(clean, clean[1:]):
        if (a["condition"], a["seed"], a["trials"]) == (b["condition"], b["seed"], b["trials"]):
            raise HandreachError(f"run ({a['condition']!r}, seed {a['seed']}, trials {a['trials']}) appears twice; "
                                 f"each run and evaluation point must be counted once")
    return Experiment(factors=factors, conditions=conditions, control=control, metrics=tuple(metrics),
                      trials_points=tuple(sorted({r["trials"] for r in clean})), runs=tuple(clean))


def _metric_columns(runs, factors):
    """Every column besides the reserved and factor ones that holds numbers, in order of first appearance."""
    columns = {}
    for run in runs:
        if not isinstance(run, dict):
            raise HandreachError(f"a run must be a dict of columns, got {type(run).__name__}")
        columns.update(dict.fromkeys(k for k in run if k not in RESERVED and k not in factors))
    metrics = []
    for key in columns:
        present = [run[key] for run in runs if key in run and run[key] is not None]
        numeric = [_is_number(v) for v in present]
        if present and not any(numeric):
            continue                      # not a metric: e.g. a folder name
        if not all(numeric):
            bad = next(v for v, ok in zip(present, numeric) if not ok)
            raise HandreachError(f"metric {key!r}: every value must be a number or NaN, got {bad!r}")
        metrics.append(key)
    return metrics


# ---- one group, two groups -----------------------------------------------------------------------

def _rng(*name):
    """The random stream of one interval: a fixed root and a stable hash of the interval's name."""
    return np.random.default_rng([BOOTSTRAP_SEED, zlib.crc32(repr(name).encode("utf-8"))])


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def _difference_of_means(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def _bootstrap(samples, statistic, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = sps.bootstrap(samples, statistic, vectorized=True, n_resamples=N_RESAMPLES,
                               confidence_level=CONFIDENCE, method=BOOTSTRAP_METHOD, random_state=_rng(*name))
    ci = result.confidence_interval
    return float(ci.low), float(ci.high)


def _group_mean(x) -> float:
    """np.mean, but exactly the value when all agree (np.mean of three 0.95 is 0.9500000000000001)."""
    return float(x[0]) if np.all(x == x[0]) else float(np.mean(x))


def _finite(values):
    x = np.asarray(values, dtype=float)
    return x[np.isfinite(x)]


def describe(values, name=()) -> dict:
    """n, n_missing, mean, sd and the 95 % bootstrap CI of the mean of one group (NaN values left out).

    ``name`` labels the group's random stream (see the module docstring)."""
    all_values = np.asarray(values, dtype=float)
    x = _finite(all_values)
    out = dict(n=int(x.size), n_missing=int(all_values.size - x.size), mean=math.nan, sd=math.nan,
               ci_low=math.nan, ci_high=math.nan, note="")
    if x.size == 0:
        out["note"] = "no seed has a value"
        return out
    out["mean"] = _group_mean(x)
    if x.size < 2:
        out["note"] = "one seed: no SD or CI"
        return out
    if np.all(x == x[0]):
        out["sd"] = 0.0           # exactly: np.std of three 0.95 is 1.4e-16
        out["note"] = ALL_EQUAL
        return out
    out["sd"] = float(np.std(x, ddof=1))
    out["ci_low"], out["ci_high"] = _bootstrap((x,), _mean, name)
    if math.isnan(out["ci_low"]):
        out["note"] = "bootstrap CI undefined"
    return out


def compare(values, control_values, name=()) -> dict:
    """One group against the control: difference of means, its 95 % bootstrap CI, Welch and Mann–Whitney p."""
    x, y = _finite(values), _finite(control_values)
    out = dict(n=int(x.size), n_control=int(y.size), mean=math.nan, mean_control=math.nan, difference=math.nan,
               ci_low=math.nan, ci_high=math.nan, welch_p=math.nan, mwu_p=math.nan, note="")
    if x.size:
        out["mean"] = _group_mean(x)
    if y.size:
        out["mean_control"] = _group_mean(y)
    out["difference"] = out["mean"] - out["mean_control"]
    if x.size < 2 or y.size < 2:
        out["note"] = "fewer than 2 seeds with a value in a group: not tested"
        return out
    constant_x, constant_y = np.all(x == x[0]), np.all(y == y[0])
    if constant_x and constant_y:
        if x[0] == y[0]:
            out["note"] = "every seed of both groups has the same value: not tested"
            return out
        out["note"] = "no spread in either group: no CI, Welch p degenerate"
    else:
        out["ci_low"], out["ci_high"] = _bootstrap((x, y), _difference_of_means, name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out["welch_p"] = float(sps.ttest_ind(x, y, equal_var=False).pvalue)
        out["mwu_p"] = float(sps.mannwhitneyu(x, y, alternative="two-sided").pvalue)
    return out


def compare_paired(before, after, name=()) -> dict:
    """The same seeds at two points: mean change, its 95 % bootstrap CI, paired t and Wilcoxon signed-rank p.

    Pairs where either value is NaN are left out."""
    before, after = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    both = np.isfinite(before) & np.isfinite(after)
    before, after = before[both], after[both]
    change = after - before
    out = dict(n=int(change.size), mean_from=math.nan, mean_to=math.nan, change=math.nan, ci_low=math.nan,
               ci_high=math.nan, paired_t_p=math.nan, wilcoxon_p=math.nan, note="")
    if change.size == 0:
        out["note"] = "no seed with a value at both points: not tested"
        return out
    out["mean_from"], out["mean_to"] = float(np.mean(before)), float(np.mean(after))
    out["change"] = float(np.mean(change))
    if change.size < 2:
        out["note"] = "one seed with a value at both points: not tested"
        return out
    if np.all(change == change[0]):
        if change[0] == 0:
            out["note"] = "no seed changed: not tested"
            return out
        out["note"] = "every seed changed by the same amount: no CI, paired t degenerate"
    else:
        out["ci_low"], out["ci_high"] = _bootstrap((change,), _mean, name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out["paired_t_p"] = float(sps.ttest_rel(after, before).pvalue)
        out["wilcoxon_p"] = float(sps.wilcoxon(change).pvalue)
    return out


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjustment of a family of p-values; NaN (untested) entries stay NaN and are not counted."""
    try:
        from statsmodels.stats.multitest import multipletests
    except ImportError:
        raise HandreachError("Holm's correction needs statsmodels: pip install statsmodels") from None
    p = np.asarray(pvalues, dtype=float)
    adjusted = np.full(p.shape, math.nan)
    tested = np.isfinite(p)
    if tested.any():
        adjusted[tested] = multipletests(p[tested], alpha=ALPHA, method="holm")[1]
    return adjusted


def holm_per_metric(items, p_field: str) -> list:
    """Holm-adjusted ``p_field`` of each item, each metric's items one family."""
    adjusted = [math.nan] * len(items)
    for metric in dict.fromkeys(item.metric for item in items):
        where = [i for i, item in enumerate(items) if item.metric == metric]
        for i, value in zip(where, holm([getattr(items[i], p_field) for i in where])):
            adjusted[i] = float(value)
    return adjusted


def trend(levels, values) -> dict:
    """Spearman's rank correlation of per-run values with their numeric factor levels (NaN values left out)."""
    levels, values = np.asarray(levels, dtype=float), np.asarray(values, dtype=float)
    keep = np.isfinite(values)
    levels, values = levels[keep], values[keep]
    n_levels = int(np.unique(levels).size)
    out = dict(n=int(values.size), n_levels=n_levels, rho=math.nan, p=math.nan, note="")
    if n_levels < MIN_TREND_LEVELS:
        out["note"] = f"values at fewer than {MIN_TREND_LEVELS} levels: not tested"
    elif np.all(values == values[0]):
        out["note"] = "every run has the same value: not tested"
    else:
        result = sps.spearmanr(levels, values)
        out["rho"], out["p"] = float(result.statistic), float(result.pvalue)
    return out


# ---- the whole experiment --------------------------------------------------------------------------

def analyse(exp: Experiment, margins=None) -> Results:
    """Every statistic of the experiment; ``margins``: {metric: equivalence margin} (see ``comparisons``)."""
    return Results(experiment=exp, summaries=summaries(exp), comparisons=comparisons(exp, margins),
                   training=training_comparisons(exp), trends=trends(exp))


def check_margins(exp: Experiment, margins) -> dict:
    """{metric: margin > 0}; a one-line error for an unknown metric or a margin that is not a positive number."""
    out = {}
    for metric, margin in dict(margins or {}).items():
        if metric not in exp.metrics:
            raise HandreachError(f"margin for {metric!r}: not a metric of these runs; metrics: "
                                 f"{', '.join(exp.metrics)}")
        if not _is_number(margin) or not (0 < float(margin) < math.inf):
            raise HandreachError(f"margin for {metric!r}: must be a positive number, got {margin!r}")
        out[metric] = float(margin)
    return out


def summaries(exp: Experiment) -> list[Summary]:
    """Per condition (plan order), evaluation point and metric."""
    out = []
    for condition in exp.conditions:
        for trials in exp.trials_points:
            if not exp.rows(condition, trials):
                continue
            for metric in exp.metrics:
                d = describe(exp.values(condition, trials, metric), name=("mean", condition, trials, metric))
                out.append(Summary(condition=condition, trials=trials, metric=metric, **d))
    return out


def comparisons(exp: Experiment, margins=None) -> list[Comparison]:
    """Every condition but the control against the control at the same evaluation point; Holm per metric.

    ``margins``: {metric: margin}: where given, a comparison that does not differ and whose CI of the
    difference lies inside ±margin reads "equivalent within ±margin"."""
    margins = check_margins(exp, margins)
    raw = []
    for metric in exp.metrics:
        for condition in exp.conditions:
            if condition == exp.control:
                continue
            for trials in exp.trials_points:
                if not exp.rows(condition, trials):
                    continue
                d = compare(exp.values(condition, trials, metric), exp.values(exp.control, trials, metric),
                            name=("difference", condition, exp.control, trials, metric))
                if not exp.rows(exp.control, trials):
                    d["note"] = f"the control has no run at {trials} trials: not tested"
                raw.append(Comparison(metric=metric, condition=condition, control=exp.control, trials=trials,
                                      margin=margins.get(metric, math.nan), **d))
    adjusted = holm_per_metric(raw, "welch_p")
    return [_equivalence(_with_verdict(c, p, DIFFERS, DIFFERS, NO_DIFFERENCE)) for c, p in zip(raw, adjusted)]


def _equivalence(c: Comparison) -> Comparison:
    if c.verdict == NO_DIFFERENCE and -c.margin < c.ci_low and c.ci_high < c.margin:   # False for NaN
        return replace(c, verdict=EQUIVALENT.format(margin=c.margin))
    return c


def training_comparisons(exp: Experiment) -> list[TrainingComparison]:
    """Each evaluation point of a condition against the one before it, paired by seed; Holm per metric."""
    raw = []
    for metric in exp.metrics:
        for condition in exp.conditions:
            points = [t for t in exp.trials_points if exp.rows(condition, t)]
            for before, after in zip(points, points[1:]):
                by_seed = [{r["seed"]: r[metric] for r in exp.rows(condition, t)} for t in (before, after)]
                seeds = sorted(set(by_seed[0]) & set(by_seed[1]))
                d = compare_paired([by_seed[0][s] for s in seeds], [by_seed[1][s] for s in seeds],
                                   name=("training", condition, before, after, metric))
                raw.append(TrainingComparison(metric=metric, condition=condition, trials_from=before,
                                              trials_to=after, **d))
    adjusted = holm_per_metric(raw, "paired_t_p")
    return [_with_verdict(c, p, CHANGED, CHANGED, NO_CHANGE) for c, p in zip(raw, adjusted)]


def ordered_factors(exp: Experiment) -> list[str]:
    """Factors whose levels are all numbers, at least MIN_TREND_LEVELS distinct ones."""
    return [key for key, levels in exp.factors.items()
            if all(_is_number(v) for v in levels) and len(set(levels)) >= MIN_TREND_LEVELS]


def slices(exp: Experiment, factor: str) -> dict:
    """Conditions grouped by the levels of every other factor: {((key, level), ...): [condition, ...]}."""
    others = [k for k in exp.factors if k != factor]
    groups = {}
    for name in exp.conditions:
        if any(r["condition"] == name for r in exp.runs):
            levels = dict(zip(exp.factors, exp.levels(name)))
            groups.setdefault(tuple((k, levels[k]) for k in others), []).append(name)
    return groups


def trends(exp: Experiment) -> list[Trend]:
    """Spearman trend of every metric over each ordered factor, within each slice; Holm per metric."""
    raw = []
    for factor in ordered_factors(exp):
        for fixed, names in slices(exp, factor).items():
            for trials in exp.trials_points:
                rows = [r for name in names for r in exp.rows(name, trials)]
                if len({r[factor] for r in rows}) < MIN_TREND_LEVELS:
                    continue
                for metric in exp.metrics:
                    d = trend([r[factor] for r in rows], [r[metric] for r in rows])
                    raw.append(Trend(factor=factor, fixed=fixed, trials=trials, metric=metric, **d))
    adjusted = holm_per_metric(raw, "p")
    return [_with_verdict(t, p, INCREASING, DECREASING, NO_TREND, sign=t.rho) for t, p in zip(raw, adjusted)]


def _with_verdict(item, holm_p, positive, negative, none, sign=1.0):
    if math.isnan(holm_p):
        return replace(item, holm_p=math.nan, verdict=NOT_TESTED)
    verdict = (positive if sign > 0 else negative) if holm_p < ALPHA else none
    return replace(item, holm_p=float(holm_p), verdict=verdict)


# ---- learning curves ---------------------------------------------------------------------------------

def curve_bands(curves, exp: Experiment, x="trial_end", columns=None) -> dict:
    """Per condition and curve column: the mean over seeds and its 95 % bootstrap CI at each point.

    ``curves``: {(condition, seed): {column: array}}; ``columns``: the ones wanted (default: every
    column all seeds have). Seeds are aligned on the ``x`` values they all have. Returns
    {condition: {"x": array, "n": seeds, column: (mean, low, high)}}; where every seed has the same
    value the band is that value (no spread to resample)."""
    for key in curves:
        if not (isinstance(key, tuple) and len(key) == 2 and key[0] in exp.conditions):
            raise HandreachError(f"learning curve {key!r}: expected (condition, seed) with a condition of the "
                                 f"plan; conditions: {', '.join(exp.conditions)}")
    out = {}
    for condition in exp.conditions:
        seeds = sorted(seed for (name, seed) in curves if name == condition)
        if not seeds:
            continue
        tables = [curves[(condition, seed)] for seed in seeds]
        for seed, table in zip(seeds, tables):
            if x not in table:
                raise HandreachError(f"learning curve of ({condition!r}, seed {seed}): no column {x!r}; "
                                     f"columns: {', '.join(table)}")
            uneven = [c for c in table if len(table[c]) != len(table[x])]
            if uneven:
                raise HandreachError(f"learning curve of ({condition!r}, seed {seed}): column {uneven[0]!r} has "
                                     f"{len(table[uneven[0]])} values, {x!r} {len(table[x])}")
        common = tables[0][x]
        for table in tables[1:]:
            common = np.intersect1d(common, table[x])
        common = np.asarray(common)
        present = [c for c in tables[0] if c != x and all(c in t for t in tables)]
        wanted = [c for c in present if columns is None or c in columns]
        band = {"x": common, "n": len(seeds)}
        for column in wanted:
            stack = np.array([np.asarray(t[column], dtype=float)[np.searchsorted(np.asarray(t[x]), common)]
                              for t in tables])
            mean = np.mean(stack, axis=0)
            low, high = mean.copy(), mean.copy()
            spread = np.ptp(stack, axis=0) > 0
            if len(seeds) >= 2 and spread.any():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    ci = sps.bootstrap((stack[:, spread],), _mean, axis=0, vectorized=True,
                                       n_resamples=CURVE_RESAMPLES, confidence_level=CONFIDENCE,
                                       method=BOOTSTRAP_METHOD,
                                       random_state=_rng("curve", condition, column)).confidence_interval
                low[spread], high[spread] = ci.low, ci.high
            band[column] = (mean, low, high)
        out[condition] = band
    return out
