"""A Stable-Baselines3 baseline's folder read back as a reacher, and any policy in memory
evaluated like the paper's learner. Needs neither Stable-Baselines3 nor torch
(training them is ``handreach.rl.baselines``) and loads no pickle.

DIR/ (written by ``handreach baseline``, ``baselines.run_baseline``)
  baseline.json    algorithm, settings, steps, seconds, versions (written last: marks a complete baseline)
  config.toml      the config the environment ran
  policy.npz       the policy's weights under their torch names, '.' written '/' (plain arrays)
  model.zip        SB3's own save (for SB3; handreach never reads it)
  learning.csv     the learning curve (``baselines.CURVE_COLUMNS``)
  evaluation.json, evaluation.csv   its evaluation, as ``handreach evaluate DIR`` writes them

Reaching: every pair is reached from rest by the policy acting deterministically in
``HandReachVectorEnv`` (the same environment it trained in, at the reach's dt), many
arms at once (``reach_pairs``). ``NumpyPolicy`` runs the saved weights without torch,
each observation's arithmetic independent of the others in its batch, so that a pair
gets the same reach alone (``reach``) or among a thousand (``evaluate_rows``).
SB3 policies have no critic output comparable to the paper's V, so ``Reach.values``
is NaN and ``has_value`` is False.
"""
from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np

from ..config import Config
from ..core import mlp as mlp_core
from ..core import task as task_core
from ..core import sensor as sensor_core
from ..core.sensor import N_INPUTS, N_LOCAL
from ..core.task import OUTCOME_NAMES, PENALTY, REACHED, TIMEOUT
from ..errors import HandreachError
from ..analysis.reach import Reach, Reacher
from ..learning.evaluation_files import reaches_path, write_outputs
from ..learning.runs import BASELINE_FILE, LEARNING_FILE, is_baseline, load_config, read_learning
from ..runtime.files import atomic_write_text

__all__ = ["ALGOS", "BASELINE_FILE", "BaselineReacher", "NumpyPolicy", "PolicyReacher", "evaluate_model",
           "is_baseline", "load_reacher", "paper_env_steps", "reach_pairs"]

ALGOS = ("ppo", "sac")
READ_ALGOS = ALGOS + ("gradient",)   # 'gradient': a controller trained through the arm (handreach.gradient)
MODEL_FILE = "model.zip"
WEIGHTS_FILE = "policy.npz"
EVALUATION_FILE = "evaluation.json"
NORMALIZE_PREFIX = "vec_normalize/"   # policy.npz: the observation statistics of SB3's VecNormalize
CHUNK = 100   # pairs reached at once in an evaluation: a live progress bar, and few Python steps per reach
# A gradient controller's time inputs (gradient.clock, the index saved as 'clock/mode') and its GRU's arrays.
CLOCKS = ("none", "elapsed", "elapsed+left")
CLOCK_PREFIX, GRU_PREFIX = "clock/", "gru/"
GRU_NAMES = ("weight_ih", "weight_hh", "bias_ih", "bias_hh")
# A recurrent PPO's actor LSTM (sb3-contrib's MlpLstmPolicy, ppo.policy = 'lstm'): torch's nn.LSTM of one
# layer, under its state-dict names; the critic's own LSTM ('lstm_critic/') is not run.
LSTM_PREFIX = "lstm_actor/"
LSTM_NAMES = ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0")


# ---- reaching with any policy -------------------------------------------------
def reach_pairs(predict, config: Config, pairs: np.ndarray, dt: float, max_steps: int | None = None) -> list[Reach]:
    """Reach every pair from rest with ``predict(obs (n, 65)) -> actions (n, 2)``, all arms at
    once, for at most ``max_steps`` steps (default: task.max_time / dt). A policy with a time
    input or a memory has ``begin(n, dt)``, which gives the ``predict`` of n reaches starting
    now (its step count and hidden state zero; ``NumpyPolicy.begin``): every arm here starts at
    step 0 and its rows stop when it ends, so one ``begin`` serves the whole batch. The pairs are not
    checked here (``pairs.check_pairs`` is the caller's). Reaches are without motor noise
    (a noisy config's baseline is evaluated on the noise-free plant), so that a pair's reach
    is the same alone or in a batch."""
    from .vector import HandReachVectorEnv
    pairs = np.asarray(pairs, dtype=float)
    n = len(pairs)
    if max_steps is None:
        max_steps = task_core.step_count(config.task.max_time, dt)
    env = HandReachVectorEnv(n, config, dt=dt, max_episode_steps=max_steps, motor_noise=False)
    # A pairs file may start on the target itself (check_pair: the reach ends at once); the env's reset may not.
    obs, _ = env._reset(None, {"start": pairs[:, :2], "target": pairs[:, 2:]}, equal=True)
    states = np.zeros((max_steps + 1, n, 4))
    torques = np.zeros((max_steps, n, 2))
    states[0] = env.states
    alive = np.ones(n, np.bool_)
    lengths = np.full(n, max_steps)
    outcomes = np.full(n, TIMEOUT)
    act = predict.begin(n, dt) if callable(getattr(predict, "begin", None)) else predict
    for k in range(max_steps):
        actions = np.asarray(act(obs), dtype=np.float64).reshape(n, 2)
        obs, rewards, terminated, truncated, infos = env.step(actions)
        torques[k] = env.torques   # the environment's one clip-and-scale (core.task.action_torque)
        # Arms that ended are autoreset by the next step: their rows stop here.
        states[k + 1, alive] = env.states[alive]
        ended = alive & (terminated | truncated)
        outcomes[ended & terminated & infos["is_success"]] = REACHED
        outcomes[ended & terminated & ~infos["is_success"]] = PENALTY
        lengths[ended] = k + 1
        alive &= ~ended
        if not alive.any():
            break
    p = env.config.arm_params()
    reaches = []
    for i in range(n):
        m = lengths[i]
        reaches.append(Reach.from_states(pairs[i, :2], pairs[i, 2:], dt, OUTCOME_NAMES[outcomes[i]],
                                         states[:m + 1, i].copy(), torques[:m, i].copy(), np.full(m, np.nan), p))
    return reaches


