"""Anything that can reach, loaded from its folder: a run of the paper's learner
(``handreach train``) or a Stable-Baselines3 baseline (``handreach baseline``);
and either folder's learning curve on one axis of environment steps.

Every reacher is a ``analysis.reach.Reacher``: ``config``, ``task_params``, ``arm_params``,
``run_dir``, ``kind``, ``description``, ``reach(start, target, dt=None, max_time=None)
-> analysis.reach.Reach``, ``evaluate_rows``/``evaluate`` and ``has_value``: True when
``Reach.values`` holds a critic's V (the paper's network; its ``outputs(state,
target)`` gives (V, m1, m2)), False for a baseline (values are NaN and there is no
``outputs``), so value-function figures are skipped there.

``load_any`` is the one loader of a folder: ``Policy.load`` and ``api.Run.load`` are
the paper learner's own, and on a baseline's folder they say so and name this one.
This module needs neither Stable-Baselines3 nor torch.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .analysis.evaluation import NOTICE_AFTER_S, check_dt, random_pairs, read_pairs
from .analysis.reach import Reacher
from .config import MAX_PAIRS, check_setting, pairs_memory, said
from .learning.evaluation_files import output_paths, write_outputs
from .model.pairs import check_pairs
from .rl.baseline_folder import load_reacher, paper_env_steps
from .runtime.progress import Waiting
from .errors import HandreachError
from .learning.policy import Policy
from .learning.runs import is_baseline, read_learning


def load_any(run_dir) -> Reacher:
    """The reacher of ``run_dir``: ``baseline_folder.load_reacher`` where the folder holds a
    baseline (``runs.is_baseline``), else ``policy.Policy.load``. A missing or corrupt
    folder is a one-line HandreachError naming the file."""
    if is_baseline(run_dir):
        return load_reacher(run_dir)
    return Policy.load(Path(run_dir))


def has_value(reacher) -> bool:
    """True when ``reacher`` has a critic (``outputs`` and ``Reach.values``); see the module doc."""
    return bool(reacher.has_value)


def learning_curve(run_dir) -> dict:
    """The learning curve of a run or a baseline, like for like: {"env_steps", "success",
    "mean_steps"} as arrays, one entry per row of the folder's learning.csv.

    ``success`` and ``mean_steps`` are those of the training trials or episodes, with
    exploration, since the previous row: the paper learner's learning.csv columns, with
    env_steps from ``baseline_folder.paper_env_steps``; a baseline's train_success and
    train_mean_steps (NaN where no episode ended), against its env_steps.
    """
    baseline = is_baseline(run_dir)
    columns = ("env_steps", "train_success", "train_mean_steps") if baseline else ("trials", "success", "mean_steps")
    table = read_learning(run_dir, columns)
    if baseline:
        return dict(env_steps=table["env_steps"], success=table["train_success"],
                    mean_steps=table["train_mean_steps"])
    return dict(env_steps=paper_env_steps(table), success=table["success"], mean_steps=table["mean_steps"])


# How evaluate_run's errors name its arguments: as the CLI's flags, or as the Python API's
# keywords (``handreach.evaluate``), so that an error names what its caller wrote.
CLI_NAMES = dict(n="--n", dt="--dt", json="--json", pairs="--pairs")
API_NAMES = dict(n="n", dt="dt", json="json_out", pairs="pairs")


def evaluate_run(run_dir, pairs_path=None, n=None, dt=None, json_out=None, progress=False, names=CLI_NAMES):
    """``handreach evaluate``: reach the pairs with the run's policy and write the summary
    JSON (default RUN/evaluation.json) and the per-reach CSV beside it (``output_paths``:
    RUN/evaluation.reaches.csv). ``pairs_path``: a pairs CSV, or an (n, 4) array of pairs
    (``pairs.check_pairs``), or None for random pairs; ``progress``: what it is doing and how
    far, on stderr. ``names``: how errors name the arguments (``CLI_NAMES``, or ``API_NAMES``
    from Python).

    Returns (summary, rows, json path, csv path).
    """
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
