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
import hashlib
import io
import math
import numbers
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics
from ..core import metrics as metrics_kernels
from ..config import MAX_PAIRS, Config, pairs_limit, pairs_memory, said
from ..core import rng as rng_core
from ..core import task as task_core
from ..core.task import OUTCOME_NAMES
from ..errors import HandreachError
from ..runtime.files import atomic_write_text
from ..model.pairs import PAIR_COLUMNS, check_pair
from ..runtime.progress import Progress, Waiting
from .table import Table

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
    return draw_pairs(config, n, rng_core.seed_state(seed), "evaluation pairs")


def draw_pairs(config: Config, n: int, rng, name: str) -> np.ndarray:
    """(n, 4) pairs from the xoshiro stream ``rng`` (advanced in place) as the learner draws them
    at the end of its curriculum: a target, then a start within curriculum.radius_max of it.
    ``name`` says whose pairs they are in the one-line error where no valid start is found."""
    hp, p = config.task_params(), config.arm_params()
    pairs = np.empty((n, 4))
    for i in range(n):
        tx, ty = task_core.sample_target(rng, hp)
        sx, sy, found = task_core.sample_start(tx, ty, config.curriculum.radius_max, rng, hp, p)
        if not found:
            raise HandreachError(f"{name}: no valid start within curriculum.radius_max = {config.curriculum.radius_max} m "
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
    (docs/metrics.md) of one ``analysis.reach.Reach``."""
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
def noisy_evaluation(config: Config) -> bool:
    """Whether evaluation's reaches carry motor noise ([noise] in_evaluation, with noise on)."""
    nz = config.noise
    return nz.in_evaluation and (nz.signal_dependent > 0.0 or nz.constant > 0.0)


def noise_stream(config: Config, start, target):
    """The random stream of a noisy evaluation reach ([noise] in_evaluation), or None.

    Seeded by evaluation.seed and the pair's four coordinates, so that a pair gets
    the same noisy reach wherever it is reached (evaluate, figures, compare) and
    in whatever order."""
    if not noisy_evaluation(config):
        return None
    key = struct.pack("<Q4d", config.evaluation.seed, float(start[0]), float(start[1]),
                      float(target[0]), float(target[1]))
    return rng_core.seed_state(int.from_bytes(hashlib.blake2b(key, digest_size=8).digest(), "little"))


CHUNK = 500


def evaluate_learned(policy, pairs: np.ndarray, dt: float, progress: bool = False):
    """``evaluate_policy(policy.reach, pairs, dt)`` for a ``policy.Policy``, with the reach and
    every metric in compiled code (``core.metrics.reach_pairs``): the same rows (the same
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
        noise_rngs = np.empty((hi - lo if noisy else 0, 4), np.uint64)
        if noisy:
            for k, pair in enumerate(pairs[lo:hi]):
                noise_rngs[k] = noise_stream(policy.config, pair[:2], pair[2:])
        metrics_kernels.reach_pairs(pairs[lo:hi], float(dt), max_steps, policy.w_in, policy.w_out, params,
                                    policy.arm_params, settings, values[lo:hi], outcomes[lo:hi], noise_rngs)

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


def check_dt(dt, name: str = "--dt"):
    """An evaluation's step must be a number in 0.0001..0.1 s; a one-line HandreachError naming ``name``."""
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (0.0001 <= dt <= 0.1):
        raise HandreachError(f"{said(name, dt)}: allowed 0.0001..0.1 s")


@dataclass
class Evaluation:
    """The result of [`evaluate`][handreach.api.evaluate].

    Attributes
    ----------
    summary : dict
        The summary JSON: success, penalty and time-out rates, mean time [s],
        and each movement metric's mean, median and 90th percentile.
    rows : Table
        One row per reach: the pair, its outcome, time [s] and movement metrics.
    json_path : pathlib.Path
        Where the summary was written.
    csv_path : pathlib.Path
        Where the per-reach rows were written.
    """
    summary: dict
    rows: Table
    json_path: Path
    csv_path: Path

    def __repr__(self):
        s = self.summary
        # An evaluation that wrote no file (a baseline's evaluate_model) shows None, not the string 'None'.
        where = None if self.json_path is None else repr(str(self.json_path))
        return (f"Evaluation({s.get('n')} reaches at dt {s.get('dt')} s, success "
                f"{100 * s.get('success_rate', float('nan')):.1f}%; {where})")