class PolicyReacher(Reacher):
    """Any policy ``predict(obs (n, 65)) -> actions (n, 2)`` in [-1, 1] as a ``analysis.reach.Reacher``,
    reaching through the environment (``reach_pairs``); no value function."""
    has_value = False
    kind = "baseline"

    def __init__(self, config: Config, predict, description: str = "a policy in memory", run_dir=None):
        self.config = config
        self.predict = predict
        self.description = description
        self.arm_params = config.arm_params()
        self.task_params = config.task_params()
        self.run_dir = None if run_dir is None else Path(run_dir)

    def __repr__(self):
        return f"{type(self).__name__}({self.description}" + (f", {str(self.run_dir)!r})" if self.run_dir else ")")

    def reach(self, start, target, dt=None, max_time=None) -> Reach:
        """Reach from rest at ``start`` toward ``target`` with step ``dt`` (default: task.eval_dt),
        acting deterministically, for at most ``max_time`` s (default: task.max_time)."""
        pair, dt, max_time = self._limits(start, target, dt, max_time)
        return reach_pairs(self.predict, self.config, np.array([pair]), dt, task_core.step_count(max_time, dt))[0]

    def evaluate_rows(self, pairs, dt=None, progress: bool = False):
        """``Reacher.evaluate_rows``, ``CHUNK`` pairs reached at once: the rows of reaching them one by one."""
        from ..analysis.evaluation import evaluate_policy
        dt = self._dt(dt)
        pairs = np.asarray(pairs, dtype=float).reshape(-1, 4)
        batch, asked = [], [0]

        def reach_fn(start, target, _dt):
            # evaluate_policy asks for the pairs in order: reach the next CHUNK when its first is asked for.
            i = asked[0]
            asked[0] += 1
            if i % CHUNK == 0:
                batch[:] = reach_pairs(self.predict, self.config, pairs[i:i + CHUNK], dt)
            return batch[i % CHUNK]

        return evaluate_policy(reach_fn, pairs, dt, progress)


