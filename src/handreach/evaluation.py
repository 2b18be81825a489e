"""Evaluation of a learned policy without exploration (``handreach evaluate``).

``random_pairs`` draws start/target pairs from the full final start range with
the same compiled sampler as training; ``read_pairs`` validates a pairs file;
``evaluate_policy`` reaches each pair with any ``reach_fn(start, target, dt) -> Reach``
(the paper's network, or a Stable-Baselines3 policy through the environment)
and ``summarize`` turns the per-reach rows into the summary JSON.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from . import metrics
from .config import Config
from .core import rng as rng_core
from .core import task as task_core
from .errors import HandreachError
from .files import atomic_write_text

PAIR_COLUMNS = ("hand_x", "hand_y", "target_x", "target_y")
SENSOR_LOW, SENSOR_HIGH = 0.0, 0.3


def random_pairs(config: Config, n: int, seed: int) -> np.ndarray:
    """(n, 4) pairs: target uniform in the target range, start anywhere in the full start range."""
    hp = config.task_params()
    p = config.arm_params()
    rng = rng_core.seed_state(seed)
    pairs = np.empty((n, 4))
    for i in range(n):
        tx, ty = task_core.sample_target(rng, hp)
        sx, sy = task_core.sample_start(tx, ty, hp.radius_max, rng, hp, p)
        pairs[i] = (sx, sy, tx, ty)
    return pairs


def read_pairs(path, config: Config) -> np.ndarray:
    """Read and check a pairs CSV (columns hand_x,hand_y,target_x,target_y)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise HandreachError(f"{path}: cannot read pairs file ({exc})") from None
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in PAIR_COLUMNS if c not in header]
    if missing:
        raise HandreachError(f"{path}: missing column(s) {', '.join(missing)}; required: {','.join(PAIR_COLUMNS)}")
    reader.fieldnames = header
    p = config.arm_params()
    rows = []
    for line, record in enumerate(reader, start=2):
        values = []
        for column in PAIR_COLUMNS:
            raw = (record.get(column) or "").strip()
            try:
                value = float(raw)
            except ValueError:
                raise HandreachError(f"{path}: line {line}: {column} = {raw!r} is not a number") from None
            if not math.isfinite(value):
                raise HandreachError(f"{path}: line {line}: {column} = {raw!r} is not a finite number")
            values.append(value)
        hx, hy, tx, ty = values
        if not task_core.reachable_start(hx, hy, p):
            raise HandreachError(f"{path}: line {line}: hand ({hx}, {hy}) is out of reach "
                                 f"(must be within the arm's reach with both joints inside 0..pi)")
        if not (SENSOR_LOW <= tx <= SENSOR_HIGH and SENSOR_LOW <= ty <= SENSOR_HIGH):
            raise HandreachError(f"{path}: line {line}: target ({tx}, {ty}) is outside the visual field "
                                 f"{SENSOR_LOW}..{SENSOR_HIGH}")
        rows.append(values)
    if not rows:
        raise HandreachError(f"{path}: no pairs (header only)")
    return np.array(rows)


def reach_row(index: int, reach) -> dict:
    """The per-reach CSV row: pair, outcome, time and movement metrics (docs/metrics.md)."""
    m = metrics.movement_metrics(reach.t, reach.hand, reach.speed)
    return dict(
        index=index, hand_x=reach.start[0], hand_y=reach.start[1],
        target_x=reach.target[0], target_y=reach.target[1], outcome=reach.outcome,
        time_s=reach.duration, path_length_ratio=m["path_length_ratio"],
        n_peaks=m["n_peaks"], peak_speed=m["peak_speed"],
        deviation_ratio=m["deviation_ratio"], time_to_peak_ratio=m["time_to_peak_ratio"],
        bell_rmse=m["bell_rmse"], straight=int(m["straight"]), bell_shaped=int(m["bell_shaped"]),
    )


def evaluate_policy(reach_fn, pairs: np.ndarray, dt: float):
    """Reach every pair; returns (summary dict, list of per-reach rows)."""
    rows = [reach_row(i, reach_fn((hx, hy), (tx, ty), dt)) for i, (hx, hy, tx, ty) in enumerate(pairs)]
    return summarize(rows, dt), rows


def _stats(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return dict(mean=None, median=None, p90=None)
    return dict(mean=float(np.mean(values)), median=float(np.median(values)),
                p90=float(np.percentile(values, 90)))


def summarize(rows: list, dt: float) -> dict:
    """Rates over all reaches; movement metrics over the successful ones: for each
    of ``metrics.METRIC_NAMES`` its mean, median and 90th percentile."""
    n = len(rows)
    outcomes = [r["outcome"] for r in rows]
    reached = [r for r in rows if r["outcome"] == "reached"]
    return dict(
        n=n, dt=dt,
        success_rate=outcomes.count("reached") / n,
        penalty_rate=outcomes.count("penalty") / n,
        timeout_rate=outcomes.count("timeout") / n,
        mean_time_s=float(np.mean([r["time_s"] for r in reached])) if reached else None,
        path_length_ratio=_stats([r["path_length_ratio"] for r in reached]),
        single_peak_fraction=(sum(r["n_peaks"] == 1 for r in reached) / len(reached)) if reached else None,
        peak_speed_mean=float(np.mean([r["peak_speed"] for r in reached])) if reached else None,
        straight_fraction=_fraction(reached, "straight"),
        bell_shaped_fraction=_fraction(reached, "bell_shaped"),
        **{name: _stats([r[name] for r in reached]) for name in metrics.METRIC_NAMES
           if name != "path_length_ratio"},
    )


def _fraction(rows, key):
    return sum(r[key] for r in rows) / len(rows) if rows else None


def write_rows_csv(path, rows: list):
    if not rows:
        atomic_write_text(path, "")
        return
    columns = list(rows[0])
    lines = [",".join(columns)]
    for r in rows:
        lines.append(",".join(_csv_cell(r[c]) for c in columns))
    atomic_write_text(path, "\n".join(lines) + "\n")


def _csv_cell(value):
    if isinstance(value, float):
        return repr(value)
    return str(value)


def evaluate_run(run_dir, pairs_path=None, n=None, dt=None, json_out=None):
    """``handreach evaluate``: reach the pairs with the run's policy and write the summary
    JSON (default RUN/evaluation.json) and the per-reach CSV beside it.

    Returns (summary, rows, json path, csv path).
    """
    from .policy import Policy
    policy = Policy.load(run_dir)
    config = policy.config
    if n is not None and n < 1:
        raise HandreachError(f"--n {n}: must be at least 1")
    if dt is not None and not (0.0001 <= dt <= 0.1):
        raise HandreachError(f"--dt {dt}: allowed 0.0001..0.1 s")
    dt = config.task.eval_dt if dt is None else dt
    if pairs_path:
        pairs = read_pairs(pairs_path, config)
    else:
        pairs = random_pairs(config, n or config.evaluation.n, config.evaluation.seed)
    json_path = Path(json_out) if json_out else Path(run_dir) / "evaluation.json"
    if not json_path.parent.is_dir():
        raise HandreachError(f"--json {json_path}: folder {json_path.parent} does not exist")
    csv_path = json_path.with_suffix(".csv")
    summary, rows = evaluate_policy(policy.reach, pairs, dt)
    summary["pairs"] = str(pairs_path) if pairs_path else f"random (seed {config.evaluation.seed})"
    write_rows_csv(csv_path, rows)
    atomic_write_text(json_path, json.dumps(summary, indent=2) + "\n")
    return summary, rows, json_path, csv_path
