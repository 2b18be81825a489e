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

from pathlib import Path

import numpy as np

from ..config import Config
from ..core import network as network_core
from ..core import task as task_core
from ..core import rollout as rollout_core
from ..core.task import OUTCOME_NAMES
from ..analysis.evaluation import noise_stream, noisy_evaluation  # noqa: F401  (a reach's noise, re-exported)
from ..analysis.reach import Reach, Reacher  # noqa: F401  (re-exported: every learner's interface)
from .runs import load_checkpoint, load_config, refuse_baseline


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
        from ..analysis.evaluation import evaluate_learned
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
        outcome, n = rollout_core.rollout(*args, rollout_core.NO_NOISE if rng is None else rng)
        k = task_core.movement_samples(outcome, n, params.stopping.dwell_steps)   # the dwell at rest is not movement
        return Reach.from_states(start, target, dt, OUTCOME_NAMES[outcome], states[:k].copy(),
                                 torques[:k - 1].copy(), values[:k - 1].copy(), self.arm_params)

    def outputs(self, state, target):
        """Network outputs (V, m1, m2) at an arm state for a target, as at a reach's start: the
        actuator at rest, nothing held, and with task.clock_seen the clock at 0."""
        n_inputs = self.w_in.shape[0] - 1
        x = np.zeros(n_inputs)
        active = np.zeros(n_inputs, np.int64)
        hidden = np.zeros(self.w_in.shape[1])
        out = np.zeros(network_core.N_OUTPUTS)
        rollout_core.network_outputs(np.asarray(state, dtype=float), float(target[0]), float(target[1]),
                                     self.w_in, self.w_out, self.task_params.sensor, self.arm_params,
                                     x, active, hidden, out)
        return float(out[0]), float(out[1]), float(out[2])