class NumpyPolicy:
    """The deterministic action of an SB3 ``MlpPolicy`` from its saved weights, without torch.

    PPO: tanh hidden layers (``mlp_extractor/policy_net``), then ``action_net``; the
    action is the Gaussian's mean clipped to [-1, 1] (SB3's ``predict``). SAC: ReLU
    hidden layers (``actor/latent_pi``), then ``actor/mu``, squashed by tanh. 'gradient' (a
    controller trained through the arm, ``handreach.gradient``): tanh hidden layers
    (``policy/<i>``), then ``action``, squashed by tanh. ``n_inputs``: the observation's
    width (``Config.n_inputs``: 85 with [actuator] seen).

    Observation normalisation (a model trained behind SB3's ``VecNormalize``, saved by
    ``rl.own_model.save_model_folder``): the arrays ``NORMALIZE_KEYS`` (the running mean
    and variance of the observations, ``clip_obs``, ``epsilon`` and ``norm_obs``); where
    ``norm_obs`` is true every observation becomes
    ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` in float64, then
    float32, as ``VecNormalize.normalize_obs`` computes it at inference.

    Every array is checked (``weights`` as ``load_reacher`` read them from policy.npz,
    named ``source`` in errors): numbers only, each key one this layout knows (its layers,
    the normalisation, and the SB3 arrays it does not run: ``UNUSED``), 2-D weights and
    1-D biases whose shapes chain from ``n_inputs`` to the 2 actions, all finite; anything
    else is a one-line HandreachError naming the file, the key and what is expected.

    Each layer is float32 in and out, as torch computes it, its product in compiled code
    one row at a time (``core.mlp.dense``): a BLAS product may round a row differently
    with the batch it is in, and this keeps one observation's action the same in any batch.

    A 'gradient' controller may have a clock and a memory (gradient.clock, gradient.policy):
    ``CLOCK_KEYS`` (the mode, an index into ``CLOCKS``; the horizon and the reach's time
    [s]; the localisation's shape, ``core.sensor.TRIANGLE`` or ``GAUSSIAN``) append the time
    since the reach began, localised over [0, horizon], and with 'elapsed+left' the time to
    go, reach_time - t over [0, reach_time], to the observation (10 fields each, as
    ``core.sensor.localize_into`` codes them); ``gru/weight_ih``, ``weight_hh``, ``bias_ih``,
    ``bias_hh`` (torch's ``GRUCell``, rows r, z, n) replace the hidden layers by a GRU cell
    before the head, its hidden state zero at the reach's start. Such a policy acts through
    ``begin(n, dt)``, which keeps each arm's step count (the time is step x dt) and hidden
    state; calling it on bare observations is an error.

    A PPO or SAC policy has no clock arrays: its time input is the task's (task.clock_seen),
    which the observations of ``reach_pairs`` carry as they did in training (the env is made
    from the run's config, ``n_inputs`` wide). A PPO policy may have a memory (ppo.policy =
    'lstm', sb3-contrib's ``MlpLstmPolicy``):
    ``lstm_actor/weight_ih_l0``, ``weight_hh_l0``, ``bias_ih_l0``, ``bias_hh_l0`` (torch's
    ``nn.LSTM`` of one layer, rows i, f, g, o), run on the observation before the hidden
    layers, its hidden and cell states zero at the reach's start; ``lstm_critic/...`` is
    the critic's and not run.
    """
    LAYOUT = {"ppo": ("mlp_extractor/policy_net/", "action_net/", "tanh"),
              "sac": ("actor/latent_pi/", "actor/mu/", "relu"),
              "gradient": ("policy/", "action/", "tanh")}
    # Arrays of an SB3 state dict that the deterministic action does not use (the critic,
    # the exploration noise): known, so accepted, and not read.
    UNUSED = {"ppo": ("log_std", "mlp_extractor/value_net/", "value_net/", "lstm_critic/"),
              "sac": ("actor/log_std/", "critic/", "critic_target/"),
              "gradient": ()}
    CLOCK_KEYS = (f"{CLOCK_PREFIX}mode", f"{CLOCK_PREFIX}horizon", f"{CLOCK_PREFIX}reach_time",
                  f"{CLOCK_PREFIX}shape")
    NORMALIZE_KEYS = (f"{NORMALIZE_PREFIX}obs_rms/mean", f"{NORMALIZE_PREFIX}obs_rms/var",
                      f"{NORMALIZE_PREFIX}clip_obs", f"{NORMALIZE_PREFIX}epsilon", f"{NORMALIZE_PREFIX}norm_obs")

    def __init__(self, algo: str, weights: dict, source: str = WEIGHTS_FILE, n_inputs: int = N_INPUTS):
        if algo not in self.LAYOUT:
            raise HandreachError(f"{source}: algo {algo!r} is not allowed; allowed: {', '.join(READ_ALGOS)}")
        self.algo = algo
        self.source = source
        hidden_prefix, head_prefix, activation = self.LAYOUT[algo]
        self.squash = algo != "ppo"
        arrays = {key: self._numbers(key, value) for key, value in weights.items()}
        self.clock = self.gru = self.lstm = None
        if algo == "gradient":     # the one learner whose policy codes a time of its own (gradient.clock)
            self.clock = self._clock(arrays)
            arrays = {k: v for k, v in arrays.items() if not k.startswith(CLOCK_PREFIX)}
            self.gru = self._gru(arrays, n_inputs + self.clock_width)
            arrays = {k: v for k, v in arrays.items() if not k.startswith(GRU_PREFIX)}
        if algo == "ppo":   # no clock of its own: its time input is in the observation (task.clock_seen)
            self.lstm = self._lstm(arrays, n_inputs)
            arrays = {k: v for k, v in arrays.items() if not k.startswith(LSTM_PREFIX)}
        hidden = {}     # index -> {"weight", "bias"}
        head = {}
        for key in arrays:
            if key.startswith(hidden_prefix):
                index, _, part = key[len(hidden_prefix):].partition("/")
                if not re.fullmatch(r"[0-9]+", index) or part not in ("weight", "bias"):
                    raise HandreachError(f"{source}: unknown array '{key}' (a hidden layer's arrays are "
                                         f"'{hidden_prefix}<i>/weight' and '{hidden_prefix}<i>/bias', "
                                         f"<i> a whole number)")
                hidden.setdefault(int(index), {})[part] = key
            elif key.startswith(head_prefix):
                part = key[len(head_prefix):]
                if part not in ("weight", "bias"):
                    raise HandreachError(f"{source}: unknown array '{key}' (the action layer's arrays are "
                                         f"'{head_prefix}weight' and '{head_prefix}bias')")
                head[part] = key
            elif not (key in self.NORMALIZE_KEYS or self._unused(algo, key)):
                known = [f"{hidden_prefix}<i>/weight|bias", f"{head_prefix}weight|bias",
                         f"{NORMALIZE_PREFIX}...", *(u + ("..." if u.endswith("/") else "")
                                                     for u in self.UNUSED[algo])]
                raise HandreachError(f"{source}: unknown array '{key}' for a {algo.upper()} policy "
                                     f"(expected: {', '.join(known)})")
        names = [f"{hidden_prefix}{i}/" for i in sorted(hidden)] + [head_prefix]
        self.layers = []
        width, fed_by = n_inputs, f"the observation ({n_inputs} inputs, the config's n_inputs)"
        if self.clock is not None:
            width += self.clock_width
            fed_by = f"the observation ({n_inputs} inputs, the config's n_inputs) and the clock ({self.clock_width})"
        if self.gru is not None:
            if hidden:
                raise HandreachError(f"{source}: corrupt policy (both '{GRU_PREFIX}...' and '{hidden_prefix}"
                                     f"{min(hidden)}/...' arrays; expected a GRU or hidden layers, not both)")
            width = self.gru[-1]
            fed_by = f"the {width} units of '{GRU_PREFIX}weight_hh'"
        if self.lstm is not None:    # sb3-contrib: the LSTM's output feeds the hidden layers
            width = self.lstm[-1]
            fed_by = f"the {width} units of '{LSTM_PREFIX}weight_hh_l0'"
        for name in names:
            for part in ("weight", "bias"):
                if name + part not in arrays:
                    raise HandreachError(f"{source}: not a {algo.upper()} policy (no '{name}{part}' array)")
            w, b = arrays[name + "weight"], arrays[name + "bias"]
            if w.ndim != 2 or w.shape[0] < 1 or w.shape[1] != width:
                raise HandreachError(f"{source}: corrupt policy ('{name}weight' is {list(w.shape)}, expected a "
                                     f"2-D weight [outputs, {width}] fed by {fed_by})")
            if b.shape != (w.shape[0],):
                raise HandreachError(f"{source}: corrupt policy ('{name}bias' is {list(b.shape)}, expected a "
                                     f"1-D bias [{w.shape[0]}], the outputs of '{name}weight')")
            for key, value in ((name + "weight", w), (name + "bias", b)):
                if not np.all(np.isfinite(value)):
                    raise HandreachError(f"{source}: corrupt policy ('{key}' holds NaN or infinity, "
                                         f"expected finite numbers)")
            w, b = w.astype(np.float32), b.astype(np.float32)
            # float64 copies of the float32 numbers: each product x * w is exact in float64.
            self.layers.append((np.ascontiguousarray(w.T, dtype=np.float64), b.astype(np.float64), activation))
            width, fed_by = w.shape[0], f"the {w.shape[0]} outputs of '{name}weight'"
        if width != 2:
            raise HandreachError(f"{source}: corrupt policy ('{head_prefix}weight' has {width} outputs, "
                                 f"expected 2: the two torques)")
        w, b, _ = self.layers[-1]   # the action layer: SAC squashes it by tanh, PPO clips it (below)
        self.layers[-1] = (w, b, "tanh" if self.squash else "linear")
        self.normalization = self._normalization(arrays, n_inputs)

    @property
    def memory_width(self) -> int:
        """Values of an arm's memory between two steps: a GRU's hidden state, an LSTM's hidden and
        cell states side by side; 0 without a memory."""
        if self.gru is not None:
            return self.gru[-1]
        return 0 if self.lstm is None else 2 * self.lstm[-1]

    @property
    def clock_width(self) -> int:
        return 0 if self.clock is None else N_LOCAL * (2 if self.clock[0] == 2 else 1)

    def _clock(self, arrays: dict):
        """(mode, horizon, reach_time, shape) of the clock arrays, or None where there are none (or mode 0)."""
        present = [k for k in arrays if k.startswith(CLOCK_PREFIX)]
        if not present:
            return None
        for key in present:
            if key not in self.CLOCK_KEYS:
                raise HandreachError(f"{self.source}: unknown array '{key}' (a clock's arrays are "
                                     f"{', '.join(self.CLOCK_KEYS)})")
        missing = [k for k in self.CLOCK_KEYS if k not in arrays]
        if missing:
            raise HandreachError(f"{self.source}: corrupt clock (has '{present[0]}' but no '{missing[0]}'; "
                                 f"expected all of {', '.join(self.CLOCK_KEYS)})")
        mode_key, horizon_key, reach_key, shape_key = self.CLOCK_KEYS
        values = {k: arrays[k] for k in self.CLOCK_KEYS}
        for key, value in values.items():
            if value.shape != () or not np.isfinite(value):
                raise HandreachError(f"{self.source}: corrupt clock ('{key}' is {value.tolist() if value.size < 5 else list(value.shape)}, "
                                     f"expected one finite number)")
        mode, horizon, reach_time, shape = (values[mode_key], float(values[horizon_key]), float(values[reach_key]),
                                            values[shape_key])
        if mode.dtype.kind not in "iu" or not 0 <= int(mode) < len(CLOCKS):
            raise HandreachError(f"{self.source}: corrupt clock ('{mode_key}' is {mode.tolist()}, expected "
                                 f"{', '.join(f'{i} ({c})' for i, c in enumerate(CLOCKS))})")
        if shape.dtype.kind not in "iu" or int(shape) not in (sensor_core.TRIANGLE, sensor_core.GAUSSIAN):
            raise HandreachError(f"{self.source}: corrupt clock ('{shape_key}' is {shape.tolist()}, expected "
                                 f"{sensor_core.TRIANGLE} (triangle) or {sensor_core.GAUSSIAN} (gaussian))")
        if not horizon > 0 or (int(mode) == 2 and not 0 < reach_time):
            raise HandreachError(f"{self.source}: corrupt clock ('{horizon_key}' {horizon}, '{reach_key}' "
                                 f"{reach_time}; expected a horizon > 0 and, for elapsed+left, a reach time > 0)")
        return None if int(mode) == 0 else (int(mode), horizon, reach_time, int(shape))

    def _gru(self, arrays: dict, width: int):
        """(weight_ih.T, bias_ih, weight_hh.T, bias_hh as float64 copies of the float32 numbers, units)
        of the GRU arrays, or None where there are none."""
        return self._recurrent(arrays, width, GRU_PREFIX, GRU_NAMES, "a GRU", "r, z, n", "")

    def _lstm(self, arrays: dict, width: int):
        """(weight_ih.T, bias_ih, weight_hh.T, bias_hh as float64 copies of the float32 numbers, units)
        of the actor LSTM's arrays, or None where there are none."""
        return self._recurrent(arrays, width, LSTM_PREFIX, LSTM_NAMES, "an LSTM", "i, f, g, o", ": one layer")

    def _recurrent(self, arrays: dict, width: int, prefix: str, suffixes, kind: str, rows: str, layers: str):
        """The checked arrays of one recurrent cell (torch's names and gate rows ``rows``), as ``_gru``."""
        present = [k for k in arrays if k.startswith(prefix)]
        if not present:
            return None
        name = kind.split()[1]
        names = [f"{prefix}{n}" for n in suffixes]
        for key in present:
            if key not in names:
                raise HandreachError(f"{self.source}: unknown array '{key}' ({kind}'s arrays are {', '.join(names)}"
                                     f"{layers})")
        missing = [k for k in names if k not in arrays]
        if missing:
            raise HandreachError(f"{self.source}: corrupt {name} (has '{present[0]}' but no '{missing[0]}'; "
                                 f"expected all of {', '.join(names)})")
        w_ih, w_hh, b_ih, b_hh = (arrays[k] for k in names)
        gates = len(rows.split(", "))
        units = w_hh.shape[1] if w_hh.ndim == 2 else 0
        want = {names[0]: (gates * units, width), names[1]: (gates * units, units), names[2]: (gates * units,),
                names[3]: (gates * units,)}
        for key, shape in want.items():
            if units < 1 or arrays[key].shape != shape:
                raise HandreachError(f"{self.source}: corrupt {name} ('{key}' is {list(arrays[key].shape)}, expected "
                                     f"{list(shape) if units else f'[{gates} x units, units]'}: rows {rows} of "
                                     f"{units or 'its'} units, fed by {width} inputs)")
            if not np.all(np.isfinite(arrays[key])):
                raise HandreachError(f"{self.source}: corrupt {name} ('{key}' holds NaN or infinity, expected finite "
                                     f"numbers)")

        def exact(a):   # float64 copies of the float32 numbers: each product is exact in float64
            return np.ascontiguousarray(a.astype(np.float32), dtype=np.float64)
        return exact(w_ih.T), exact(b_ih), exact(w_hh.T), exact(b_hh), units

    @staticmethod
    def _unused(algo: str, key: str) -> bool:
        return any(key == u or (u.endswith("/") and key.startswith(u)) for u in NumpyPolicy.UNUSED[algo])

    def _numbers(self, key, value) -> np.ndarray:
        """``value`` as an array of real numbers (``norm_obs``: a flag); else a one-line error naming ``key``."""
        if not isinstance(key, str):
            raise HandreachError(f"{self.source}: array name {key!r} is not a string")
        try:
            array = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise HandreachError(f"{self.source}: corrupt policy ('{key}' is not an array: {exc})") from None
        if key == self.NORMALIZE_KEYS[-1]:
            if array.dtype != np.bool_ or array.shape != ():
                raise HandreachError(f"{self.source}: corrupt policy ('{key}' is {array.dtype} {list(array.shape)}, "
                                     f"expected one true/false flag)")
            return array
        if array.dtype == np.bool_ or not (np.issubdtype(array.dtype, np.floating)
                                           or np.issubdtype(array.dtype, np.integer)):
            raise HandreachError(f"{self.source}: corrupt policy ('{key}' holds {array.dtype} values, "
                                 f"expected real numbers)")
        return array

    def _normalization(self, arrays: dict, n_inputs: int):
        """(mean, sqrt(var + epsilon), clip_obs) as float64 where the observations are normalised, else None."""
        present = [k for k in self.NORMALIZE_KEYS if k in arrays]
        if not present:
            return None
        missing = [k for k in self.NORMALIZE_KEYS if k not in arrays]
        if missing:
            raise HandreachError(f"{self.source}: corrupt normalisation (has '{present[0]}' but no '{missing[0]}'; "
                                 f"expected all of {', '.join(self.NORMALIZE_KEYS)})")
        mean_key, var_key, clip_key, eps_key, flag_key = self.NORMALIZE_KEYS
        for key in (mean_key, var_key):
            value = arrays[key]
            if value.shape != (n_inputs,) or not np.all(np.isfinite(value)):
                raise HandreachError(f"{self.source}: corrupt normalisation ('{key}' is {list(value.shape)}, "
                                     f"expected [{n_inputs}] finite numbers, one per input)")
        for key, low in ((clip_key, "> 0"), (eps_key, ">= 0")):
            value = arrays[key]
            if value.shape != () or not np.isfinite(value) or not (value > 0 if low == "> 0" else value >= 0):
                raise HandreachError(f"{self.source}: corrupt normalisation ('{key}' is "
                                     f"{value.tolist() if value.size < 5 else list(value.shape)}, "
                                     f"expected one finite number {low})")
        var, eps = arrays[var_key].astype(np.float64), np.float64(arrays[eps_key])
        if np.any(var < 0) or np.any(var + eps <= 0):
            raise HandreachError(f"{self.source}: corrupt normalisation ('{var_key}' has a negative variance, "
                                 f"or a zero one with '{eps_key}' 0; expected var >= 0 and var + epsilon > 0)")
        if not bool(arrays[flag_key]):
            return None
        return arrays[mean_key].astype(np.float64), np.sqrt(var + eps), float(arrays[clip_key])

    def normalize(self, obs) -> np.ndarray:
        """``obs`` as the policy's first layer sees it: normalised as ``VecNormalize.normalize_obs``
        does (float64 arithmetic, then float32) where the policy was saved with its statistics."""
        if self.normalization is None:
            return obs
        mean, scale, clip = self.normalization
        return np.clip((np.asarray(obs) - mean) / scale, -clip, clip).astype(np.float32)

    def __call__(self, obs) -> np.ndarray:
        """Actions (n, 2) for observations (n, 65)."""
        if self.clock is not None or self.memory_width:
            raise HandreachError(f"{self.source}: this policy has a clock or a GRU or an LSTM, so it acts on a "
                                 f"reach's steps in order: policy.begin(n, dt) gives the predict of n reaches "
                                 f"starting now")
        x = np.ascontiguousarray(self.normalize(obs), dtype=np.float32)
        x = x.reshape(-1, x.shape[-1]) if x.ndim else x
        return self._layers(x)

    def begin(self, n: int, dt: float):
        """The ``predict(obs (n, 65)) -> actions (n, 2)`` of n reaches starting now at step ``dt``
        [s] (``Episode``); a policy with neither clock nor memory is its own."""
        if self.clock is None and not self.memory_width:
            return self
        return Episode(self, n, dt)

    def act(self, obs, steps, dt: float, hidden):
        """(actions (n, 2), next hidden state) for observations (n, 65) at steps ``steps`` (n,)
        of reaches at step ``dt`` [s], ``hidden`` (n, ``memory_width``) float32 the GRU's or the
        LSTM's state (None without one)."""
        x = np.ascontiguousarray(self.normalize(obs), dtype=np.float32)
        x = x.reshape(-1, x.shape[-1])
        if self.clock is not None:
            x = np.ascontiguousarray(np.hstack([x, self.clock_inputs(np.asarray(steps) * float(dt))
                                                .astype(np.float32)]))
        if self.gru is not None:
            hidden = self.gru_step(x, hidden)
            x = hidden
        elif self.lstm is not None:
            hidden = self.lstm_step(x, hidden)
            x = np.ascontiguousarray(hidden[:, :self.lstm[-1]])
        return self._layers(x), hidden

    def clock_inputs(self, t) -> np.ndarray:
        """(n, 10 or 20) float64: the clock's codes of the times ``t`` (n,) [s] since the reaches began."""
        mode, horizon, reach_time, shape = self.clock
        t = np.asarray(t, dtype=np.float64)
        parts = [localize_rows(t, 0.0, horizon, shape)]
        if mode == 2:
            parts.append(localize_rows(reach_time - t, 0.0, reach_time, shape))
        return np.hstack(parts)

    def gru_step(self, x, h) -> np.ndarray:
        """torch's ``GRUCell`` on float32 inputs ``x`` (n, k) and state ``h`` (n, units), in float32:
        r = sigmoid(W_ir x + b_ir + W_hr h + b_hr), z = sigmoid(W_iz x + b_iz + W_hz h + b_hz),
        n = tanh(W_in x + b_in + r * (W_hn h + b_hn)), h' = (1 - z) * n + z * h."""
        w_ih, b_ih, w_hh, b_hh, units = self.gru
        h = np.ascontiguousarray(h, dtype=np.float32)
        gi = np.empty((len(x), 3 * units), np.float32)
        gh = np.empty((len(x), 3 * units), np.float32)
        mlp_core.dense(x, w_ih, b_ih, False, gi)
        mlp_core.dense(h, w_hh, b_hh, False, gh)
        u = units
        r = 1.0 / (1.0 + np.exp(-(gi[:, :u] + gh[:, :u])))
        z = 1.0 / (1.0 + np.exp(-(gi[:, u:2 * u] + gh[:, u:2 * u])))
        n = np.tanh(gi[:, 2 * u:] + r * gh[:, 2 * u:])
        return np.ascontiguousarray((1.0 - z) * n + z * h, dtype=np.float32)

    def lstm_step(self, x, state) -> np.ndarray:
        """torch's one-layer ``nn.LSTM`` for one step on float32 inputs ``x`` (n, k) and ``state``
        (n, 2 units), the hidden state h then the cell state c, in float32: with
        g = W_ih x + b_ih + W_hh h + b_hh in rows i, f, g, o, c' = sigmoid(f) * c + sigmoid(i) * tanh(g),
        h' = sigmoid(o) * tanh(c'). Returns (n, 2 units): h' then c'."""
        w_ih, b_ih, w_hh, b_hh, u = self.lstm
        state = np.asarray(state, dtype=np.float32)
        h, c = np.ascontiguousarray(state[:, :u]), state[:, u:]
        gi = np.empty((len(x), 4 * u), np.float32)
        gh = np.empty((len(x), 4 * u), np.float32)
        mlp_core.dense(x, w_ih, b_ih, False, gi)
        mlp_core.dense(h, w_hh, b_hh, False, gh)
        g = gi + gh
        i = 1.0 / (1.0 + np.exp(-g[:, :u]))
        f = 1.0 / (1.0 + np.exp(-g[:, u:2 * u]))
        o = 1.0 / (1.0 + np.exp(-g[:, 3 * u:]))
        c = f * c + i * np.tanh(g[:, 2 * u:3 * u])
        return np.ascontiguousarray(np.hstack([o * np.tanh(c), c]), dtype=np.float32)

    def _layers(self, x) -> np.ndarray:
        for w, b, activation in self.layers:
            out = np.empty((len(x), w.shape[1]), np.float32)
            mlp_core.dense(x, w, b, activation == "relu", out)
            x = np.tanh(out, out=out) if activation == "tanh" else out   # float32, elementwise
        return x if self.squash else np.clip(x, -1.0, 1.0)


