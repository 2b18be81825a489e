"""An experiment plan: base settings, factors or named conditions, seeds, trial
budget, evaluation points and evaluation pairs; read from TOML and validated
whole before any run starts.

    [plan]
    seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]      # or {first = 0, count = 10}
    trials = 1_000_000                          # the budget of every run
    evaluate_at = [100_000, 300_000]            # extra points along training (the budget is always one)
    control = "learner.hidden=20"               # default: the first condition

    [base]                                      # any config keys, as in a config file
    task.dt = 0.02

    [factors]                                   # a full grid over these keys ...
    "learner.hidden" = [20, 80]
    "learner.actor_rule" = ["printed", "td"]

    [conditions.paper]                          # ... or named conditions instead
    [conditions.fast]
    "learner.learning_rate" = 1.0

    [evaluation]
    n = 1000                                    # random pairs from the full start range
    pairs = "pairs.csv"                         # and/or a pairs file (relative to the plan)
    dt = 0.01                                   # default: task.eval_dt
                                                # the 12 pairs of the paper's Fig. 3 are always reached too

A grid condition is named after its levels ("learner.hidden=20,learner.actor_rule=td");
its runs live in ``DIR/runs/<condition>/seed<S>``.
"""
from __future__ import annotations

import collections
import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import MAX_PAIRS, SECTIONS, Config, pairs_memory, read_limited
from ..errors import HandreachError

PLAN_KEYS = {"seeds", "trials", "evaluate_at", "control", "name", "description"}
EVALUATION_KEYS = {"n", "pairs", "dt"}
TOP_KEYS = {"plan", "base", "factors", "conditions", "evaluation"}
# Keys that the plan itself sets for every run: a factor on them would be silently overridden.
RESERVED = {"training.seed": "list the seeds in [plan] seeds", "training.trials": "set [plan] trials / evaluate_at"}
# Runs (conditions x seeds) in one plan: checked before any list of that size is built.
MAX_RUNS = 100_000
# A condition names a folder: at most this many bytes (NAME_MAX of Linux, macOS and Windows file systems).
MAX_NAME_BYTES = 255


@dataclass(frozen=True)
class RunSpec:
    """One run of the plan: a condition at one seed, evaluated at ``points`` trials."""
    condition: str
    seed: int
    config: Config
    folder: str                 # relative to DIR

    @property
    def key(self):
        return (self.condition, self.seed)


@dataclass
class Plan:
    source: str
    text: str                                     # the plan file as given
    factors: dict                                 # {key: [levels]} of a grid plan; {} for named conditions
    conditions: dict                              # {name: {key: level}}
    control: str
    seeds: list
    trials: int
    points: list                                  # evaluation points, ascending, ending at ``trials``
    n_random: int
    pairs_file: str | None
    eval_dt: float | None
    runs: list = field(default_factory=list)      # RunSpec, in plan order: condition, then seed

    base: dict = field(default_factory=dict)      # the [base] settings, {section: {key: value}}

    def fingerprint(self) -> str:
        """What makes two plans the same plan: the settings they give (not the defaults they
        leave, so that a setting added to handreach later does not orphan a plan), the
        seeds, the evaluation points and the evaluation."""
        data = dict(points=self.points, n_random=self.n_random, eval_dt=self.eval_dt,
                    pairs=_pairs_digest(self) if self.pairs_file else None, base=self.base,
                    conditions=self.conditions, seeds=self.seeds)
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _pairs_digest(plan: Plan) -> str:
    return hashlib.sha256(Path(plan.pairs_file).read_bytes()).hexdigest()


