"""Anything that can reach, loaded from its folder: a run of the paper's learner
(``handreach train``) or a Stable-Baselines3 baseline (``handreach baseline``);
and either folder's learning curve on one axis of environment steps.

Every reacher is a ``policy.Reacher``: ``config``, ``task_params``, ``arm_params``,
``run_dir``, ``kind``, ``description``, ``reach(start, target, dt=None, max_time=None)
-> policy.Reach``, ``evaluate_rows``/``evaluate`` and ``has_value``: True when
``Reach.values`` holds a critic's V (the paper's network; its ``outputs(state,
target)`` gives (V, m1, m2)), False for a baseline (values are NaN and there is no
``outputs``), so value-function figures are skipped there.

``load_any`` is the one loader of a folder: ``Policy.load`` and ``api.Run.load`` are
the paper learner's own, and on a baseline's folder they say so and name this one.
This module needs neither Stable-Baselines3 nor torch.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .baseline_folder import load_reacher, paper_env_steps
from .errors import HandreachError
from .policy import Policy, Reacher
from .runs import LEARNING_FILE, is_baseline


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
    path = Path(run_dir) / LEARNING_FILE
    baseline = is_baseline(run_dir)
    columns = ("env_steps", "train_success", "train_mean_steps") if baseline else ("trials", "success", "mean_steps")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        table = {c: np.array([float(r[c]) for r in rows]) for c in columns}
    except OSError as exc:
        raise HandreachError(f"{path}: cannot read the learning curve ({exc.strerror or exc})") from None
    except (KeyError, TypeError, ValueError, UnicodeDecodeError) as exc:
        raise HandreachError(f"{path}: not a learning curve with columns {', '.join(columns)} "
                             f"({type(exc).__name__}: {exc})") from None
    if baseline:
        return dict(env_steps=table["env_steps"], success=table["train_success"],
                    mean_steps=table["train_mean_steps"])
    return dict(env_steps=paper_env_steps(table), success=table["success"], mean_steps=table["mean_steps"])