def localize_rows(values, low: float, high: float, shape: int) -> np.ndarray:
    """``core.sensor.localize_into`` of each of ``values`` (n,): (n, 10) float64, the same
    arithmetic (clipped to [low, high]; centres low + k spacing; triangle or Gaussian fields)."""
    spacing = (high - low) / (N_LOCAL - 1)
    v = np.minimum(np.maximum(np.asarray(values, dtype=np.float64), low), high)
    d = (v[:, None] - (low + np.arange(N_LOCAL) * spacing)) / spacing
    if shape == sensor_core.TRIANGLE:
        return np.maximum(0.0, 1.0 - np.abs(d))
    return np.exp(-0.5 * d * d)


class Episode:
    """n reaches of a ``NumpyPolicy`` with a clock or a memory (GRU, LSTM), begun together: each arm's
    step count (its time is step x dt) and memory, zero at the start and after ``reset``."""

    def __init__(self, policy: NumpyPolicy, n: int, dt: float):
        self.policy, self.dt = policy, float(dt)
        self.steps = np.zeros(int(n), np.int64)
        self.hidden = np.zeros((int(n), policy.memory_width), np.float32) if policy.memory_width else None

    def reset(self, arms):
        """Start the reaches of ``arms`` (a mask or indices) anew: step 0, hidden state zero."""
        self.steps[arms] = 0
        if self.hidden is not None:
            self.hidden[arms] = 0.0

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 2 or len(obs) != len(self.steps):
            raise HandreachError(f"{self.policy.source}: {list(obs.shape)} observations for {len(self.steps)} "
                                 f"reaches begun; expected [{len(self.steps)}, inputs]")
        actions, self.hidden = self.policy.act(obs, self.steps, self.dt, self.hidden)
        self.steps += 1
        return actions


