"""handreach compare-runs RUN [RUN ...]: runs side by side, the seed as the unit.

Each RUN is a folder of 'handreach train' or 'handreach baseline' that holds its
evaluation (RUN/evaluation.json, from 'handreach evaluate' or 'handreach baseline'),
optionally named ``NAME=RUN``. Folders are grouped into conditions: those given the
same NAME, or, unnamed, those of the same kind (the paper's learner, PPO, SAC) whose
settings differ only in the seed (``training.seed`` of a run, the baseline's seed).
Per condition and metric: the mean over its seeds and its 95 % bootstrap CI; every
condition against the first (the control): the difference of means, Welch's and the
Mann-Whitney test, Holm's correction per metric. The statistics are the experiments'
(``experiment.stats``, laid out by ``experiment.tables``); the metrics of one
evaluation those of an experiment's runs.csv (``experiment.engine.summary_metrics``).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import HandreachError

# (summary key, words): the rates over all reaches, the classes of the successful reaches,
# and the medians of the speed profile's measures over them (docs/metrics.md).
RATES = (("success_rate", "success"), ("human_like_fraction", "human-like (of the successful)"),
         ("straight_fraction", "straight (of the successful)"),
         ("bell_shaped_fraction", "bell-shaped (of the successful)"),
         ("single_peak_fraction", "one speed peak (of the successful)"), ("mean_time_s", "mean time [s]"))
MEDIANS = (("time_to_peak_ratio", "time to peak speed / movement time"),
           ("peak_to_mean_speed_ratio", "peak / mean speed"),
           ("accel_decel_time_ratio", "acceleration / deceleration time"),
           ("speed_skewness", "speed skewness"), ("sparc", "SPARC"), ("ldlj", "LDLJ"),
           ("peak_speed", "peak speed [m/s]"), ("path_length_ratio", "path length / straight line"))
COMPARABLE = ("n", "dt", "pairs")   # what the evaluations of all folders must share
EVALUATION_FILE = "evaluation.json"


def add_parser(sub):
    p = sub.add_parser("compare-runs", help="put runs and baselines side by side on success, human-like reaches "
                                            "and the speed profile, over seeds",
                       # a description is %-formatted only where it names %(prog): a plain % here
                       description="Put the evaluations of run folders ('handreach train', 'handreach baseline') "
                                   "side by side: success, human-like, straight and bell-shaped reaches and the "
                                   "speed-profile measures. Folders that differ only in their seed form one "
                                   "condition (or name them: NAME=RUN); per condition the mean over seeds with "
                                   "its 95 % bootstrap CI, and each condition against the first, as an "
                                   "experiment's tables do. Each folder needs its evaluation.json ('handreach "
                                   "evaluate RUN'; 'handreach baseline' writes one), all on the same pairs.")
    p.add_argument("runs", nargs="+", metavar="RUN", help="a run or baseline folder, or NAME=FOLDER to name "
                                                          "its condition")
    p.set_defaults(run=run)


def run(args) -> int:
    print(compare_runs_text(args.runs), end="")
    return 0


def compare_runs_text(specs) -> str:
    """The markdown that ``handreach compare-runs`` prints for ``specs`` (folders or NAME=FOLDER)."""
    from ..experiment import stats, tables
    from ..outputs.report import to_markdown
    results, folders, evaluation, lacking = _compare(specs)
    exp = results.experiment
    cells = {(s.condition, s.metric): s for s in results.summaries}
    names = list(exp.conditions)
    seeds = {c: len(exp.rows(c, 0)) for c in names}
    header = ["metric", *[f"{c} ({seeds[c]} seed{'s' if seeds[c] != 1 else ''})"
                          + (" (control)" if c == exp.control and len(names) > 1 else "") for c in names]]
    rows = [[_label(m), *[_cell(cells[(c, m)], seeds[c]) for c in names]] for m in exp.metrics]
    blocks = [("h1", "Runs side by side"),
              ("p", f"{evaluation['n']:,} reaches per folder at dt = {evaluation['dt']} s, pairs "
                    f"{evaluation['pairs']}. " + "; ".join(f"**{c}**: " + ", ".join(
                        f"`{f}` (seed {s})" for f, s in folders[c]) for c in names) + "."),
              ("p", f"Each cell: the mean over the condition's seeds (one value per folder: the seed is the "
                    f"unit, not the reach) and its {100 * stats.CONFIDENCE:.0f} % {stats.BOOTSTRAP_METHOD} "
                    f"bootstrap CI, as in an experiment's summary; fractions of the successful reaches where "
                    f"so marked, medians over them for the speed profile (docs/metrics.md); the mean "
                    f"alone where there is no CI (one seed, or all seeds equal)."),
              ("table", header, rows)]
    if lacking:
        blocks.append(("p", f"{MARK} the mean over fewer seeds than the column's: no value in "
                            + "; ".join(f"`{folder}` ({', '.join(_label(m) for m in metrics)})"
                                        for folder, metrics in lacking.items())
                            + " (a class or median of the successful reaches has none where no reach "
                              "succeeded; evaluate again with this version for a class it lacks)."))
    tested = [c for c in results.comparisons if c.verdict != stats.NOT_TESTED]
    if tested:
        header, comparison_rows = tables.comparison_table(results)
        keep = [i for i, h in enumerate(header) if h != "trials"]
        blocks += [("h2", f"Against {exp.control}"),
                   ("p", f"Difference of means with its {100 * stats.CONFIDENCE:.0f} % two-sample bootstrap CI, "
                         f"Welch's t-test, the Mann–Whitney U test, Holm's correction of the Welch p-values per "
                         f"metric; \"{stats.DIFFERS}\" when the Holm p < {stats.ALPHA}."),
                   ("table", [header[i] for i in keep],
                    [[_label(r[0]) if i == 0 else r[i] for i in keep] for r in comparison_rows])]
    elif len(names) > 1:
        blocks.append(("p", "No condition has two seeds with a value on both sides, so no difference is tested: "
                            "give several seeds per condition to test one."))
    return to_markdown(blocks)


DECIMALS = 3   # every number of the table: one precision, so that cells compare at a glance
MARK = "*"     # a cell whose n is below its column's seeds (the footnote names the folders)


def _cell(s, seeds: int) -> str:
    """'mean [low, high]' or the mean alone, marked where seeds lack a value (their n is the footnote's)."""
    if s.n == 0:
        return "—"
    text = f"{s.mean:.{DECIMALS}f}"
    if not math.isnan(s.ci_low):
        text += f" [{s.ci_low:.{DECIMALS}f}, {s.ci_high:.{DECIMALS}f}]"
    return text + (f" {MARK}" if s.n < seeds else "")


def _label(metric: str) -> str:
    words = dict(RATES)
    if metric in words:
        return words[metric]
    key = metric[:-len("_median")]
    return f"{dict(MEDIANS).get(key, key)} (median)"


def compare_runs(specs):
    """(stats.Results, {condition: [(folder, seed)]}, the evaluation's shared {n, dt, pairs})."""
    return _compare(specs)[:3]


def _compare(specs):
    """``compare_runs``'s three, and {folder: [the metrics it has no value for]}."""
    from ..experiment import stats
    from ..experiment.engine import summary_metrics
    if not specs:
        raise HandreachError("no folders given; give at least one RUN")
    folders = [_read_folder(spec) for spec in specs]
    given = {}
    for f in folders:
        where = f["folder"].resolve()
        if where in given:
            raise HandreachError(f"{f['folder']}: given twice (also as {given[where]}); each folder counts once")
        given[where] = f["folder"]
    first = folders[0]
    for other in folders[1:]:
        for key in COMPARABLE:
            if other["evaluation"].get(key) != first["evaluation"].get(key):
                raise HandreachError(
                    f"{other['folder']}: evaluated with {key} = {other['evaluation'].get(key)!r}, but "
                    f"{first['folder']} with {first['evaluation'].get(key)!r}; evaluate all on the same pairs "
                    f"(e.g. handreach evaluate RUN --n N)")
    conditions = _conditions(folders)
    metrics = [k for k, _ in RATES] + [f"{k}_median" for k, _ in MEDIANS]
    runs, members, lacking = [], {}, {}
    for name, group in conditions.items():
        seen = {}
        for f in group:
            if f["seed"] in seen:
                raise HandreachError(f"{seen[f['seed']]} and {f['folder']}: both seed {f['seed']} of condition "
                                     f"{name!r}; a condition's folders need distinct seeds (name conditions "
                                     f"apart with NAME=RUN)")
            seen[f["seed"]] = f["folder"]
            values = summary_metrics(f["evaluation"], [k for k, _ in RATES], [k for k, _ in MEDIANS])
            missing = [m for m in metrics if not math.isfinite(values.get(m, math.nan))]
            if missing:
                lacking[str(f["folder"])] = missing
            runs.append(dict(condition=name, seed=f["seed"], trials=0, **values))
        members[name] = [(str(f["folder"]), f["seed"]) for f in group]
    exp = stats.experiment(runs, factors={}, conditions={name: {} for name in conditions},
                           control=next(iter(conditions)))
    shared = {k: first["evaluation"].get(k) for k in COMPARABLE}
    return stats.analyse(exp), members, shared, lacking


def _read_folder(spec: str) -> dict:
    """{folder, name (or None), kind, seed, key (what besides the seed sets the condition), evaluation}."""
    from ..experiment.engine import _with_late_flags
    from ..learning.evaluation_files import reaches_path
    from ..learning.runs import BASELINE_FILE, TRAIN_FILE, is_baseline, load_config
    name, sep, path = str(spec).partition("=")
    if not sep:
        name, path = None, spec
    elif not name.strip() or not path:
        raise HandreachError(f"{spec}: expected a folder or NAME=FOLDER")
    folder = Path(path)
    if not folder.is_dir():
        raise HandreachError(f"{folder}: no such folder")
    config = load_config(folder)
    settings = config.to_dict()
    settings.get("training", {}).pop("seed", None)   # the seed is the unit, not the condition
    if is_baseline(folder):
        record = _read_json(folder / BASELINE_FILE)
        seed, kind = record.get("seed"), str(record.get("algo", "baseline"))
        key = (kind, settings, record.get("settings"), record.get("requested_steps", record.get("steps")))
    else:
        if not (folder / TRAIN_FILE).is_file():
            raise HandreachError(f"{folder}: not a run folder (no {TRAIN_FILE} or {BASELINE_FILE})")
        seed, kind = config.training.seed, "paper"
        key = (kind, settings)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise HandreachError(f"{folder}: seed {seed!r} is not a non-negative whole number")
    path = folder / EVALUATION_FILE
    if not path.is_file():
        raise HandreachError(f"{path}: missing; evaluate the folder first: handreach evaluate {folder}")
    evaluation = _read_json(path)
    if not isinstance(evaluation.get("success_rate"), (int, float)):
        raise HandreachError(f"{path}: not an evaluation summary (no success_rate)")
    evaluation = _with_late_flags(evaluation, reaches_path(path))
    _check_metrics(evaluation, path)
    return dict(folder=folder, name=name.strip() if name else None, kind=kind, seed=seed,
                key=json.dumps(key, sort_keys=True, default=str), evaluation=evaluation)


def _check_metrics(evaluation: dict, path: Path):
    """Each metric a number or null (no value, said in the output); anything else, a bool
    included (JSON's true is no rate of 1.0), is a one-line error naming it."""
    def number(value):
        return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))

    for key, _ in RATES:
        if key in evaluation and not number(evaluation[key]):
            raise HandreachError(f"{path}: {key} = {evaluation[key]!r} is not a number (allowed: a number, "
                                 f"or null where no reach gives one); evaluate the folder again")
    for key, _ in MEDIANS:
        value = evaluation.get(key)
        if value is not None and not (isinstance(value, dict) and number(value.get("median"))):
            shown = value.get("median") if isinstance(value, dict) else value
            raise HandreachError(f"{path}: {key} median = {shown!r} is not a number (allowed: {{\"median\": "
                                 f"a number or null}}); evaluate the folder again")


def _read_json(path: Path) -> dict:
    from ..config import JSON_LIMIT, read_limited
    try:
        data = json.loads(read_limited(path, "summary", JSON_LIMIT))
    except (UnicodeDecodeError, ValueError) as exc:
        raise HandreachError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise HandreachError(f"{path}: expected a JSON object")
    return data


def _conditions(folders) -> dict:
    """{name: [folder dicts]} in the order first given: named folders by their name; the others
    by kind and settings, named by kind ("paper", "ppo", "sac"), then "ppo 2" ... for another
    setting of the same kind."""
    groups, by_key, count = {}, {}, {}
    for f in folders:
        if f["name"] is not None:
            groups.setdefault(f["name"], []).append(f)
            continue
        name = by_key.get(f["key"])
        if name is None:
            count[f["kind"]] = count.get(f["kind"], 0) + 1
            name = f["kind"] if count[f["kind"]] == 1 else f"{f['kind']} {count[f['kind']]}"
            while name in groups:
                name += "'"
            by_key[f["key"]] = name
        groups.setdefault(name, []).append(f)
    return groups

