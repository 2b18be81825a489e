"""Change one setting, rerun many seeds: ``handreach sweep``.

Each (value, seed) is an ordinary run folder DIR/<key>=<value>/seed<S> trained
and evaluated with the same code as ``train`` and ``evaluate``; a finished run
found there is reused, so an interrupted sweep picks up where it stopped.
"""
from __future__ import annotations

import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from .config import Config, parse_assignment
from .errors import HandreachError
from .files import atomic_write_text

COLUMNS = ("value", "seed", "success_rate", "penalty_rate", "timeout_rate", "mean_time_s",
           "path_length_ratio_median", "single_peak_fraction", "straight_fraction", "bell_shaped_fraction",
           "final_block_success", "trials", "wall_seconds")


def parse_vary(text: str | None):
    """'learner.zeta=0.5,1,2' -> ('learner.zeta', [0.5, 1.0, 2.0]); None -> (None, [None])."""
    if text is None:
        return None, [None]
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise HandreachError(f"--vary {text!r}: expected section.key=v1,v2,..., e.g. learner.zeta=0.5,1,2")
    values = [parse_assignment(f"{key}={part}", "--vary")[1] for part in raw.split(",") if part.strip()]
    if not values:
        raise HandreachError(f"--vary {text!r}: give at least one value, e.g. learner.zeta=0.5,1,2")
    return key, values


def plan(base: Config, key, values, seeds, trials):
    """The (folder name, config) of every run, validated before any is started."""
    runs = []
    for value in values:
        config = base if key is None else base.replace(*_split_key(key), value=value)
        for seed in seeds:
            c = config.replace("training", seed=seed, **({"trials": trials} if trials else {}))
            name = ("base" if key is None else f"{key}={value}") + f"/seed{seed}"
            runs.append((name, value, c))
    return runs


def _split_key(key):
    section, _, name = key.partition(".")
    return section, name


def run_one(out: str, config_toml: str, n_eval: int) -> dict:
    """Train (or reuse) and evaluate one run; runs in a worker process."""
    import tomllib

    from .evaluation import evaluate_run
    from .training import train
    config = Config.from_dict(tomllib.loads(config_toml))
    path = Path(out)
    info_path = path / "train.json"
    info = json.loads(info_path.read_text()) if info_path.is_file() else {}
    if not (info.get("finished") and info.get("trials") == config.training.trials):
        info = train(path, config, resume=(path / "checkpoint.npz").exists(), progress=False)
    summary, _, _, _ = evaluate_run(path, n=n_eval)
    last = (path / "learning.csv").read_text().splitlines()[-1].split(",")
    return dict(success_rate=summary["success_rate"], penalty_rate=summary["penalty_rate"],
                timeout_rate=summary["timeout_rate"], mean_time_s=summary["mean_time_s"],
                path_length_ratio_median=summary["path_length_ratio"]["median"],
                single_peak_fraction=summary["single_peak_fraction"],
                straight_fraction=summary["straight_fraction"], bell_shaped_fraction=summary["bell_shaped_fraction"],
                final_block_success=float(last[2]),
                trials=info["trials"], wall_seconds=info["wall_seconds"])


def sweep(out, base: Config, key, values, seeds, trials=None, jobs=1, n_eval=1000, echo=print) -> list[dict]:
    out = Path(out)
    runs = plan(base, key, values, seeds, trials)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    context = get_context("spawn")  # a fresh interpreter per worker: no state shared with numba
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = [(name, value, c, pool.submit(run_one, str(out / name), c.to_toml(), n_eval))
                   for name, value, c in runs]
        for name, value, c, future in futures:
            result = future.result()
            row = dict(value=value, seed=c.training.seed, **result)
            rows.append(row)
            echo(f"{name}: success {100 * row['success_rate']:.1f}% (final block {100 * row['final_block_success']:.1f}%)")
    lines = [",".join(COLUMNS)] + [",".join(_cell(r[c]) for c in COLUMNS) for r in rows]
    atomic_write_text(out / "sweep.csv", "\n".join(lines) + "\n")
    atomic_write_text(out / "sweep.md", summary_markdown(key, rows))
    return rows


def _cell(v):
    return "" if v is None else (repr(float(v)) if isinstance(v, float) else str(v))


def summary_markdown(key, rows) -> str:
    """Per value: success rate over the seeds (mean, min, max) and the means of the movement summaries."""
    head = (f"| {key or 'config'} | seeds | success mean | success min | success max | mean time s | "
            f"path ratio median | straight | bell-shaped |")
    lines = [head, "|" + "---|" * 9]
    for value in dict.fromkeys(r["value"] for r in rows):
        group = [r for r in rows if r["value"] == value]
        s = [r["success_rate"] for r in group]

        def mean_of(name):
            return _mean([r[name] for r in group if r[name] is not None])
        lines.append(f"| {'base' if value is None else value} | {len(group)} | {100 * statistics.mean(s):.1f}% | "
                     f"{100 * min(s):.1f}% | {100 * max(s):.1f}% | {mean_of('mean_time_s'):.3f} | "
                     f"{mean_of('path_length_ratio_median'):.3f} | {100 * mean_of('straight_fraction'):.1f}% | "
                     f"{100 * mean_of('bell_shaped_fraction'):.1f}% |")
    return "\n".join(lines) + "\n"


def _mean(values):
    return statistics.mean(values) if values else math.nan
