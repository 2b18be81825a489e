"""Stable-Baselines3 PPO and SAC on ``HandReach-v0``, evaluated like the paper's learner
(``handreach baseline``), and a baseline's folder read back as a reacher (``load_reacher``).

Stable-Baselines3 and torch are an optional extra (``pip install 'handreach[sb3]'``)
and are imported only inside the functions that train; reading a baseline back
needs neither.

Evaluation: every start/target pair is reached from rest by the trained policy
acting deterministically in the environment at ``task.eval_dt`` (0.01 s, as
``handreach evaluate``). The policy is the one saved in ``policy.npz`` (plain
weights, no pickle) run in numpy by ``NumpyPolicy``, so ``handreach evaluate DIR``
on a baseline's folder gives the numbers ``handreach baseline`` wrote. SB3
policies have no critic output comparable to the paper's V, so ``Reach.values``
is NaN and ``has_value`` is False.

Learning curve: while training, ``DIR/learning.csv`` gets one row per
``eval_every`` environment steps (``CURVE_COLUMNS``): the deterministic policy on
the first ``curve_pairs`` evaluation pairs at the training dt, and the training
episodes (with exploration) since the previous row. ``paper_env_steps`` turns
the paper learner's learning.csv into environment steps, so both curves share
one axis.
"""
from __future__ import annotations

import inspect
import json
import math
import platform
import time
import zipfile
from pathlib import Path

import numpy as np

from . import __version__
from .config import Config, parse_assignment
from .core.sensor import N_INPUTS
from .core.task import OUTCOME_NAMES, PENALTY, REACHED, TIMEOUT
from .envs import ENV_ID
from .errors import HandreachError
from .evaluation import evaluate_policy, random_pairs, read_pairs, write_outputs
from .files import atomic_savez, atomic_write_bytes, atomic_write_text
from .policy import Reach
from .runs import LEARNING_FILE, load_config

ALGOS = ("ppo", "sac")
MODEL_FILE = "model.zip"
WEIGHTS_FILE = "policy.npz"
BASELINE_FILE = "baseline.json"
EVALUATION_FILE = "evaluation.json"
BASELINE_FILES = (MODEL_FILE, WEIGHTS_FILE, BASELINE_FILE, "config.toml", LEARNING_FILE)

# Settings tried (docs/baselines.md). PPO: 8 environments x 256 steps per update
# (so it trains in whole rollouts of 2048 steps), otherwise SB3's defaults.
# SAC: SB3's defaults (one gradient step per environment step).
PPO_SETTINGS = dict(n_envs=8, n_steps=256, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                    gae_lambda=0.95, ent_coef=0.0)
SAC_SETTINGS = dict(n_envs=1, buffer_size=1_000_000, learning_starts=1000, batch_size=256,
                    learning_rate=3e-4, gamma=0.99, tau=0.005, train_freq=1, gradient_steps=1)
# Arguments of the SB3 constructors that --set may not change: handreach sets them
# itself, they take Python objects, or they change the policy network that
# NumpyPolicy reads back (gSDE, policy_kwargs).
FIXED_ARGUMENTS = frozenset({
    "self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model",
    "policy_kwargs", "rollout_buffer_class", "rollout_buffer_kwargs", "replay_buffer_class",
    "replay_buffer_kwargs", "action_noise", "stats_window_size", "use_sde", "sde_sample_freq",
    "use_sde_at_warmup"})

CURVE_COLUMNS = ("env_steps", "success", "penalty", "timeout", "mean_steps",
                 "train_episodes", "train_success", "train_mean_steps", "train_seconds")
CURVE_PAIRS = 100           # evaluation pairs per learning-curve row
CURVE_ROWS = 20             # default: one row per twentieth of the budget


# ---- Stable-Baselines3 and its settings ---------------------------------------
def import_sb3():
    """(stable_baselines3, torch), or a HandreachError saying how to install them."""
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise HandreachError(f"the baselines need Stable-Baselines3 and torch ({exc.name} is missing): "
                             f"pip install 'handreach[sb3]'") from None
    return stable_baselines3, torch