class BaselineReacher(PolicyReacher):
    """A baseline's saved policy (``NumpyPolicy``) as a ``analysis.reach.Reacher``; ``has_value`` is False."""

    def __init__(self, config: Config, policy: NumpyPolicy, algo: str, run_dir=None):
        what = "controller trained by gradient through the arm" if algo == "gradient" else \
            f"Stable-Baselines3 {algo.upper()} baseline"
        super().__init__(config, policy, what, run_dir)
        self.policy = policy
        self.algo = algo


def load_reacher(run_dir) -> BaselineReacher:
    """The policy of a baseline's folder (baseline.json, config.toml, policy.npz) as a reacher.

    Needs neither SB3 nor torch, and loads no pickle; a missing or corrupt file is a
    one-line HandreachError naming it.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise HandreachError(f"{run_dir}: no such folder")
    record_path = run_dir / BASELINE_FILE
    try:
        record = json.loads(record_path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise HandreachError(f"{record_path}: cannot read ({exc.strerror or exc}); "
                             f"is {run_dir} a folder written by 'handreach baseline'?") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise HandreachError(f"{record_path}: not valid JSON ({exc})") from None
    algo = record.get("algo") if isinstance(record, dict) else None
    if algo not in READ_ALGOS:
        raise HandreachError(f"{record_path}: algo {algo!r} is not allowed; allowed: {', '.join(READ_ALGOS)}")
    config = load_config(run_dir)
    weights_path = run_dir / WEIGHTS_FILE
    if not weights_path.is_file():
        raise HandreachError(f"{weights_path}: missing (is {run_dir} a folder written by 'handreach baseline'?)")
    try:
        with np.load(weights_path, allow_pickle=False) as data:
            weights = {}
            for key in data.files:
                try:
                    weights[key] = data[key]
                except ValueError as exc:   # e.g. an object array, which would need a pickle
                    raise HandreachError(f"{weights_path}: corrupt policy ('{key}' cannot be read without "
                                         f"a pickle: {exc}; expected an array of numbers)") from None
    except HandreachError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise HandreachError(f"{weights_path}: corrupt weights ({type(exc).__name__}: {exc})") from None
    return BaselineReacher(config, NumpyPolicy(algo, weights, str(weights_path), config.n_inputs), algo, run_dir)


def evaluate_model(model, config: Config, pairs=None, dt: float | None = None, *, vec_normalize=None,
                   n: int | None = None, progress: bool = False):
    """Evaluate a policy in memory like ``handreach.evaluate`` evaluates a run; returns the same
    ``api.Evaluation`` (nothing is written: its ``json_path`` and ``csv_path`` are None).

    Parameters
    ----------
    model : SB3 model or callable
        Anything with SB3's ``predict(obs, deterministic=True) -> (actions, state)``, acting
        deterministically, or a callable ``obs (n, 65) -> actions (n, 2)`` in [-1, 1].
    config : Config
        The config the policy reaches in (e.g. ``run.config``).
    pairs : array_like (n, 4), str or os.PathLike, optional
        Start/target pairs, or a pairs CSV; default: ``n`` random pairs from the config's
        evaluation seed (``evaluation.random_pairs``).
    dt : float, optional
        Step [s] (default task.eval_dt).
    vec_normalize : stable_baselines3 VecNormalize, optional
        The normalisation the model was trained behind: its ``normalize_obs`` is applied to
        every observation before the model sees it, as SB3 does (its statistics are not updated).
    """
    _refuse_timed(model, config)
    act = (lambda obs: model.predict(obs, deterministic=True)[0]) if hasattr(model, "predict") else model
    if not callable(act):
        raise HandreachError(f"model: expected an SB3 model (with predict) or a callable obs -> actions, "
                             f"got {type(model).__name__}")
    if vec_normalize is None:
        predict = act
    elif hasattr(vec_normalize, "normalize_obs"):
        def predict(obs):
            return act(vec_normalize.normalize_obs(obs))
    else:
        raise HandreachError(f"vec_normalize: expected SB3's VecNormalize (with normalize_obs), "
                             f"got {type(vec_normalize).__name__}")
    return PolicyReacher(config, predict).evaluate(pairs, n=n, dt=dt, progress=progress)


def _refuse_timed(model, config: Config):
    """An SB3 model with a memory (sb3-contrib's RecurrentPPO) cannot be evaluated by ``predict`` on
    bare observations (its state would start anew at every step), nor one trained on observations
    of another width than the config's (another config: e.g. task.clock_seen's clock, which the
    env of the config it is evaluated with would not give it): a one-line error saying what does."""
    policy = getattr(model, "policy", None)
    space = getattr(model, "observation_space", None)
    width = getattr(space, "shape", None)
    if getattr(policy, "lstm_actor", None) is not None:
        raise HandreachError("model: a policy with an LSTM (RecurrentPPO) acts on a reach's steps in order, "
                             "which predict on bare observations does not; evaluate NumpyPolicy('ppo', "
                             "baselines.policy_arrays(model), config.n_inputs) instead, or its folder "
                             "(handreach evaluate DIR)")
    if width is not None and len(width) == 1 and width[0] != config.n_inputs:
        raise HandreachError(f"model: observes {width[0]} inputs, not the config's {config.n_inputs} "
                             f"(task.clock_seen, actuator.seen, stopping.seen and [sensor] set them); "
                             f"evaluate it with the config it trained with")


# ---- the learning curve ----------------------------------------------------------
def paper_env_steps(learning) -> np.ndarray:
    """Environment steps at the end of each row of the paper learner's learning.csv:
    the cumulative sum of trials x mean_steps (steps of task.dt per trial, over the block).

    ``learning``: a mapping with "trials" and "mean_steps" columns (arrays), or the
    path of a learning.csv. This is the one place the two axes are converted.
    """
    if isinstance(learning, (str, Path)):
        learning = read_learning(learning, ("trials", "mean_steps"))
    trials = np.asarray(learning["trials"], dtype=float)
    mean_steps = np.asarray(learning["mean_steps"], dtype=float)
    return np.cumsum(trials * mean_steps)


# ---- writing a folder ------------------------------------------------------------
def curve_csv_text(rows: list, columns: tuple) -> str:
    """learning.csv of a baseline's folder: ``columns``, one line per row (floats by repr)."""
    lines = [",".join(columns)]
    lines += [",".join(repr(float(r[c])) if isinstance(r[c], float) else str(r[c]) for c in columns) for r in rows]
    return "\n".join(lines) + "\n"


