"""Evaluation of a learned policy without exploration (``handreach evaluate``).

``random_pairs`` draws start/target pairs from the full final start range with
the same compiled sampler as training; ``read_pairs`` validates a pairs file;
``evaluate_policy`` reaches each pair with any ``reach_fn(start, target, dt) -> Reach``
(the paper's network, or a Stable-Baselines3 policy through the environment),
``evaluate_learned`` does the same for the paper's network in compiled code,
and ``summarize`` turns the per-reach rows into the summary JSON. ``output_paths``
and ``write_outputs`` keep evaluate's files from replacing anything else: the summary
``X.json`` and the per-reach rows ``X.reaches.csv`` beside it (``reaches_path``).
"""
from __future__ import annotations

import csv
import io
import json
import math
import numbers
import os
from pathlib import Path

import numpy as np

from . import metrics, metrics_kernels
from .config import MAX_PAIRS, Config, check_setting, pairs_limit, pairs_memory, said
from .core import rng as rng_core
from .core import task as task_core
from .core.task import OUTCOME_NAMES
from .errors import HandreachError
from .files import atomic_write_text, write_error
from .pairs import PAIR_COLUMNS, check_pair, check_pairs
from .policy import noise_stream, noisy_evaluation
from .progress import Progress, Waiting

# How evaluate_run's errors name its arguments: as the CLI's flags, or as the Python API's
# keywords (``handreach.evaluate``), so that an error names what its caller wrote.
CLI_NAMES = dict(n="--n", dt="--dt", json="--json", pairs="--pairs")
API_NAMES = dict(n="n", dt="dt", json="json_out", pairs="pairs")

# The largest pairs file read: a file of MAX_PAIRS rows of a per-reach CSV (about 360
# bytes a row; a plain four-column file is under 100) fits. The read stops here, so a
# huge file or a device (/dev/zero) costs this much memory and no more.
MAX_PAIRS_FILE_BYTES = 512 * 2**20

# A wait says what it does once it has lasted this long [s]: a warm start (numba's cache)
# stays under it on a busy 2-core machine (1.7 s measured for the load), a compile does not
# (tens of seconds to minutes).
NOTICE_AFTER_S = 5.0


def random_pairs(config: Config, n: int, seed: int) -> np.ndarray:
    """(n, 4) pairs: target uniform in the target range, start anywhere in the full start range.
    More than ``config.MAX_PAIRS`` is refused, naming the memory it would take."""
    if n > MAX_PAIRS:
        raise HandreachError(f"evaluation pairs: {pairs_memory(n)}")
    hp = config.task_params()
    p = config.arm_params()
    rng = rng_core.seed_state(seed)
    pairs = np.empty((n, 4))
    for i in range(n):
        tx, ty = task_core.sample_target(rng, hp)
        sx, sy, found = task_core.sample_start(tx, ty, config.curriculum.radius_max, rng, hp, p)
        if not found:
            raise HandreachError(f"evaluation pairs: no valid start within curriculum.radius_max = {config.curriculum.radius_max} m "
                                 f"of the target ({tx:.3f}, {ty:.3f}) in the start range; check the config's ranges")
        pairs[i] = (sx, sy, tx, ty)
    return pairs


