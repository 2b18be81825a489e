"""Anything that can reach, loaded from its folder: a run of the paper's learner
(``handreach train``) or a Stable-Baselines3 baseline (``handreach baseline``).

Every reacher has ``config``, ``task_params``, ``arm_params``, ``run_dir``,
``reach(start, target, dt=None, max_time=None) -> policy.Reach`` and ``has_value``:
True when ``Reach.values`` holds a critic's V (the paper's network; its
``outputs(state, target)`` gives (V, m1, m2)), False for a baseline (values are NaN
and there is no ``outputs``), so value-function figures are skipped there.
"""
from __future__ import annotations

from pathlib import Path

from .baselines import is_baseline, load_reacher


def load_any(run_dir):
    """The reacher of ``run_dir``: ``baselines.load_reacher`` where the folder holds a
    baseline (baseline.json), else ``policy.Policy.load``. A missing or corrupt folder is
    a one-line HandreachError naming the file."""
    if is_baseline(run_dir):
        return load_reacher(run_dir)
    from .policy import Policy
    return Policy.load(Path(run_dir))


def has_value(reacher) -> bool:
    """True when ``reacher`` has a critic (``outputs`` and ``Reach.values``); see the module doc."""
    return bool(getattr(reacher, "has_value", True))
