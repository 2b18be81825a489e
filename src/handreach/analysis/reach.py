"""What reaches, and the reaches it makes: ``Reacher`` (the one interface of every learner's
policy) and ``Reach`` (one reach from rest, its states, hand path, torques and values)."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import HandreachError
from ..model.arm import hand_kinematics
from ..model.pairs import check_pairs, check_start_target
from .evaluation import Evaluation, check_dt, evaluate_policy, random_pairs, read_pairs
from .table import Table


@dataclass
class Reach:
    """One greedy reach from rest. Arrays have n + 1 rows (states) or n rows (actions)."""
    start: tuple            # hand start (x, y) [m]
    target: tuple           # target (x, y) [m]
    dt: float               # s
    outcome: str            # 'reached', 'penalty' or 'timeout'
    t: np.ndarray           # (n+1,) s
    states: np.ndarray      # (n+1, 4) theta1, theta2 [rad], dtheta1, dtheta2 [rad/s]
    hand: np.ndarray        # (n+1, 2) m
    hand_velocity: np.ndarray  # (n+1, 2) m/s
    torques: np.ndarray     # (n, 2) N m, applied over [t_k, t_k+1)
    values: np.ndarray      # (n,) critic output V at each state acted on

    @classmethod
    def from_states(cls, start, target, dt, outcome, states, torques, values, params) -> "Reach":
        """A reach from its states, with the hand's path and velocity from the core's kinematics."""
        states = np.asarray(states, dtype=float)
        hand, velocity = hand_kinematics(states, params)
        return cls(start=(float(start[0]), float(start[1])), target=(float(target[0]), float(target[1])),
                   dt=dt, outcome=outcome, t=np.arange(len(states)) * dt, states=states,
                   hand=hand, hand_velocity=velocity, torques=np.asarray(torques, dtype=float),
                   values=np.asarray(values, dtype=float))

    @property
    def speed(self) -> np.ndarray:
        """Tangential hand speed [m/s], (n+1,)."""
        return np.hypot(self.hand_velocity[:, 0], self.hand_velocity[:, 1])

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def reached(self) -> bool:
        return self.outcome == "reached"

    def __repr__(self):
        return (f"Reach({self.outcome}, ({self.start[0]:g}, {self.start[1]:g}) -> ({self.target[0]:g}, "
                f"{self.target[1]:g}), {self.duration:g} s in {len(self.torques)} steps of {self.dt:g} s)")


class Reacher:
    """The one interface of everything that reaches: the paper's ``Policy``, a
    Stable-Baselines3 baseline (``baseline_folder.BaselineReacher``), a policy in memory
    (``baseline_folder.evaluate_model``) and any learner added later.

    Attributes every reacher has: ``config``, ``arm_params``, ``task_params``, ``run_dir``
    (its folder, or None), ``kind`` ("paper", "baseline": the kind of its folder; a new
    learner names its own),
    ``description`` (a few words naming it, e.g. for a report's title) and ``has_value``:
    True when ``Reach.values`` holds a critic's V and ``outputs(state, target)`` gives
    (V, m1, m2); False where there is no critic (the values are NaN), so value-function
    figures are skipped.

    Methods: ``reach`` (one reach from rest; a subclass implements it), ``evaluate_rows``
    (many reaches, their summary and per-reach rows; a subclass may make it faster, with
    the same rows) and ``evaluate`` (the same as an ``Evaluation``, in memory).
    """
    has_value = False
    kind = "reacher"
    description = "a reacher"
    run_dir = None

    def reach(self, start, target, dt=None, max_time=None) -> Reach:
        """Reach from rest at ``start`` toward ``target`` with step ``dt`` (default:
        task.eval_dt), for at most ``max_time`` s (default: task.max_time). A pair out of
        reach or a target outside the visual field is a one-line HandreachError
        (``pairs.check_pair``)."""
        raise NotImplementedError

    def evaluate_rows(self, pairs, dt=None, progress: bool = False):
        """(summary dict, per-reach rows) of reaching every pair of an (n, 4) array (``evaluation``)."""
        return evaluate_policy(self.reach, pairs, self._dt(dt), progress)

    def evaluate(self, pairs=None, *, n=None, dt=None, progress: bool = False):
        """Reach ``pairs`` (an (n, 4) array, a pairs CSV, or None: ``n`` random pairs, default
        evaluation.n, from the config's evaluation seed) and measure the movements, as
        ``handreach.evaluate`` does, but in memory: an ``Evaluation`` whose ``json_path`` and
        ``csv_path`` are None (nothing is written)."""
        config = self.config
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1):
            raise HandreachError(f"n = {n!r}: must be a whole number of at least 1")
        if dt is not None:
            check_dt(dt, "dt =")
        if pairs is None:
            pairs, source = (random_pairs(config, int(n or config.evaluation.n), config.evaluation.seed),
                             f"random (seed {config.evaluation.seed})")
        elif isinstance(pairs, (str, os.PathLike)):
            pairs, source = read_pairs(pairs, config), str(pairs)
        else:
            pairs = check_pairs(pairs, self.arm_params)
            source = f"array of {len(pairs)} pairs"
        summary, rows = self.evaluate_rows(pairs, dt, progress)
        summary["pairs"] = source
        return Evaluation(summary=summary, rows=Table.from_rows(rows), json_path=None, csv_path=None)

    def _dt(self, dt) -> float:
        return self.config.task.eval_dt if dt is None else float(dt)

    def _limits(self, start, target, dt, max_time) -> tuple:
        """(hx, hy, tx, ty), dt, max_time of one reach, the pair checked (``pairs.check_pair``)."""
        pair = check_start_target(start, target, self.arm_params, f"{type(self).__name__}.reach")
        return pair, self._dt(dt), self.config.task.max_time if max_time is None else float(max_time)
