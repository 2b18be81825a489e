"""A trained policy loaded from a run folder, and the reaches it makes.

``Policy.reach`` runs the compiled greedy rollout (``core.rollout``), the same
arm, sensor, coding and network as training, without exploration or learning.
Figures, evaluation and the comparison with human models all use it.
"""
from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arm import hand_kinematics
from .config import Config
from .core import network as network_core
from .core import task as task_core
from .core import rng as rng_core
from .core import rollout as rollout_core
from .core.task import OUTCOME_NAMES
from .runs import load_checkpoint, load_config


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


class Policy:
    """The learned network of a run, with the run's config and arm."""

    has_value = True   # its critic output V (a baseline's policy has none: ``reachers``)

    def __init__(self, config: Config, w_in: np.ndarray, w_out: np.ndarray):
        self.config = config
        self.w_in = np.ascontiguousarray(w_in, dtype=np.float64)
        self.w_out = np.ascontiguousarray(w_out, dtype=np.float64)
        self.arm_params = config.arm_params()
        self.task_params = config.task_params()

    @classmethod
    def load(cls, run_dir) -> "Policy":
        """Raises HandreachError with a one-line message if the run is missing or corrupt."""
        config = load_config(run_dir)
        ckpt = load_checkpoint(run_dir, config)
        policy = cls(config, ckpt.w_in, ckpt.w_out)
        policy.run_dir = Path(run_dir)
        return policy

    def reach(self, start, target, dt=None, max_time=None) -> Reach:
        """Reach from rest at ``start`` toward ``target`` with step ``dt`` (default: task.eval_dt).

        Under a [stopping] dwell the reach ends where the hand came to rest on
        the target (``core.task.movement_samples``), not after the hold. With
        [noise] in_evaluation the reach is noisy (``noise_stream``)."""
        dt = self.config.task.eval_dt if dt is None else float(dt)
        max_time = self.config.task.max_time if max_time is None else float(max_time)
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