def read_pairs(path, config: Config) -> np.ndarray:
    """Read and check a pairs CSV (columns hand_x,hand_y,target_x,target_y, any order; other
    columns are ignored). A UTF-8 byte-order mark is allowed and blank lines are skipped;
    every error names the file's physical line. At most ``MAX_PAIRS_FILE_BYTES`` are read
    and at most ``config.MAX_PAIRS`` pairs taken; a larger file is refused, naming the limit."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_PAIRS_FILE_BYTES + 1)
        if len(data) > MAX_PAIRS_FILE_BYTES:
            raise HandreachError(f"{path}: larger than {MAX_PAIRS_FILE_BYTES / 2**20:g} MiB, the most a pairs "
                                 f"file may hold (at most {MAX_PAIRS:,} pairs); split it")
        text = data.decode("utf-8-sig")   # -sig: Excel's "CSV UTF-8" starts with a BOM
    except (OSError, UnicodeDecodeError) as exc:
        raise HandreachError(f"{path}: cannot read pairs file ({exc})") from None
    del data
    reader = csv.reader(io.StringIO(text, newline=""))
    records = ((reader.line_num, row) for row in reader if any(cell.strip() for cell in row))
    try:
        header_line, header = next(records, (None, None))
    except csv.Error as exc:
        raise HandreachError(f"{path}: line {reader.line_num}: not a CSV row ({exc})") from None
    if header is None:
        raise HandreachError(f"{path}: empty file; required columns: {','.join(PAIR_COLUMNS)}")
    header = [h.strip() for h in header]
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise HandreachError(f"{path}: line {header_line}: duplicate column(s) {', '.join(duplicates)}")
    missing = [c for c in PAIR_COLUMNS if c not in header]
    if missing:
        raise HandreachError(f"{path}: missing column(s) {', '.join(missing)}; required: {','.join(PAIR_COLUMNS)}")
    where = [header.index(c) for c in PAIR_COLUMNS]
    p = config.arm_params()
    rows = []
    while True:
        try:
            line, record = next(records, (None, None))
        except csv.Error as exc:
            raise HandreachError(f"{path}: line {reader.line_num}: not a CSV row ({exc})") from None
        if record is None:
            break
        if len(rows) == MAX_PAIRS:
            raise HandreachError(f"{path}: line {line}: more than {MAX_PAIRS:,} pairs ({pairs_limit()}); "
                                 f"split the file")
        if len(record) != len(header):
            raise HandreachError(f"{path}: line {line}: {len(record)} cells, the header has {len(header)}")
        values = []
        for column, i in zip(PAIR_COLUMNS, where):
            raw = record[i].strip()
            try:
                value = float(raw)
            except ValueError:
                raise HandreachError(f"{path}: line {line}: {column} = {raw!r} is not a number") from None
            if not math.isfinite(value):
                raise HandreachError(f"{path}: line {line}: {column} = {raw!r} is not a finite number")
            values.append(value)
        rows.append(check_pair(*values, p, f"{path}: line {line}"))
    if not rows:
        raise HandreachError(f"{path}: no pairs (header only)")
    return np.array(rows)


ROW_KEYS = ("index", "hand_x", "hand_y", "target_x", "target_y", "outcome") + tuple(metrics.METRIC_NAMES) + (
    metrics.FLAG_NAMES)   # the per-reach CSV's columns


def _row(index, pair, outcome, m: dict) -> dict:
    """A row of ROW_KEYS from a pair, its outcome name and ``metrics.movement_metrics``' dict."""
    row = dict(index=index, hand_x=float(pair[0]), hand_y=float(pair[1]), target_x=float(pair[2]),
               target_y=float(pair[3]), outcome=outcome)
    row.update((name, m[name]) for name in metrics.METRIC_NAMES)
    row.update((flag, int(m[flag])) for flag in metrics.FLAG_NAMES)
    return row


def reach_row(index: int, reach) -> dict:
    """The per-reach CSV row (``ROW_KEYS``): pair, outcome and every movement metric
    (docs/metrics.md) of one ``policy.Reach``."""
    m = metrics.movement_metrics(reach.t, reach.hand, reach.speed, target=reach.target)
    return _row(index, (*reach.start, *reach.target), reach.outcome, m)


def evaluate_policy(reach_fn, pairs: np.ndarray, dt: float, progress: bool = False):
    """Reach every pair with any ``reach_fn(start, target, dt) -> Reach``; returns
    (summary dict, list of per-reach rows). ``evaluate_learned`` does the same for the
    paper's network in compiled code."""
    with Progress("evaluate", len(pairs), "reach", enabled=progress) as bar:
        rows = []
        for i, (hx, hy, tx, ty) in enumerate(pairs):
            rows.append(reach_row(i, reach_fn((hx, hy), (tx, ty), dt)))
            bar.update(i + 1)
    return summarize(rows, dt), rows


