"""The tables of an experiment, as text: CSV for programs, markdown for people.

Files (``table_files``; written by ``write_outputs`` in ``experiment.report``):
  runs.csv         one row per run and evaluation point: condition, one column per factor (named by its
                   config key), seed, trials, every metric. Rows in plan order of the conditions, then
                   seed, then trials; floats written with ``repr`` (shortest round-trip form, ``nan``
                   where undefined), so the same runs give the same bytes whatever order they finished in.
  summary.csv      per condition and evaluation point: its settings (named conditions: the keys they set
                   that are not factors, as 'key = value, ...'), the factor levels, trials, n_seeds, and for
                   every metric M the columns M.n (seeds with a value), M.mean, M.sd, M.ci95_low, M.ci95_high.
  summary.md       per evaluation point a table: a column per condition, a row per metric, each cell
                   "mean [95 % CI]" (or why it has no CI).
  comparisons.csv  every condition against the control, per metric and evaluation point.
  training.csv     along training: each evaluation point against the one before, per condition, paired by seed.
  trends.csv       the trend tests of the ordered factors.
  comparisons.md   all three, each with its method in a paragraph on top.

The statistics are ``experiment.stats``; this module only lays them out. Markdown comes from
"blocks" (``handreach.outputs.report``'s format), the same blocks the HTML report shows.
"""
from __future__ import annotations

import csv
import io
import math
import numbers

from . import stats

RUNS_CSV = "runs.csv"
SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
COMPARISONS_CSV = "comparisons.csv"
TRAINING_CSV = "training.csv"
TRENDS_CSV = "trends.csv"
COMPARISONS_MD = "comparisons.md"

SUMMARY_STATISTICS = ("n", "mean", "sd", "ci95_low", "ci95_high")   # column M.<name> per metric M


# ---- cells ------------------------------------------------------------------------------------------

def csv_cell(v) -> str:
    """Exact text of one value: floats by repr (round-trips), booleans as in TOML, None empty."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        return repr(float(v))
    return str(v)


def level_text(v) -> str:
    """A factor level as people read it (and as the plan's TOML writes it)."""
    return csv_cell(v) if isinstance(v, (bool, numbers.Real)) else str(v)


def number_text(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.{digits}g}"


def p_text(p) -> str:
    if p is None or math.isnan(p):
        return "—"
    return f"{p:.1e}" if p < 1e-4 else f"{p:.2g}"


def interval_text(mean, low, high) -> str:
    if math.isnan(low):
        return number_text(mean)
    return f"{number_text(mean)} [{number_text(low)}, {number_text(high)}]"


def _csv(header, rows) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[csv_cell(v) for v in row] for row in rows])
    return buffer.getvalue()


def _fixed_text(fixed) -> str:
    return ", ".join(f"{k} = {level_text(v)}" for k, v in fixed) or "—"


# ---- runs.csv, summary ------------------------------------------------------------------------------

def runs_csv(exp: stats.Experiment) -> str:
    header = ["condition", *exp.factors, "seed", "trials", *exp.metrics]
    return _csv(header, [[r[c] for c in header] for r in exp.runs])


def _cells(results: stats.Results):
    """[(condition, trials, {metric: Summary})] in plan order, then trials."""
    cells = {}
    for s in results.summaries:
        cells.setdefault((s.condition, s.trials), {})[s.metric] = s
    return [(condition, trials, by_metric) for (condition, trials), by_metric in cells.items()]


def settings_text(exp, condition) -> str:
    """The settings of a named condition besides the factors: 'key = value, ...' ('' for none)."""
    return ", ".join(f"{k} = {level_text(v)}" for k, v in exp.conditions[condition].items() if k not in exp.factors)


def _has_settings(exp) -> bool:
    return any(settings_text(exp, c) for c in exp.conditions)


def summary_csv(results: stats.Results) -> str:
    exp = results.experiment
    settings = ["settings"] if _has_settings(exp) else []
    header = ["condition", *settings, *exp.factors, "trials", "n_seeds"]
    header += [f"{m}.{s}" for m in exp.metrics for s in SUMMARY_STATISTICS]
    rows = []
    for condition, trials, by_metric in _cells(results):
        row = [condition, *([settings_text(exp, condition)] if settings else []), *exp.levels(condition), trials,
               len(exp.rows(condition, trials))]
        for m in exp.metrics:
            s = by_metric[m]
            row += [s.n, s.mean, s.sd, s.ci_low, s.ci_high]
        rows.append(row)
    return _csv(header, rows)


def summary_cell(s: stats.Summary) -> str:
    """'mean [low, high]', or the mean with the reason it has no CI (one seed: the value alone); '(n = k)'
    when seeds lack a value."""
    if s.n == 0:
        return "— (n = 0)"
    if s.n == 1:   # one seed has no CI; "(n = 1)" only where other seeds lack the value
        return number_text(s.mean) + (" (n = 1)" if s.n_missing else "")
    if math.isnan(s.ci_low):
        reason = f"all {s.n} equal" if s.note == stats.ALL_EQUAL else "no CI"
        return f"{number_text(s.mean)} ({reason})"
    return interval_text(s.mean, s.ci_low, s.ci_high) + (f" (n = {s.n})" if s.n_missing else "")