def check_out(out: Path):
    """A new or empty folder for a baseline; anything else is a one-line HandreachError."""
    if out.exists() and not out.is_dir():
        raise HandreachError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if (out / BASELINE_FILE).is_file():
            raise HandreachError(f"--out {out}: already holds a baseline ({BASELINE_FILE}); "
                                 f"choose a new or empty folder")
        raise HandreachError(f"--out {out}: is not empty; choose a new or empty folder")


def write_folder(out: Path, config: Config, record: dict, curve_text: str, summary, rows, write_policy,
                 policy_files: tuple, keep_folder: bool = False):
    """Write a baseline's folder: the policy (``write_policy(out)``, which writes
    ``policy_files``), config.toml, learning.csv, the evaluation if ``summary`` is not None,
    and baseline.json last, which marks it complete. Each file is replaced atomically; on
    any failure what was written is removed (and ``out`` if this made it), so no half of a
    folder is left; a failed write is a one-line HandreachError. ``keep_folder``: the folder
    is a run that resumes (``rl.learner_folder``): its config.toml is already there and stays,
    and so does the folder."""
    created = not out.exists() and not keep_folder
    written = policy_files + (() if keep_folder else ("config.toml",)) + (
        LEARNING_FILE, EVALUATION_FILE, reaches_path(EVALUATION_FILE).name, BASELINE_FILE)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_policy(out)
        if not keep_folder:
            atomic_write_text(out / "config.toml", config.to_toml())
        atomic_write_text(out / LEARNING_FILE, curve_text)
        if summary is not None:
            write_outputs(out / EVALUATION_FILE, reaches_path(out / EVALUATION_FILE), summary, rows)
        atomic_write_text(out / BASELINE_FILE, json.dumps(record, indent=2) + "\n")
    except OSError as exc:
        _remove(out, created, written)
        raise HandreachError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        _remove(out, created, written)
        raise


def _remove(out: Path, created: bool, names: tuple):
    for name in names:
        try:
            (out / name).unlink()
        except OSError:
            pass
    if created:
        try:
            out.rmdir()
        except OSError:
            pass