# Pairs reached per compiled call: small enough for a live progress bar, large enough that
# the call's overhead does not count.
CHUNK = 500


def evaluate_learned(policy, pairs: np.ndarray, dt: float, progress: bool = False):
    """``evaluate_policy(policy.reach, pairs, dt)`` for a ``policy.Policy``, with the reach and
    every metric in compiled code (``metrics_kernels.reach_pairs``): the same rows (the same
    core functions in the same order; tests/test_evaluate.py compares them), over ten times
    faster per pair (benchmarks/evaluate_speed.py)."""
    pairs = np.ascontiguousarray(pairs, dtype=np.float64).reshape(-1, 4)
    # Policy.reach's step count for the trial's time limit at this dt.
    max_steps = task_core.step_count(policy.config.task.max_time, dt)
    values = np.empty((len(pairs), len(metrics.METRIC_NAMES)))
    outcomes = np.empty(len(pairs), np.int64)
    settings = metrics.kernel_settings(dt)
    noisy = noisy_evaluation(policy.config)
    params = policy.config.rollout_params(float(dt))

    def reach(lo, hi):
        noise_rngs = None
        if noisy:
            noise_rngs = np.empty((hi - lo, 4), np.uint64)
            for k, pair in enumerate(pairs[lo:hi]):
                noise_rngs[k] = noise_stream(policy.config, pair[:2], pair[2:])
        metrics_kernels.reach_pairs(pairs[lo:hi], float(dt), max_steps, policy.w_in, policy.w_out, params,
                                    policy.arm_params, *settings, values[lo:hi], outcomes[lo:hi], noise_rngs)

    # No pair yet: compiles the kernel on a fresh machine (tens of seconds; then numba's cache
    # loads it), said as such, and the bar's rate and time left count only the reaches.
    with Waiting("evaluate: compiling the reach and its metrics", "once; numba caches it", enabled=progress,
                 after_s=NOTICE_AFTER_S):
        reach(0, 0)
    with Progress("evaluate", len(pairs), "reach", enabled=progress) as bar:
        for lo in range(0, len(pairs), CHUNK):
            hi = min(lo + CHUNK, len(pairs))
            reach(lo, hi)
            bar.update(hi)
    rows = _rows_from_arrays(pairs, outcomes, values)
    return summarize(rows, dt), rows


def _rows_from_arrays(pairs, outcomes, values) -> list:
    """``_row`` for every reach of ``reach_pairs``' arrays, the flags computed on whole columns."""
    flags = metrics.classify(dict(zip(metrics.METRIC_NAMES, values.T)))
    n_peaks = ROW_KEYS.index("n_peaks")
    rows = []
    flag_columns = [flags[flag].tolist() for flag in metrics.FLAG_NAMES]
    for i, (pair, code, measures, *flag_values) in enumerate(zip(
            pairs.tolist(), outcomes.tolist(), values.tolist(), *flag_columns)):
        cells = [i, *pair, OUTCOME_NAMES[code], *measures, *(int(f) for f in flag_values)]
        cells[n_peaks] = int(cells[n_peaks])
        rows.append(dict(zip(ROW_KEYS, cells)))
    return rows