def summary_tables(results: stats.Results) -> list:
    """[(trials, header, rows)]: per evaluation point one table of strings, a column per condition (plan
    order) and a row per metric, each cell mean [95 % CI]; rows on top give the seeds, the factor levels
    and the settings of named conditions."""
    exp = results.experiment
    cells = {(s.condition, s.trials, s.metric): s for s in results.summaries}
    tables = []
    for trials in exp.trials_points:
        names = [c for c in exp.conditions if exp.rows(c, trials)]
        header = ["metric", *[c + (" (control)" if c == exp.control else "") for c in names]]
        rows = [["seeds", *[str(len(exp.rows(c, trials))) for c in names]]]
        for i, key in enumerate(exp.factors):
            rows.append([key, *[level_text(exp.levels(c)[i]) for c in names]])
        if _has_settings(exp):
            rows.append(["settings", *[settings_text(exp, c) or "—" for c in names]])
        rows += [[m, *[summary_cell(cells[(c, trials, m)]) for c in names]] for m in exp.metrics]
        tables.append((trials, header, rows))
    return tables


def method_text(results: stats.Results) -> str:
    fewest = min((s.n for s in results.summaries if not math.isnan(s.ci_low)), default=math.inf)
    return (f"Statistics over training seeds (one value per run). Each cell: the mean and its "
            f"{100 * stats.CONFIDENCE:.0f} % {stats.BOOTSTRAP_METHOD} bootstrap CI ({stats.N_RESAMPLES:,} "
            f"resamples, scipy.stats.bootstrap, a fixed random stream per cell; SDs in `{SUMMARY_CSV}`). "
            f"\"(n = k)\": only k seeds have a value (e.g. no mean time without a successful reach); "
            f"a condition of one seed gives its value alone, with no CI; "
            f"\"(all k equal)\": no spread to resample, so no CI."
            + (f" With as few as {fewest} seeds a bootstrap interval is too narrow (it cannot see beyond the "
               f"spread of the few values): read it with the p-values of the comparisons." if fewest < 10 else ""))


def summary_blocks(results: stats.Results, heading="h2") -> list:
    blocks = [("p", method_text(results))]
    for trials, header, rows in summary_tables(results):
        blocks += [(heading, f"At {trials:,} trials"), ("table", header, rows)]
    return blocks


# ---- comparisons, trends ----------------------------------------------------------------------------

COMPARISON_FIELDS = ("metric", "condition", "control", "trials", "n", "n_control", "mean", "mean_control",
                     "difference", "ci_low", "ci_high", "welch_p", "mwu_p", "holm_p", "margin", "verdict", "note")
COMPARISON_CSV_HEADER = ("metric", "condition", "control", "trials", "n", "n_control", "mean", "mean_control",
                         "difference", "difference_ci95_low", "difference_ci95_high", "welch_p", "mann_whitney_p",
                         "holm_welch_p", "equivalence_margin", "verdict", "note")
TRAINING_FIELDS = ("metric", "condition", "trials_from", "trials_to", "n", "mean_from", "mean_to", "change",
                   "ci_low", "ci_high", "paired_t_p", "wilcoxon_p", "holm_p", "verdict", "note")
TRAINING_CSV_HEADER = ("metric", "condition", "trials_from", "trials_to", "n", "mean_from", "mean_to",
                       "mean_change", "change_ci95_low", "change_ci95_high", "paired_t_p", "wilcoxon_p",
                       "holm_paired_t_p", "verdict", "note")
TREND_FIELDS = ("factor", "fixed", "trials", "metric", "n", "n_levels", "rho", "p", "holm_p", "verdict", "note")
TREND_CSV_HEADER = ("factor", "other_factors_fixed", "trials", "metric", "n", "n_levels", "spearman_rho",
                    "spearman_p", "holm_p", "verdict", "note")


def comparisons_csv(results: stats.Results) -> str:
    return _csv(COMPARISON_CSV_HEADER, [[getattr(c, f) for f in COMPARISON_FIELDS] for c in results.comparisons])


def training_csv(results: stats.Results) -> str:
    return _csv(TRAINING_CSV_HEADER, [[getattr(c, f) for f in TRAINING_FIELDS] for c in results.training])


def trends_csv(results: stats.Results) -> str:
    rows = [[_fixed_text(t.fixed) if f == "fixed" else getattr(t, f) for f in TREND_FIELDS] for t in results.trends]
    return _csv(TREND_CSV_HEADER, rows)


def comparison_table(results: stats.Results):
    header = ["metric", "condition", "trials", "n / n control", "mean", "control mean",
              "difference [95 % CI]", "Welch p", "Mann–Whitney p", "Holm p", "verdict", "note"]
    rows = [[c.metric, c.condition, f"{c.trials:,}", f"{c.n} / {c.n_control}", number_text(c.mean),
             number_text(c.mean_control), interval_text(c.difference, c.ci_low, c.ci_high), p_text(c.welch_p),
             p_text(c.mwu_p), p_text(c.holm_p), c.verdict, c.note] for c in results.comparisons]
    return header, rows


