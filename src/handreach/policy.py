"""What reaches, and the reaches it makes: ``Reacher`` (the one interface), ``Policy``
(the paper's learned network, loaded from a run folder) and ``Reach``.

``Policy.reach`` runs the compiled greedy rollout (``core.rollout``), the same
arm, sensor, coding and network as training, without exploration or learning.
Figures, evaluation and the comparison with human models all use it, through the
``Reacher`` interface that a Stable-Baselines3 baseline
(``baseline_folder.BaselineReacher``) and any other learner share, so that no
caller asks which kind it holds.
"""
from __future__ import annotations

import hashlib
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arm import hand_kinematics
from .config import Config
from .errors import HandreachError
from .core import network as network_core
from .core import task as task_core
from .core import rng as rng_core
from .core import rollout as rollout_core
from .core.task import OUTCOME_NAMES
from .pairs import check_start_target
from .runs import load_checkpoint, load_config, refuse_baseline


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
        from .evaluation import evaluate_policy
        return evaluate_policy(self.reach, pairs, self._dt(dt), progress)

    def evaluate(self, pairs=None, *, n=None, dt=None, progress: bool = False):
        """Reach ``pairs`` (an (n, 4) array, a pairs CSV, or None: ``n`` random pairs, default
        evaluation.n, from the config's evaluation seed) and measure the movements, as
        ``handreach.evaluate`` does, but in memory: an ``Evaluation`` whose ``json_path`` and
        ``csv_path`` are None (nothing is written)."""
        from .api import Evaluation, Table
        from .evaluation import check_dt, random_pairs, read_pairs
        from .pairs import check_pairs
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


class Policy(Reacher):
    """The learned network of a run, with the run's config and arm (a ``Reacher``)."""

    has_value = True   # its critic output V
    kind = "paper"
    description = "the paper's learner"

    def __init__(self, config: Config, w_in: np.ndarray, w_out: np.ndarray):
        self.config = config
        self.w_in = np.ascontiguousarray(w_in, dtype=np.float64)
        self.w_out = np.ascontiguousarray(w_out, dtype=np.float64)
        self.arm_params = config.arm_params()
        self.task_params = config.task_params()
        self.run_dir = None

    @classmethod
    def load(cls, run_dir) -> "Policy":
        """The learned network of a run folder written by ``handreach train``, as it was at
        the run's last checkpoint.

        Parameters
        ----------
        run_dir : str or os.PathLike
            The run folder (its config.toml and checkpoint.npz are read).

        Returns
        -------
        Policy

        Raises
        ------
        HandreachError
            One line naming the file, if the run is missing or corrupt; or, for the
            folder of a Stable-Baselines3 baseline, one line saying so and naming
            ``handreach.reachers.load_any``, which loads either kind of folder.
        """
        refuse_baseline(run_dir, "Policy.load")
        config = load_config(run_dir)
        ckpt = load_checkpoint(run_dir, config)
        policy = cls(config, ckpt.w_in, ckpt.w_out)
        policy.run_dir = Path(run_dir)
        return policy

    def __repr__(self):
        where = f"{str(self.run_dir)!r}, " if self.run_dir is not None else ""
        return (f"Policy({where}{self.w_in.shape[0] - 1} inputs, {self.w_in.shape[1]} hidden, "
                f"dt {self.config.task.dt:g} s)")

    def evaluate_rows(self, pairs, dt=None, progress: bool = False):
        """``Reacher.evaluate_rows`` in compiled code (``evaluation.evaluate_learned``): the same rows."""
        from .evaluation import evaluate_learned
        return evaluate_learned(self, pairs, self._dt(dt), progress)

    def reach(self, start, target, dt=None, max_time=None) -> Reach:
        """Reach from rest at ``start`` toward ``target`` with step ``dt`` (default: task.eval_dt).

        Under a [stopping] dwell the reach ends where the hand came to rest on
        the target (``core.task.movement_samples``), not after the hold. With
        [noise] in_evaluation the reach is noisy (``noise_stream``). A start out of reach
        or a target outside the visual field is a one-line HandreachError (``pairs.check_pair``)."""
        (sx, sy, tx, ty), dt, max_time = self._limits(start, target, dt, max_time)
        start, target = (sx, sy), (tx, ty)
        max_steps = task_core.step_count(max_time, dt)
        states = np.zeros((max_steps + 1, 4))
        torques = np.zeros((max_steps, 2))
        values = np.zeros(max_steps)
        params = self.config.rollout_params(dt)
        args = (float(start[0]), float(start[1]), float(target[0]), float(target[1]), dt, max_steps,
                self.w_in, self.w_out, params, self.arm_params, states, torques, values)
        rng = noise_stream(self.config, start, target)
        outcome, n = rollout_core.rollout(*args) if rng is None else rollout_core.rollout(*args, rng)
        k = task_core.movement_samples(outcome, n, params.stopping.dwell_steps)   # the dwell at rest is not movement
        return Reach.from_states(start, target, dt, OUTCOME_NAMES[outcome], states[:k].copy(),
                                 torques[:k - 1].copy(), values[:k - 1].copy(), self.arm_params)

    def outputs(self, state, target):
        """Network outputs (V, m1, m2) at an arm state for a target."""
        n_inputs = self.w_in.shape[0] - 1
        x = np.zeros(n_inputs)
        active = np.zeros(n_inputs, np.int64)
        hidden = np.zeros(self.w_in.shape[1])
        out = np.zeros(network_core.N_OUTPUTS)
        rollout_core.network_outputs(np.asarray(state, dtype=float), float(target[0]), float(target[1]),
                                     self.w_in, self.w_out, self.task_params.sensor, self.arm_params,
                                     x, active, hidden, out)
        return float(out[0]), float(out[1]), float(out[2])