def load_plan(path) -> Plan:
    path = Path(path)
    data = read_limited(path, "plan")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise HandreachError(f"{path}: cannot read plan ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise HandreachError(f"{path}: not valid TOML ({exc})") from None
    return plan_from_dict(data, source=str(path), text=text, folder=path.parent)


def plan_from_dict(data: dict, source: str = "plan", text: str = "", folder=Path(".")) -> Plan:
    """Validate a plan (see the module docstring); every run's config is built here."""
    _only(data, TOP_KEYS, source, "")
    meta = _table(data, "plan", source)
    _only(meta, PLAN_KEYS, source, "plan.")
    seeds = _seeds(meta.get("seeds"), source)
    trials = _whole(meta.get("trials"), f"{source}: plan.trials", low=1)
    points = sorted({_whole(p, f"{source}: plan.evaluate_at", low=1) for p in _list(meta.get("evaluate_at", []),
                                                                                  f"{source}: plan.evaluate_at")})
    if points and points[-1] > trials:
        raise HandreachError(f"{source}: plan.evaluate_at {points[-1]} is beyond plan.trials {trials}")
    points = sorted(set(points) | {trials})

    base = _nested(_table(data, "base", source), source, "[base]")
    for key, hint in RESERVED.items():
        section, name = key.split(".")
        if name in base.get(section, {}):
            raise HandreachError(f"{source}: [base] {key} is set by the plan; {hint}")
    base_source = f"{source}: [base]"
    Config.from_dict(base, base_source)

    factors_table = _table(data, "factors", source)
    named = _table(data, "conditions", source)
    if factors_table and named:
        raise HandreachError(f"{source}: give either [factors] (a full grid) or [conditions.NAME] tables, not both")
    if not factors_table and not named:
        raise HandreachError(f"{source}: no [factors] and no [conditions.NAME]: nothing to compare")
    if factors_table:
        factors = {}
        for key, levels in factors_table.items():
            _check_key(key, source, "[factors]")
            levels = _list(levels, f"{source}: factors.{key}")
            if not levels:
                raise HandreachError(f"{source}: factors.{key} has no levels; give at least one")
            if len({json.dumps(v) for v in levels}) != len(levels):
                raise HandreachError(f"{source}: factors.{key} lists a level twice: {levels}")
            factors[key] = levels
        _check_size(math.prod(len(levels) for levels in factors.values()), len(seeds), source)
        conditions = {}
        for combo in itertools.product(*factors.values()):
            assignment = dict(zip(factors, combo))
            name = ",".join(f"{k}={_level_text(v)}" for k, v in assignment.items())
            _check_name(name, source)
            conditions[name] = assignment
    else:
        conditions = {}
        for name, assignment in named.items():
            if not isinstance(assignment, dict):
                raise HandreachError(f"{source}: conditions.{name} must be a table of config keys")
            _check_name(name, source)
            flat = _flatten(assignment)
            for key in flat:
                _check_key(key, source, f"[conditions.{name}]")
            conditions[name] = flat
        _check_size(len(conditions), len(seeds), source)
        factors = {}   # named conditions are compared by name, not along factor levels

    control = meta.get("control", next(iter(conditions)))
    if control not in conditions:
        raise HandreachError(f"{source}: plan.control = {control!r} is not a condition; "
                             f"conditions: {', '.join(conditions)}")

    evaluation = _table(data, "evaluation", source)
    _only(evaluation, EVALUATION_KEYS, source, "evaluation.")
    n_random = _whole(evaluation.get("n", 1000 if "pairs" not in evaluation else 0),
                      f"{source}: evaluation.n", low=0)
    if n_random > MAX_PAIRS:
        raise HandreachError(f"{source}: evaluation.n = {n_random:,} is too many: {pairs_memory(n_random)}")
    pairs_file = evaluation.get("pairs")
    if pairs_file is not None:
        if not isinstance(pairs_file, str):
            raise HandreachError(f"{source}: evaluation.pairs must be a path (a string)")
        pairs_file = str((Path(folder) / pairs_file).resolve())
    eval_dt = evaluation.get("dt")
    if eval_dt is not None and (isinstance(eval_dt, bool) or not isinstance(eval_dt, (int, float))
                                or not 0.0001 <= eval_dt <= 0.1):
        raise HandreachError(f"{source}: evaluation.dt = {eval_dt!r} is out of range; allowed: 0.0001..0.1 s")

    plan = Plan(source=source, text=text, factors=factors, conditions=conditions, control=control,
                seeds=seeds, trials=trials, points=points, n_random=n_random, pairs_file=pairs_file,
                eval_dt=None if eval_dt is None else float(eval_dt), base=base)
    seen = {}
    for name, assignment in conditions.items():
        data_c = json.loads(json.dumps(base))
        for key, value in assignment.items():
            section, key_name = _split_key(key, source, f"condition {name}")
            data_c.setdefault(section, {})[key_name] = value
        config = Config.from_dict(data_c, f"{source}: condition {name}")
        fingerprint = json.dumps(config.to_dict(), sort_keys=True)
        if fingerprint in seen:
            raise HandreachError(f"{source}: conditions {seen[fingerprint]!r} and {name!r} are the same settings")
        seen[fingerprint] = name
        # Validated once (its lowest and highest seed: the training keys are checked one by one,
        # apart from the rest); each run's copy then changes only the seed, without the whole
        # validation (a compiled geometry check) again per seed.
        for seed in {min(seeds), max(seeds)}:
            config.replace("training", seed=seed, trials=trials)
        for seed in seeds:
            c = dataclasses.replace(config, training=dataclasses.replace(config.training, seed=seed, trials=trials))
            plan.runs.append(RunSpec(condition=name, seed=seed, config=c, folder=f"runs/{name}/seed{seed}"))
    others = sorted({r.config.training.learner for r in plan.runs} - {"paper"})
    if others and len(points) > 1:
        raise HandreachError(f"{source}: plan.evaluate_at with training.learner {', '.join(others)}: a learner "
                             f"other than the paper's is evaluated once, at the end of its own budget "
                             f"({', '.join(o + '.steps' for o in others)}); drop plan.evaluate_at")
    if pairs_file is not None:
        from ..analysis.evaluation import read_pairs
        read_pairs(pairs_file, plan.runs[0].config)   # a malformed file fails now, not in a worker
    return plan


def _only(table, allowed, source, prefix):
    for key in table:
        if key not in allowed:
            raise HandreachError(f"{source}: unknown key {prefix}{key}; allowed: {', '.join(sorted(allowed))}")


def _table(data, name, source) -> dict:
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise HandreachError(f"{source}: [{name}] must be a table")
    return value


def _list(value, what) -> list:
    if not isinstance(value, list):
        raise HandreachError(f"{what} must be a list, e.g. [1, 2]")
    return value


def _whole(value, what, low=0) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or int(value) != value or value < low:
        raise HandreachError(f"{what} = {value!r} is not allowed; allowed: a whole number >= {low}")
    return int(value)


def _seeds(value, source) -> list:
    what = f"{source}: plan.seeds"
    if value is None:
        raise HandreachError(f"{what} is missing; e.g. seeds = [0, 1, 2] or seeds = {{first = 0, count = 10}}")
    if isinstance(value, dict):
        _only(value, {"first", "count"}, source, "plan.seeds.")
        first = _whole(value.get("first", 0), f"{what}.first")
        count = _whole(value.get("count"), f"{what}.count", low=1)
        if count > MAX_RUNS:
            raise HandreachError(f"{what}.count = {count:,} is over the limit of {MAX_RUNS:,} runs per plan")
        seeds = list(range(first, first + count))
    else:
        seeds = [_whole(s, what) for s in _list(value, what)]
        if len(seeds) > MAX_RUNS:
            raise HandreachError(f"{what} lists {len(seeds):,} seeds, over the limit of {MAX_RUNS:,} runs per plan")
    if not seeds:
        raise HandreachError(f"{what} is empty; give at least one seed")
    if len(set(seeds)) != len(seeds):
        twice = sorted(s for s, n in collections.Counter(seeds).items() if n > 1)
        raise HandreachError(f"{what} lists a seed twice: {', '.join(map(str, twice[:10]))}"
                             f"{' ...' if len(twice) > 10 else ''}")
    if max(seeds) > 2**63 - 1:
        raise HandreachError(f"{what}: seeds must be below 2**63")
    return seeds


def _split_key(key, source, where) -> tuple[str, str]:
    """'learner.zeta' -> ('learner', 'zeta'); anything but two parts is refused."""
    section, dot, name = key.partition(".")
    if not dot or not name or "." in name:
        raise HandreachError(f"{source}: {where} {key!r} is not a config key section.key (two parts, "
                             f"e.g. learner.zeta)")
    return section, name


def _check_size(n_conditions, n_seeds, source):
    if n_conditions * n_seeds > MAX_RUNS:
        raise HandreachError(f"{source}: {n_conditions:,} conditions x {n_seeds:,} seeds = "
                             f"{n_conditions * n_seeds:,} runs, over the limit of {MAX_RUNS:,} runs per plan")


def _check_key(key, source, where):
    section, _ = _split_key(key, source, where)
    if section not in SECTIONS:
        raise HandreachError(f"{source}: {where} {key!r} is not a config key section.key; sections: "
                             f"{', '.join(SECTIONS)}")
    if key in RESERVED:
        raise HandreachError(f"{source}: {where} {key} cannot vary; {RESERVED[key]}")


def _check_name(name, source):
    """A condition's name is a folder name (DIR/runs/<name>): refused here, before any
    output exists, rather than by the file system once the plan is running."""
    shown = name if len(name) <= 60 else name[:60] + "..."
    if not name or name in (".", "..") or "/" in name or "\\" in name or name.startswith("."):
        raise HandreachError(f"{source}: condition name {shown!r} must be a plain folder name "
                             f"(no '/' or '\\', not starting with '.')")
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise HandreachError(f"{source}: condition name {shown!r} holds a control character (NUL, newline, ...); "
                             f"allowed: printable characters")
    size = len(name.encode("utf-8", "surrogatepass"))
    if size > MAX_NAME_BYTES:
        raise HandreachError(f"{source}: condition name {shown!r} is {size} bytes long, over the limit of "
                             f"{MAX_NAME_BYTES} for a folder name; use shorter names (or fewer factors: a grid "
                             f"condition is named after all its levels)")


def _flatten(table, prefix="") -> dict:
    """{"learner": {"zeta": 2}} or {"learner.zeta": 2} -> {"learner.zeta": 2}."""
    flat = {}
    for key, value in table.items():
        full = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, full + "."))
        else:
            flat[full] = value
    return flat


def _nested(table, source, where) -> dict:
    nested = {}
    for key, value in _flatten(table).items():
        section, name = _split_key(key, source, where)
        nested.setdefault(section, {})[name] = value
    return nested


def _level_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def evaluation_pairs(plan: Plan, config: Config) -> np.ndarray:
    """The pairs every run is evaluated on: the pairs file's, then ``n_random`` random ones."""
    from ..analysis.evaluation import random_pairs, read_pairs
    parts = []
    if plan.pairs_file:
        parts.append(read_pairs(plan.pairs_file, config))
    if plan.n_random:
        parts.append(random_pairs(config, plan.n_random, config.evaluation.seed))
    return np.concatenate(parts) if parts else np.zeros((0, 4))


def one_factor_plan(base: dict, key: str | None, values: list, seeds: list, trials: int,
                    n_eval: int) -> dict:
    """The plan ``handreach sweep --vary KEY=V1,V2`` spells."""
    plan = dict(plan=dict(seeds=seeds, trials=trials), base=base, evaluation=dict(n=n_eval))
    if key is None:
        plan["conditions"] = {"base": {}}
    else:
        plan["factors"] = {key: values}
    return plan