def training_table(results: stats.Results):
    header = ["metric", "condition", "from → to trials", "n", "mean before", "mean after",
              "change [95 % CI]", "paired t p", "Wilcoxon p", "Holm p", "verdict", "note"]
    rows = [[c.metric, c.condition, f"{c.trials_from:,} → {c.trials_to:,}", str(c.n), number_text(c.mean_from),
             number_text(c.mean_to), interval_text(c.change, c.ci_low, c.ci_high), p_text(c.paired_t_p),
             p_text(c.wilcoxon_p), p_text(c.holm_p), c.verdict, c.note] for c in results.training]
    return header, rows


def trend_table(results: stats.Results):
    header = ["factor", "other factors fixed", "trials", "metric", "n", "levels", "Spearman ρ", "p", "Holm p",
              "verdict", "note"]
    rows = [[t.factor, _fixed_text(t.fixed), f"{t.trials:,}", t.metric, str(t.n), str(t.n_levels),
             number_text(t.rho, 3), p_text(t.p), p_text(t.holm_p), t.verdict, t.note] for t in results.trends]
    return header, rows


def _margins_text(results: stats.Results) -> str:
    margins = {c.metric: c.margin for c in results.comparisons if not math.isnan(c.margin)}
    if not margins:
        return ""
    return ("; \"equivalent within ±m\" where the CI of the difference lies inside ±m, the margin given for the "
            "metric (" + ", ".join(f"{k} {v:g}" for k, v in margins.items()) + "; not Holm-adjusted)")


def comparison_blocks(results: stats.Results) -> list:
    exp = results.experiment
    control_levels = ", ".join(f"{k} = {level_text(v)}" for k, v in zip(exp.factors, exp.levels(exp.control)))
    blocks = [("p", f"Each condition against the control **{exp.control}**"
                    + (f" ({control_levels})" if control_levels else "")
                    + f" at the same evaluation point, over training seeds. Difference of means with its "
                      f"{100 * stats.CONFIDENCE:.0f} % two-sample {stats.BOOTSTRAP_METHOD} bootstrap CI; "
                      f"Welch's t-test and the Mann–Whitney U test (two-sided). Holm's correction of the Welch "
                      f"p-values over each metric's comparisons (its conditions × evaluation points; "
                      f"{sum(1 for c in results.comparisons if c.verdict != stats.NOT_TESTED)} tested in all); "
                      f"verdict \"{stats.DIFFERS}\" when the Holm p < {stats.ALPHA}, else "
                      f"\"{stats.NO_DIFFERENCE}\" (which is not evidence of no effect: read the CI)"
                    + _margins_text(results) + ".")]
    if results.comparisons:
        blocks.append(("table", *comparison_table(results)))
    else:
        blocks.append(("p", "No condition besides the control: nothing to compare."))
    if results.training:
        blocks += [("h2", "Along training"),
                   ("p", f"Each evaluation point against the one before it, within each condition and paired by "
                         f"seed (the same runs, resumed): the mean change with its "
                         f"{100 * stats.CONFIDENCE:.0f} % {stats.BOOTSTRAP_METHOD} bootstrap CI, the paired "
                         f"t-test and the Wilcoxon signed-rank test; Holm's correction of the paired-t p-values "
                         f"over each metric's comparisons; verdict \"{stats.CHANGED}\" when the Holm p < "
                         f"{stats.ALPHA}."),
                   ("table", *training_table(results))]
    blocks.append(("h2", "Trend tests"))
    ordered = stats.ordered_factors(exp)
    if results.trends:
        blocks.append(("p", f"For each factor with at least {stats.MIN_TREND_LEVELS} numeric levels "
                            f"({', '.join(ordered)}): Spearman's rank correlation of the per-run metric with the "
                            f"level, within each slice where the other factors are fixed; Holm's correction over "
                            f"each metric's trend tests; verdict by the sign of ρ when the Holm p < "
                            f"{stats.ALPHA}."))
        blocks.append(("table", *trend_table(results)))
    else:
        blocks.append(("p", f"No factor with at least {stats.MIN_TREND_LEVELS} numeric levels: no trend test."))
    return blocks


def table_files(results: stats.Results) -> dict[str, str]:
    """{file name: text} of every table; nothing is written here."""
    from ..outputs.report import to_markdown
    exp = results.experiment
    return {
        RUNS_CSV: runs_csv(exp),
        SUMMARY_CSV: summary_csv(results),
        SUMMARY_MD: to_markdown([("h1", "Summary per condition")] + summary_blocks(results)),
        COMPARISONS_CSV: comparisons_csv(results),
        TRAINING_CSV: training_csv(results),
        TRENDS_CSV: trends_csv(results),
        COMPARISONS_MD: to_markdown([("h1", f"Comparisons with the control ({exp.control})")]
                                    + comparison_blocks(results)),
    }