def _stats(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return dict(mean=None, median=None, p90=None)
    return dict(mean=float(np.mean(values)), median=float(np.median(values)),
                p90=float(np.percentile(values, 90)))


def summarize(rows: list, dt: float) -> dict:
    """Rates over all reaches; movement metrics over the successful ones: for each
    of ``metrics.METRIC_NAMES`` its mean, median and 90th percentile of the finite values
    (a key of its own, e.g. summary["sparc"]["median"])."""
    n = len(rows)
    outcomes = [r["outcome"] for r in rows]
    reached = [r for r in rows if r["outcome"] == "reached"]
    column = {name: np.fromiter((r[name] for r in reached), float, len(reached))
              for name in metrics.METRIC_NAMES}
    return dict(
        n=n, dt=dt,
        success_rate=outcomes.count("reached") / n,
        penalty_rate=outcomes.count("penalty") / n,
        timeout_rate=outcomes.count("timeout") / n,
        mean_time_s=float(np.mean(column["time_s"])) if reached else None,
        single_peak_fraction=float(np.mean(column["n_peaks"] == 1)) if reached else None,
        peak_speed_mean=float(np.mean(column["peak_speed"])) if reached else None,
        **{f"{flag}_fraction": _fraction(reached, flag) for flag in metrics.FLAG_NAMES},
        **{name: _stats(values) for name, values in column.items()},
    )


def _fraction(rows, key):
    return sum(r[key] for r in rows) / len(rows) if rows else None


def rows_csv_text(rows: list) -> str:
    """The per-reach CSV: a header of the row keys, then one line per reach (floats in full precision)."""
    if not rows:
        return ""
    columns = list(rows[0])
    lines = [",".join(columns)]
    for r in rows:
        lines.append(",".join(_csv_cell(r[c]) for c in columns))
    return "\n".join(lines) + "\n"


def write_rows_csv(path, rows: list):
    atomic_write_text(path, rows_csv_text(rows))


def _csv_cell(value):
    if isinstance(value, float):
        return repr(value)
    return str(value)


# The first columns of every per-reach CSV, and the keys of every summary JSON, that
# evaluate has written (this version and the earlier ones): how an existing file is
# told apart from one that evaluate may not replace.
_ROWS_HEADER_START = "index,hand_x,hand_y,target_x,target_y,outcome,"
_SUMMARY_KEYS = ("n", "dt", "success_rate", "penalty_rate", "timeout_rate", "pairs")


def _is_evaluation_output(path: Path) -> bool:
    """True if ``path`` holds a summary JSON or per-reach CSV that evaluate wrote."""
    try:
        with open(path, encoding="utf-8") as f:
            if path.suffix == ".csv":
                return f.readline().startswith(_ROWS_HEADER_START)
            data = json.load(f)
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and all(k in data for k in _SUMMARY_KEYS)


def reaches_path(json_path) -> Path:
    """The per-reach CSV written beside the summary ``X.json``: ``X.reaches.csv``. A name of
    its own, so that it is never a pairs file ``X.csv`` given to the same evaluation."""
    json_path = Path(json_path)
    return json_path.with_name(json_path.stem + ".reaches.csv")


def output_paths(run_dir, json_out=None, name: str = "--json") -> tuple[Path, Path]:
    """The summary JSON (default RUN/evaluation.json) and the per-reach CSV beside it
    (``reaches_path``: X.json -> X.reaches.csv), checked before any reach is made.

    Refused, in one line that starts with the argument ``name`` (``--json``, or the API's
    ``json_out``): a JSON path that does not end in .json, a folder, a missing or
    read-only folder, a run's own file names (``runs.RUN_FILES``), and any existing file
    that evaluate did not write (so a run's config, checkpoint, learning curve or a user's
    file is never replaced).
    """
    from .runs import RUN_FILES
    json_path = Path(json_out) if json_out else Path(run_dir) / "evaluation.json"
    culprit = said(name, json_path)
    if json_path.is_dir():
        raise HandreachError(f"{culprit}: is a folder; give a file path ending in .json")
    if json_path.suffix != ".json":
        raise HandreachError(f"{culprit}: must end in .json (the per-reach CSV goes beside it, "
                             f"as {reaches_path(json_path.with_suffix('.json')).name})")
    csv_path = reaches_path(json_path)
    folder = json_path.parent
    if not folder.is_dir():
        raise HandreachError(f"{culprit}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise HandreachError(f"{culprit}: folder {folder} is not writable")
    for path in (json_path, csv_path):
        if path.name in RUN_FILES:
            raise HandreachError(f"{culprit}: would write {path}, a run's own file name "
                                 f"({', '.join(RUN_FILES)})")
        if path.is_dir():
            raise HandreachError(f"{culprit}: would write {path}, which is a folder")
        if (path.exists() or path.is_symlink()) and not _is_evaluation_output(path):
            raise HandreachError(f"{culprit}: would replace {path}, which evaluate did not write; "
                                 f"choose another name")
    return json_path, csv_path


def write_outputs(json_path: Path, csv_path: Path, summary: dict, rows: list):
    """Write the CSV, then the JSON, each atomically; if the JSON fails the new CSV is removed,
    so that no half of an evaluation is left. A failed write (read-only folder, full disk)
    is a one-line HandreachError naming the file."""
    try:
        atomic_write_text(csv_path, rows_csv_text(rows))
    except OSError as exc:
        raise write_error(csv_path, exc) from None
    try:
        atomic_write_text(json_path, json.dumps(summary, indent=2) + "\n")
    except (OSError, HandreachError) as exc:
        try:
            csv_path.unlink()
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise write_error(json_path, exc) from None
        raise


def check_dt(dt, name: str = "--dt"):
    """An evaluation's step must be a number in 0.0001..0.1 s; a one-line HandreachError naming ``name``."""
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (0.0001 <= dt <= 0.1):
        raise HandreachError(f"{said(name, dt)}: allowed 0.0001..0.1 s")


def evaluate_run(run_dir, pairs_path=None, n=None, dt=None, json_out=None, progress=False, names=CLI_NAMES):
    """``handreach evaluate``: reach the pairs with the run's policy and write the summary
    JSON (default RUN/evaluation.json) and the per-reach CSV beside it (``output_paths``:
    RUN/evaluation.reaches.csv). ``pairs_path``: a pairs CSV, or an (n, 4) array of pairs
    (``pairs.check_pairs``), or None for random pairs; ``progress``: what it is doing and how
    far, on stderr. ``names``: how errors name the arguments (``CLI_NAMES``, or ``API_NAMES``
    from Python).

    Returns (summary, rows, json path, csv path).
    """
    from .reachers import load_any
    if n is not None:
        n = check_setting("evaluation", "n", n, names["n"])   # the range of [evaluation] n, and its memory
    if dt is not None:
        check_dt(dt, names["dt"])
    # the paper's network, or a baseline's policy; its config check compiles on a fresh machine
    with Waiting("evaluate: loading the run and checking its config", "compiled once; numba caches it",
                 enabled=progress, after_s=NOTICE_AFTER_S):
        policy = load_any(run_dir)
    config = policy.config
    dt = config.task.eval_dt if dt is None else float(dt)
    json_path, csv_path = output_paths(run_dir, json_out, names["json"])
    if pairs_path is not None and not isinstance(pairs_path, (str, os.PathLike)):
        if len(np.shape(pairs_path)) == 2 and np.shape(pairs_path)[0] > MAX_PAIRS:
            raise HandreachError(f"{names['pairs']}: {pairs_memory(np.shape(pairs_path)[0])}")
        pairs = check_pairs(pairs_path, config.arm_params(), names["pairs"] + " array")
        source = f"array of {len(pairs)} pairs"
    elif pairs_path:
        for path in (json_path, csv_path):
            if path.exists() and Path(pairs_path).exists() and os.path.samefile(path, pairs_path):
                raise HandreachError(f"{said(names['pairs'], pairs_path)}: is {path}, which this evaluation "
                                     f"would replace with its output; copy it or choose another {names['json']}")
        pairs = read_pairs(pairs_path, config)
        source = str(pairs_path)
    else:
        n = n or config.evaluation.n
        with Waiting(f"evaluate: drawing {n:,} random pairs", enabled=progress, after_s=NOTICE_AFTER_S):
            pairs = random_pairs(config, n, config.evaluation.seed)
        source = f"random (seed {config.evaluation.seed})"
    summary, rows = policy.evaluate_rows(pairs, dt, progress)
    summary["pairs"] = source
    write_outputs(json_path, csv_path, summary, rows)
    return summary, rows, json_path, csv_path