def algo_class(algo: str):
    if algo not in ALGOS:
        raise HandreachError(f"algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
    sb3, _ = import_sb3()
    return sb3.PPO if algo == "ppo" else sb3.SAC


def allowed_settings(algo: str) -> list[str]:
    """Names --set may give for ``algo``: n_envs and SB3's own constructor arguments
    (read from SB3, so they follow its version), less ``FIXED_ARGUMENTS``."""
    names = [n for n in inspect.signature(algo_class(algo).__init__).parameters if n not in FIXED_ARGUMENTS]
    return ["n_envs"] + names


def settings_for(algo: str, assignments=()) -> dict:
    """The settings of ``algo`` (``PPO_SETTINGS`` / ``SAC_SETTINGS``) with ``name=value``
    assignments applied (values parsed as TOML, e.g. ``learning_rate=3e-4``)."""
    if algo not in ALGOS:
        raise HandreachError(f"algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
    settings = dict(PPO_SETTINGS if algo == "ppo" else SAC_SETTINGS)
    if assignments:
        allowed = allowed_settings(algo)
        defaults = {n: p.default for n, p in inspect.signature(algo_class(algo).__init__).parameters.items()}
        for text in assignments:
            name, value = _parse_setting(text)
            if name not in allowed:
                raise HandreachError(f"--set {text}: unknown {algo.upper()} setting '{name}'; "
                                     f"allowed: {', '.join(allowed)}")
            _check_kind(text, value, settings.get(name, defaults.get(name)))
            settings[name] = value
    n_envs = settings["n_envs"]
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or not 1 <= n_envs <= 1024:
        raise HandreachError(f"--set n_envs={n_envs!r}: must be a whole number in 1..1024")
    return settings


def _check_kind(text, value, default):
    """The value's kind must fit SB3's default: a whole number for a whole number, a number
    for a float (SB3 fails only later, inside learn, on e.g. gamma = "abc" or n_epochs = 2.5),
    true/false for a flag; a word is allowed where SB3's default is a word or None
    (ent_coef = "auto", target_kl = None)."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        ok, kind = isinstance(value, int) and not isinstance(value, bool), "a whole number"
    elif isinstance(default, float):
        ok, kind = number, "a number"
    elif default is None or isinstance(default, str):
        ok, kind = number or isinstance(value, str), "a number or a word"
    else:
        ok, kind = True, ""
    if not ok:
        raise HandreachError(f"--set {text}: expected {kind} (SB3's default is {default!r})")


def _parse_setting(text: str):
    """'n_steps=1024' -> ('n_steps', 1024): the value read as TOML, as the config's --set does."""
    name, sep, _ = text.partition("=")
    if not sep or not name.strip():
        raise HandreachError(f"--set {text!r}: expected name=value, e.g. learning_rate=3e-4")
    key, value = parse_assignment(f"algo.{text.strip()}", "--set")
    return key[len("algo."):], value


def split_assignments(assignments) -> tuple[list, list]:
    """--set values: 'section.key=value' goes to the config, 'name=value' to the algorithm."""
    config_sets, algo_sets = [], []
    for text in assignments or ():
        name = text.partition("=")[0]
        (config_sets if "." in name else algo_sets).append(text)
    return config_sets, algo_sets


def check_progress_bar():
    """SB3's progress bar needs tqdm and rich; a one-line error if either is missing."""
    for name in ("tqdm", "rich"):
        try:
            __import__(name)
        except ImportError:
            raise HandreachError(f"--progress: SB3's progress bar needs tqdm and rich ({name} is missing): "
                                 f"pip install tqdm rich, or use --no-progress") from None


def check_tensorboard(folder):
    try:
        import tensorboard  # noqa: F401  (SB3 writes through torch.utils.tensorboard)
    except ImportError:
        raise HandreachError(f"--tensorboard {folder}: TensorBoard is not installed: pip install tensorboard") from None
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise HandreachError(f"--tensorboard {folder}: exists and is not a folder")


def make_env(config: Config, n_envs: int, seed: int, start_radius: float | None = None):
    """SB3's ``make_vec_env`` over ``gymnasium.make("HandReach-v0")``, with the step limit
    of this config's task.max_time (``TimeLimit``) and SB3's ``Monitor``."""
    import gymnasium
    from stable_baselines3.common.env_util import make_vec_env

    from . import envs
    envs.register_envs()
    limit = config.max_steps

    def make(**kwargs):
        return gymnasium.make(ENV_ID, max_episode_steps=limit, **kwargs)

    return make_vec_env(make, n_envs=n_envs, seed=seed, env_kwargs=dict(config=config, start_radius=start_radius))


def make_model(algo: str, config: Config, seed: int, start_radius: float | None = None, threads: int = 1,
               settings: dict | None = None, tensorboard=None):
    """An untrained SB3 model on ``HandReach-v0`` (65 inputs, training dt) with ``settings``
    (default ``settings_for(algo)``). ``threads`` torch threads: one is fastest for these
    small networks. A setting SB3 refuses is a one-line HandreachError."""
    cls = algo_class(algo)
    _, torch = import_sb3()
    settings = dict(settings_for(algo) if settings is None else settings)
    torch.set_num_threads(threads)
    env = make_env(config, settings.pop("n_envs"), seed, start_radius)
    try:
        return cls("MlpPolicy", env, seed=seed, verbose=0, device="cpu",
                   tensorboard_log=None if tensorboard is None else str(tensorboard), **settings)
    except (TypeError, ValueError, AssertionError) as exc:
        raise HandreachError(f"--set: {algo.upper()} refused the settings {settings}: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None


# ---- reaching with any policy -------------------------------------------------
def reach_pairs(predict, config: Config, pairs: np.ndarray, dt: float, max_steps: int | None = None) -> list[Reach]:
    """Reach every pair from rest with ``predict(obs (n, 65)) -> actions (n, 2)``, all arms at
    once, for at most ``max_steps`` steps (default: task.max_time / dt)."""
    from .envs.vector import HandReachVectorEnv
    pairs = np.asarray(pairs, dtype=float)
    n = len(pairs)
    env = HandReachVectorEnv(n, config, dt=dt)
    if max_steps is None:
        max_steps = env.max_steps
    obs, _ = env.reset(options={"start": pairs[:, :2], "target": pairs[:, 2:]})
    p = env.config.arm_params()
    tau_max = np.array([p.tau_max1, p.tau_max2])
    states = np.zeros((max_steps + 1, n, 4))
    torques = np.zeros((max_steps, n, 2))
    states[0] = env.states
    alive = np.ones(n, np.bool_)
    lengths = np.full(n, max_steps)
    outcomes = np.full(n, TIMEOUT)
    for k in range(max_steps):
        actions = np.asarray(predict(obs), dtype=np.float64).reshape(n, 2)
        torques[k] = np.clip(actions, -1.0, 1.0) * tau_max
        obs, rewards, terminated, truncated, infos = env.step(actions)
        # Arms that ended are autoreset by the next step: their rows stop here.
        states[k + 1, alive] = env.states[alive]
        ended = alive & (terminated | truncated)
        outcomes[ended & terminated & infos["is_success"]] = REACHED
        outcomes[ended & terminated & ~infos["is_success"]] = PENALTY
        lengths[ended] = k + 1
        alive &= ~ended
        if not alive.any():
            break
    reaches = []
    for i in range(n):
        m = lengths[i]
        reaches.append(Reach.from_states(pairs[i, :2], pairs[i, 2:], dt, OUTCOME_NAMES[outcomes[i]],
                                         states[:m + 1, i].copy(), torques[:m, i].copy(), np.full(m, np.nan), p))
    return reaches


def evaluate_model(model, config: Config, pairs: np.ndarray, dt: float | None = None):
    """(summary, rows) of ``evaluate_policy`` for an SB3 model acting deterministically
    through its own ``predict``, all pairs at once (for models in memory, e.g. in
    benchmarks/sample_efficiency.py and the tutorial)."""
    dt = config.task.eval_dt if dt is None else dt
    reaches = reach_pairs(lambda obs: model.predict(obs, deterministic=True)[0], config, pairs, dt)
    by_pair = iter(reaches)

    def reach_fn(start, target, _dt):
        reach = next(by_pair)
        assert reach.start == (float(start[0]), float(start[1]))
        assert reach.target == (float(target[0]), float(target[1]))
        return reach

    return evaluate_policy(reach_fn, pairs, dt)


# ---- a baseline's folder read back ---------------------------------------------
class NumpyPolicy:
    """The deterministic action of an SB3 ``MlpPolicy`` from its saved weights, in numpy.

    PPO: tanh hidden layers (``mlp_extractor/policy_net``), then ``action_net``; the
    action is the Gaussian's mean clipped to [-1, 1] (SB3's ``predict``). SAC: ReLU
    hidden layers (``actor/latent_pi``), then ``actor/mu``, squashed by tanh. float32,
    as torch computes it.
    """
    LAYOUT = {"ppo": ("mlp_extractor/policy_net/", "action_net/", np.tanh),
              "sac": ("actor/latent_pi/", "actor/mu/", lambda x: np.maximum(x, 0.0))}

    def __init__(self, algo: str, weights: dict, source: str = WEIGHTS_FILE):
        if algo not in self.LAYOUT:
            raise HandreachError(f"{source}: algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
        hidden_prefix, head_prefix, self.activation = self.LAYOUT[algo]
        self.squash = algo == "sac"
        indices = sorted(int(k[len(hidden_prefix):].split("/")[0]) for k in weights
                         if k.startswith(hidden_prefix) and k.endswith("/weight"))
        names = [f"{hidden_prefix}{i}/" for i in indices] + [head_prefix]
        self.layers = []
        width = N_INPUTS
        for name in names:
            for part in ("weight", "bias"):
                if name + part not in weights:
                    raise HandreachError(f"{source}: not a {algo.upper()} policy (no '{name}{part}' array)")
            w = np.asarray(weights[name + "weight"], dtype=np.float32)
            b = np.asarray(weights[name + "bias"], dtype=np.float32)
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],) \
                    or not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise HandreachError(f"{source}: corrupt policy ('{name}weight' is {list(w.shape)}, expected "
                                     f"[*, {width}] with a bias of its length, all finite)")
            self.layers.append((np.ascontiguousarray(w.T), b))
            width = w.shape[0]
        if width != 2:
            raise HandreachError(f"{source}: corrupt policy (the action layer has {width} outputs, expected 2)")

    def __call__(self, obs) -> np.ndarray:
        """Actions (n, 2) for observations (n, 65)."""
        x = np.asarray(obs, dtype=np.float32)
        for w, b in self.layers[:-1]:
            x = self.activation(x @ w + b)
        w, b = self.layers[-1]
        a = x @ w + b
        return np.tanh(a) if self.squash else np.clip(a, -1.0, 1.0)


class BaselineReacher:
    """A baseline's policy with the interface of ``policy.Policy`` that reaching needs:
    ``config``, ``task_params``, ``arm_params``, ``reach``; ``has_value`` is False."""
    has_value = False

    def __init__(self, config: Config, policy: NumpyPolicy, algo: str, run_dir=None):
        self.config = config
        self.policy = policy
        self.algo = algo
        self.arm_params = config.arm_params()
        self.task_params = config.task_params()
        self.run_dir = None if run_dir is None else Path(run_dir)

    def reach(self, start, target, dt=None, max_time=None) -> Reach:
        """Reach from rest at ``start`` toward ``target`` with step ``dt`` (default: task.eval_dt),
        acting deterministically, for at most ``max_time`` s (default: task.max_time)."""
        dt = self.config.task.eval_dt if dt is None else float(dt)
        max_time = self.config.task.max_time if max_time is None else float(max_time)
        pair = np.array([[start[0], start[1], target[0], target[1]]], dtype=float)
        return reach_pairs(self.policy, self.config, pair, dt, max(1, int(round(max_time / dt))))[0]


def is_baseline(run_dir) -> bool:
    """True if ``run_dir`` holds a baseline written by ``handreach baseline``."""
    return (Path(run_dir) / BASELINE_FILE).is_file()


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
    if algo not in ALGOS:
        raise HandreachError(f"{record_path}: algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
    config = load_config(run_dir)
    weights_path = run_dir / WEIGHTS_FILE
    if not weights_path.is_file():
        raise HandreachError(f"{weights_path}: missing (is {run_dir} a folder written by 'handreach baseline'?)")
    try:
        with np.load(weights_path, allow_pickle=False) as data:
            weights = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise HandreachError(f"{weights_path}: corrupt weights ({type(exc).__name__}: {exc})") from None
    return BaselineReacher(config, NumpyPolicy(algo, weights, str(weights_path)), algo, run_dir)


# ---- the learning curve ----------------------------------------------------------
def paper_env_steps(learning) -> np.ndarray:
    """Environment steps at the end of each row of the paper learner's learning.csv:
    the cumulative sum of trials x mean_steps (steps of task.dt per trial, over the block).

    ``learning``: a mapping with "trials" and "mean_steps" columns (arrays), or the
    path of a learning.csv. This is the one place the two axes are converted.
    """
    if isinstance(learning, (str, Path)):
        import csv
        path = Path(learning)
        try:
            rows = list(csv.DictReader(path.read_text(encoding="utf-8").splitlines()))
            learning = {c: np.array([float(r[c]) for r in rows]) for c in ("trials", "mean_steps")}
        except (OSError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
            raise HandreachError(f"{path}: not a learning.csv with trials and mean_steps columns "
                                 f"({type(exc).__name__}: {exc})") from None
    trials = np.asarray(learning["trials"], dtype=float)
    mean_steps = np.asarray(learning["mean_steps"], dtype=float)
    return np.cumsum(trials * mean_steps)


def _curve_callback(evaluate, every: int):
    """An SB3 callback: a learning-curve row at the start, then every ``every`` environment
    steps and at the end. ``evaluate(model) -> (success, penalty, timeout, mean_steps)``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class LearningCurve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows = []
            self.next_row = 0
            self._episodes = self._successes = self._steps = 0
            self._eval_seconds = 0.0
            self._t0 = 0.0

        def _on_training_start(self):
            self._t0 = time.perf_counter()
            self._row()

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done:
                    self._episodes += 1
                    self._successes += bool(info.get("is_success"))
                    self._steps += info["episode"]["l"]     # SB3's Monitor
            if self.num_timesteps >= self.next_row:
                self._row()
            return True

        def _on_training_end(self):
            if not self.rows or self.rows[-1]["env_steps"] != self.num_timesteps:
                self._row()

        def _row(self):
            t = time.perf_counter()
            success, penalty, timeout, mean_steps = evaluate(self.model)
            n = self._episodes
            self.rows.append(dict(
                env_steps=int(self.num_timesteps), success=success, penalty=penalty, timeout=timeout,
                mean_steps=mean_steps, train_episodes=n,
                train_success=self._successes / n if n else math.nan,
                train_mean_steps=self._steps / n if n else math.nan,
                train_seconds=t - self._t0 - self._eval_seconds))
            self._eval_seconds += time.perf_counter() - t
            self._episodes = self._successes = self._steps = 0
            self.next_row = (self.num_timesteps // every + 1) * every

    return LearningCurve()


def curve_csv_text(rows: list) -> str:
    lines = [",".join(CURVE_COLUMNS)]
    lines += [",".join(repr(float(r[c])) if isinstance(r[c], float) else str(r[c]) for c in CURVE_COLUMNS)
              for r in rows]
    return "\n".join(lines) + "\n"


# ---- handreach baseline ------------------------------------------------------------
def save_model(model, out: Path):
    """The SB3 zip (SB3's own format) and the policy's weights as a plain npz (no pickle)."""
    import io
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(out / MODEL_FILE, buffer.getvalue())
    atomic_savez(out / WEIGHTS_FILE, **_state_dict(model))


def check_out(out: Path):
    if out.exists() and not out.is_dir():
        raise HandreachError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if (out / BASELINE_FILE).is_file():
            raise HandreachError(f"--out {out}: already holds a baseline ({BASELINE_FILE}); "
                                 f"choose a new or empty folder")
        raise HandreachError(f"--out {out}: is not empty; choose a new or empty folder")


def _whole(name, value, low=1):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise HandreachError(f"{name} {value!r}: must be a whole number of at least {low}")
    return int(value)


def run_baseline(out, algo: str, steps: int, config: Config | None = None, seed: int = 0,
                 n_eval: int | None = None, pairs_path=None, start_radius: float | None = None,
                 settings=(), progress: bool = False, tensorboard=None, eval_every: int | None = None,
                 curve_pairs: int = CURVE_PAIRS):
    """Train ``algo`` for ``steps`` environment steps, save it and evaluate it into ``out``.

    ``settings``: 'name=value' assignments for the algorithm (``settings_for``).
    ``progress``: SB3's progress bar (needs tqdm and rich). ``tensorboard``: a folder
    for SB3's TensorBoard logs. ``eval_every`` (default: a twentieth of ``steps``, at
    least one PPO rollout) and ``curve_pairs``: the learning curve's spacing and pairs.

    Writes out/model.zip, out/policy.npz, out/config.toml, out/baseline.json,
    out/learning.csv, out/evaluation.json and out/evaluation.csv, all after training
    (nothing is left in ``out`` if it fails); returns (baseline.json dict, evaluation summary).
    """
    out = Path(out)
    config = config or Config()
    steps = _whole("--steps", steps)
    if n_eval is not None:
        _whole("--n-eval", n_eval)
    curve_pairs = _whole("--curve-pairs", curve_pairs)
    if eval_every is not None:
        eval_every = _whole("--eval-every", eval_every)
    check_out(out)
    sb3, torch = import_sb3()
    chosen = settings_for(algo, settings)
    if eval_every is None:
        # A twentieth of the budget, and no closer than PPO's updates (its policy is fixed within a rollout).
        rollout = chosen["n_envs"] * chosen.get("n_steps", 1) if algo == "ppo" else 1
        eval_every = max(-(-steps // CURVE_ROWS), rollout)
    if progress:
        check_progress_bar()
    if tensorboard is not None:
        check_tensorboard(tensorboard)
    pairs = read_pairs(pairs_path, config) if pairs_path else \
        random_pairs(config, n_eval or config.evaluation.n, config.evaluation.seed)
    curve_at = random_pairs(config, curve_pairs, config.evaluation.seed)
    model = make_model(algo, config, seed, start_radius, settings=chosen, tensorboard=tensorboard)

    def evaluate_curve(model):
        # The current weights in numpy (as the final evaluation; ~50x faster than SB3's predict
        # per step), all pairs at once, at the training dt so that mean_steps counts the paper
        # learner's steps (all reaches).
        reaches = reach_pairs(NumpyPolicy(algo, _state_dict(model)), config, curve_at, config.task.dt)
        n = len(reaches)
        return (sum(r.outcome == "reached" for r in reaches) / n, sum(r.outcome == "penalty" for r in reaches) / n,
                sum(r.outcome == "timeout" for r in reaches) / n, float(np.mean([len(r.torques) for r in reaches])))

    curve = _curve_callback(evaluate_curve, eval_every)
    model.learn(total_timesteps=steps, callback=curve, progress_bar=progress)
    train_seconds = curve.rows[-1]["train_seconds"]     # the learning curve's evaluations excluded

    # The final evaluation runs the saved weights, as 'handreach evaluate DIR' does.
    t0 = time.perf_counter()
    reacher = BaselineReacher(config, NumpyPolicy(algo, _state_dict(model)), algo, out)
    summary, rows = evaluate_policy(reacher.reach, pairs, config.task.eval_dt)
    eval_seconds = time.perf_counter() - t0
    summary["pairs"] = str(pairs_path) if pairs_path else f"random (seed {config.evaluation.seed})"
    record = dict(
        handreach_version=__version__, algo=algo, env=ENV_ID, obs_mode="inputs",
        steps=int(model.num_timesteps), requested_steps=steps, seed=seed,
        start_radius=start_radius if start_radius is not None else config.curriculum.radius_max,
        settings=chosen, train_seconds=train_seconds, eval_seconds=eval_seconds,
        success_rate=summary["success_rate"], eval_every=eval_every, curve_pairs=curve_pairs,
        tensorboard=None if tensorboard is None else str(tensorboard),
        stable_baselines3=sb3.__version__, torch=torch.__version__,
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(), python=platform.python_version(),
    )
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        save_model(model, out)
        atomic_write_text(out / "config.toml", config.to_toml())
        atomic_write_text(out / LEARNING_FILE, curve_csv_text(curve.rows))
        write_outputs(out / EVALUATION_FILE, out / "evaluation.csv", summary, rows)
        atomic_write_text(out / BASELINE_FILE, json.dumps(record, indent=2) + "\n")   # last: marks it complete
    except OSError as exc:
        _remove_outputs(out, created)
        raise HandreachError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        _remove_outputs(out, created)
        raise
    return record, summary


def _remove_outputs(out: Path, created: bool):
    """No half of a baseline is left behind: remove what run_baseline wrote (and ``out`` if it made it)."""
    for name in BASELINE_FILES + (EVALUATION_FILE, "evaluation.csv"):
        try:
            (out / name).unlink()
        except OSError:
            pass
    if created:
        try:
            out.rmdir()
        except OSError:
            pass


def _state_dict(model) -> dict:
    """The policy's weights under the names ``save_model`` gives them in policy.npz."""
    return {name.replace(".", "/"): t.detach().cpu().numpy() for name, t in model.policy.state_dict().items()}
