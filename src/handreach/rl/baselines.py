"""Stable-Baselines3 PPO and SAC trained on ``HandReach-v0`` and evaluated like the paper's
learner (``handreach baseline``). Reading a baseline's folder back, and evaluating any
policy in memory, is ``handreach.rl.baseline_folder`` (no SB3, no torch); its names are
re-exported here for the scripts that import them from this module.

Stable-Baselines3 and torch are an optional extra (``pip install 'handreach[sb3]'``)
and are imported only inside the functions that train.

Evaluation: every start/target pair is reached from rest by the trained policy
acting deterministically in the environment at ``task.eval_dt`` (0.01 s, as
``handreach evaluate``). The policy is the one saved in ``policy.npz`` (plain
weights, no pickle) run in numpy by ``baseline_folder.NumpyPolicy``, through the
same ``BaselineReacher.evaluate_rows`` as ``handreach evaluate DIR``, so that
command gives the numbers ``handreach baseline`` wrote.

Learning curve: while training, ``DIR/learning.csv`` gets one row per
``eval_every`` environment steps (``CURVE_COLUMNS``): the deterministic policy on
the first ``curve_pairs`` evaluation pairs at the training dt, and the training
episodes (with exploration) since the previous row. ``paper_env_steps`` turns
the paper learner's learning.csv into environment steps, so both curves share
one axis.
"""
from __future__ import annotations

import inspect
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

from .._version import __version__
from .baseline_folder import (ALGOS, EVALUATION_FILE, MODEL_FILE, WEIGHTS_FILE, BaselineReacher,  # noqa: F401
                              NumpyPolicy, PolicyReacher, evaluate_model, is_baseline, load_reacher,
                              paper_env_steps, reach_pairs, check_out, curve_csv_text, write_folder)
from ..config import Config, parse_assignment
from . import ENV_ID
from ..errors import HandreachError
from ..analysis.evaluation import random_pairs, read_pairs
from ..runtime.files import atomic_savez, atomic_write_bytes
from ..learning.runs import BASELINE_FILE, LEARNING_FILE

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


def import_recurrent_ppo():
    """sb3-contrib's RecurrentPPO (ppo.policy = 'lstm'), or a HandreachError saying how to install it."""
    try:
        from sb3_contrib import RecurrentPPO
    except ImportError as exc:
        raise HandreachError(f"ppo.policy = 'lstm' needs sb3-contrib ({exc.name} is missing): "
                             f"pip install 'handreach[sb3]'") from None
    return RecurrentPPO


def algo_class(algo: str, policy: str = "mlp"):
    """The SB3 class that trains ``algo`` with the network ``policy`` ('lstm': sb3-contrib's
    RecurrentPPO, ``network``'s reading of ppo.policy)."""
    if algo not in ALGOS:
        raise HandreachError(f"algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
    sb3, _ = import_sb3()
    if algo == "ppo" and policy == "lstm":
        return import_recurrent_ppo()
    return sb3.PPO if algo == "ppo" else sb3.SAC


def allowed_settings(algo: str, policy: str = "mlp") -> list[str]:
    """Names --set may give for ``algo`` with the network ``policy``: n_envs and the constructor
    arguments of the class that trains it (read from SB3 or sb3-contrib, so they follow its
    version), less ``FIXED_ARGUMENTS``."""
    names = [n for n in inspect.signature(algo_class(algo, policy).__init__).parameters if n not in FIXED_ARGUMENTS]
    return ["n_envs"] + names


def settings_for(algo: str, assignments=(), policy: str = "mlp") -> dict:
    """The settings of ``algo`` (``PPO_SETTINGS`` / ``SAC_SETTINGS``) with ``name=value``
    assignments applied (values parsed as TOML, e.g. ``learning_rate=3e-4``), checked against
    the constructor of the class that trains the network ``policy``."""
    if algo not in ALGOS:
        raise HandreachError(f"algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
    settings = dict(PPO_SETTINGS if algo == "ppo" else SAC_SETTINGS)
    if assignments:
        cls = algo_class(algo, policy)
        allowed = allowed_settings(algo, policy)
        defaults = {n: p.default for n, p in inspect.signature(cls.__init__).parameters.items()}
        for text in assignments:
            name, value = _parse_setting(text)
            if name not in allowed:
                raise HandreachError(f"--set {text}: unknown {cls.__name__} setting '{name}'; "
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
    of this config's task.max_time (``TimeLimit``) and SB3's ``Monitor``; the observation is
    the config's (with task.clock_seen, the time since the reset included)."""
    import gymnasium
    from stable_baselines3.common.env_util import make_vec_env

    from . import register_envs
    register_envs()
    limit = config.max_steps

    def make(**kwargs):
        return gymnasium.make(ENV_ID, max_episode_steps=limit, **kwargs)

    return make_vec_env(make, n_envs=n_envs, seed=seed, env_kwargs=dict(config=config, start_radius=start_radius))


def network(config: Config, algo: str) -> tuple[str, int]:
    """(policy, lstm_size) of ``algo``'s policy: the config's ppo.policy and ppo.lstm_size for PPO;
    SAC has no memory."""
    if algo != "ppo":
        return "mlp", 0
    return config.ppo.policy, config.ppo.lstm_size


def make_model(algo: str, config: Config, seed: int, start_radius: float | None = None, threads: int = 1,
               settings: dict | None = None, tensorboard=None):
    """An untrained SB3 model on ``HandReach-v0`` (65 inputs, training dt) with ``settings``
    (default ``settings_for(algo)``). ``threads`` torch threads: one is fastest for these
    small networks. A setting SB3 refuses is a one-line HandreachError. PPO with
    ppo.policy = 'lstm' is sb3-contrib's RecurrentPPO (``MlpLstmPolicy``, one LSTM layer of
    ppo.lstm_size units for the actor and one for the critic: the layout ``NumpyPolicy``
    reads); with task.clock_seen the environments' observations carry the time (``HandReachEnv``)."""
    policy, lstm_size = network(config, algo)
    cls = algo_class(algo, policy)
    _, torch = import_sb3()
    extra = {}
    if policy == "lstm":
        extra = dict(policy_kwargs=dict(lstm_hidden_size=lstm_size, n_lstm_layers=1, shared_lstm=False,
                                        enable_critic_lstm=True))
    settings = dict(settings_for(algo) if settings is None else settings)
    torch.set_num_threads(threads)
    env = make_env(config, settings.pop("n_envs"), seed, start_radius)
    try:
        model = cls("MlpLstmPolicy" if policy == "lstm" else "MlpPolicy", env, seed=seed, verbose=0, device="cpu",
                    tensorboard_log=None if tensorboard is None else str(tensorboard), **extra, **settings)
    except (TypeError, ValueError, AssertionError) as exc:
        raise HandreachError(f"--set: {algo.upper()} refused the settings {settings}: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    if tensorboard is None:
        # SB3's own logger, made at each learn(), creates an empty folder in the system's temp
        # folder (SB3-<date>) that nobody removes: one per training. A logger with no outputs
        # writes nothing anywhere (the learning curve is ours, and SB3 prints nothing at verbose=0).
        from stable_baselines3.common.logger import Logger
        model.set_logger(Logger(folder=None, output_formats=[]))
    return model


# ---- the learning curve ----------------------------------------------------------
def _curve_callback(evaluate, every: int, say=None, boundary=None, resume=None):
    """An SB3 callback: a learning-curve row at the start, then every ``every`` environment
    steps and at the end. ``evaluate(model) -> (success, penalty, timeout, mean_steps)``;
    ``say(row)``, if given, is called with every row after the first.

    ``boundary(callback) -> bool``, if given, is called at each rollout's start (right after the
    previous update, where nothing is half-done: PPO's rollout buffer is empty, SAC's replay
    buffer holds every step taken); True stops the learning
    before the rollout's first step is counted (no row at the end then). ``resume(callback)``,
    if given, replaces the first row: it puts a saved state back (``curve_state``)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class LearningCurve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows = []
            self.next_row = 0
            self._episodes = self._successes = self._steps = 0
            self._eval_seconds = 0.0
            self._t0 = 0.0
            self.stopped = False

        def _on_training_start(self):
            self._t0 = time.perf_counter()
            if resume is None:
                self._row()
            else:
                resume(self)

        def _on_rollout_start(self):
            if boundary is not None and not self.stopped:
                self.stopped = bool(boundary(self))

        # ---- the curve's part of a training state: plain arrays ----
        def curve_state(self) -> dict:
            return {"curve/rows": np.array([[float(r[c]) for c in CURVE_COLUMNS] for r in self.rows],
                                           dtype=np.float64).reshape(-1, len(CURVE_COLUMNS)),
                    "curve/counters": np.array([self.next_row, self._episodes, self._successes, self._steps],
                                               dtype=np.int64),
                    "curve/train_seconds": np.array(self.train_seconds(), dtype=np.float64)}

        def set_curve_state(self, arrays: dict):
            whole = {"env_steps", "train_episodes"}
            self.rows = [{c: int(v) if c in whole else float(v) for c, v in zip(CURVE_COLUMNS, r)}
                         for r in np.asarray(arrays["curve/rows"], np.float64).tolist()]
            self.next_row, self._episodes, self._successes, self._steps = \
                (int(v) for v in np.asarray(arrays["curve/counters"]).tolist())
            self._eval_seconds = 0.0
            self._t0 = time.perf_counter() - float(arrays["curve/train_seconds"])

        def train_seconds(self) -> float:
            return time.perf_counter() - self._t0 - self._eval_seconds

        def _on_step(self) -> bool:
            if self.stopped:
                return False
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done:
                    self._episodes += 1
                    self._successes += bool(info.get("is_success"))
                    self._steps += info["episode"]["l"]     # SB3's Monitor
            if self.num_timesteps >= self.next_row:
                self._row()
            return True

        def _on_training_end(self):
            if self.stopped:
                return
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
            if say is not None and len(self.rows) > 1:
                say(self.rows[-1])

    return LearningCurve()


# ---- handreach baseline ------------------------------------------------------------
def save_model(model, out: Path):
    """The SB3 zip (SB3's own format) and the policy's weights (``policy_arrays``), as a plain npz
    (no pickle)."""
    import io
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(out / MODEL_FILE, buffer.getvalue())
    atomic_savez(out / WEIGHTS_FILE, **policy_arrays(model))


def _whole(name, value, low=1):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise HandreachError(f"{name} {value!r}: must be a whole number of at least {low}")
    return int(value)


def run_baseline(out, algo: str, steps: int, config: Config | None = None, seed: int = 0,
                 n_eval: int | None = None, pairs_path=None, start_radius: float | None = None,
                 settings=(), progress: bool = False, tensorboard=None, eval_every: int | None = None,
                 curve_pairs: int = CURVE_PAIRS, log: bool = False):
    """Train ``algo`` for ``steps`` environment steps, save it and evaluate it into ``out``.

    ``settings``: 'name=value' assignments for the algorithm (``settings_for``).
    ``progress``: SB3's progress bar (needs tqdm and rich) while training, and the
    evaluation's bar. ``log``: without SB3's bar, one line on stderr per tenth of the
    training (with the learning curve's success so far), and the evaluation's progress
    (a bar on a terminal, one line per tenth off it). ``tensorboard``: a folder
    for SB3's TensorBoard logs. ``eval_every`` (default: a twentieth of ``steps``, at
    least one PPO rollout) and ``curve_pairs``: the learning curve's spacing and pairs.

    Writes out/model.zip, out/policy.npz, out/config.toml, out/baseline.json,
    out/learning.csv, out/evaluation.json and out/evaluation.reaches.csv, all after training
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
    chosen = settings_for(algo, settings, network(config, algo)[0])
    return _train_and_write(out, algo, steps, config, seed, chosen, n_eval, pairs_path, start_radius, progress,
                            tensorboard, eval_every, curve_pairs, log)


def config_settings(config: Config, algo: str) -> dict:
    """The SB3 constructor's settings (and n_envs) of the config's [ppo] or [sac] section: every
    key but the budget and the learning curve's."""
    from dataclasses import asdict
    section = asdict(getattr(config, algo))
    # The network's own settings (ppo.policy, lstm_size) are make_model's, not the constructor's.
    return {k: v for k, v in section.items() if k not in ("steps", "start_radius", "eval_every", "curve_pairs",
                                                       "checkpoint_seconds", "policy", "lstm_size")}


def train_folder(out, config: Config, resume: bool = False, n_eval: int | None = None, progress: bool = True):
    """``training.learner`` = 'ppo' or 'sac' into the run folder ``out`` (``rl.learner_folder``'s
    contract), then its evaluation (``n_eval`` random pairs, default evaluation.n; 0: none) and
    the baseline folder, baseline.json last.

    Either saves its whole state (``sb3_state``) in training-state.npz at a rollout's start (PPO:
    between two rollouts; SAC: between two updates, its replay buffer included), every
    ``checkpoint_seconds`` of its section and at Ctrl-C / SIGTERM (which then stops it with
    ``LearnerInterrupted``); a resumed run continues from there, to the bits of a run never
    stopped."""
    from ..runtime import interrupts
    from ..runtime.files import checked_path
    from . import learner_folder as folder
    out = checked_path(out, "run folder")
    if n_eval is not None:
        _whole("--n-eval", n_eval, low=0)
    with interrupts.watching(), folder.locked(out) as release:
        config, finished = folder.prepare(out, config, resume)
        algo = config.training.learner
        if finished:
            return folder.finished_record(out)
        folder.start(out, config)
        s = getattr(config, algo)
        from ..learning.runs import config_fingerprint
        checkpoint = dict(out=out, path=out / folder.STATE_FILE, fingerprint=config_fingerprint(config),
                          seconds=s.checkpoint_seconds)
        # Outside the training's rollouts a signal must not unwind SB3's and torch's code half-way:
        # the command line exits at once, the folder resuming from config.toml (and
        # training-state.npz once there is one).
        what = f"while preparing or evaluating {algo.upper()}"
        with interrupts.exit_at_once(folder.saved_line(out, what), cleanup=release):
            if progress:
                print(f"train: {algo.upper()} learner, {s.steps:,} environment steps; importing "
                      f"Stable-Baselines3 and torch", file=sys.stderr, flush=True)
            sb3, torch = import_sb3()
            chosen = settings_for(algo, ())
            chosen.update(config_settings(config, algo))
            return _train_and_write(out, algo, s.steps, config, config.training.seed, chosen,
                                    config.evaluation.n if n_eval is None else n_eval, None,
                                    s.start_radius or None, False, None, s.eval_every or None, s.curve_pairs,
                                    progress, keep_folder=True, checkpoint=checkpoint)


def _train_and_write(out, algo, steps, config, seed, chosen, n_eval, pairs_path, start_radius, progress,
                     tensorboard, eval_every, curve_pairs, log, keep_folder=False, checkpoint=None):
    sb3, torch = import_sb3()
    if eval_every is None:
        # A twentieth of the budget, and no closer than PPO's updates (its policy is fixed within a rollout).
        rollout = chosen["n_envs"] * chosen.get("n_steps", 1) if algo == "ppo" else 1
        eval_every = max(-(-steps // CURVE_ROWS), rollout)
    if progress:
        check_progress_bar()
    if tensorboard is not None:
        check_tensorboard(tensorboard)
    if n_eval == 0:
        pairs = None
    else:
        pairs = read_pairs(pairs_path, config) if pairs_path else \
            random_pairs(config, n_eval or config.evaluation.n, config.evaluation.seed)
    curve_at = random_pairs(config, curve_pairs, config.evaluation.seed)
    model = make_model(algo, config, seed, start_radius, settings=chosen, tensorboard=tensorboard)

    def evaluate_curve(model):
        # The current weights in numpy (as the final evaluation; ~50x faster than SB3's predict
        # per step), all pairs at once, at the training dt so that mean_steps counts the paper
        # learner's steps (all reaches).
        reaches = reach_pairs(NumpyPolicy(algo, policy_arrays(model), n_inputs=config.n_inputs),
                              config, curve_at, config.task.dt)
        n = len(reaches)
        return (sum(r.outcome == "reached" for r in reaches) / n, sum(r.outcome == "penalty" for r in reaches) / n,
                sum(r.outcome == "timeout" for r in reaches) / n, float(np.mean([len(r.torques) for r in reaches])))

    say = _TrainingLines(steps, curve_pairs) if log and not progress else None
    if checkpoint is None:
        curve = _curve_callback(evaluate_curve, eval_every, say)
        model.learn(total_timesteps=steps, callback=curve, progress_bar=progress)
    else:
        curve = _learn_resumably(model, algo, steps, evaluate_curve, eval_every, say, **checkpoint)
    train_seconds = curve.rows[-1]["train_seconds"]     # the learning curve's evaluations excluded

    # The final evaluation runs the saved weights, as 'handreach evaluate DIR' does.
    t0 = time.perf_counter()
    summary = rows = None
    if pairs is not None:
        reacher = BaselineReacher(config, NumpyPolicy(algo, policy_arrays(model),
                                                      n_inputs=config.n_inputs), algo, out)
        summary, rows = reacher.evaluate_rows(pairs, config.task.eval_dt, progress=progress or log)
        summary["pairs"] = str(pairs_path) if pairs_path else f"random (seed {config.evaluation.seed})"
    eval_seconds = time.perf_counter() - t0
    record = dict(
        handreach_version=__version__, algo=algo, learner=algo, env=ENV_ID, obs_mode="inputs",
        steps=int(model.num_timesteps), requested_steps=steps, seed=seed,
        start_radius=start_radius if start_radius is not None else config.curriculum.radius_max,
        settings=chosen, **_network_record(config, algo), train_seconds=train_seconds, eval_seconds=eval_seconds,
        success_rate=None if summary is None else summary["success_rate"],
        human_like_fraction=None if summary is None else summary.get("human_like_fraction"),
        eval_every=eval_every, curve_pairs=curve_pairs,
        tensorboard=None if tensorboard is None else str(tensorboard),
        stable_baselines3=sb3.__version__, torch=torch.__version__,
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(), python=platform.python_version(),
    )
    from ..runtime import interrupts
    # A signal waits for the folder to be written whole (or removed): the command line's exit at
    # once would skip write_folder's own cleanup and leave half a folder that blocks a rerun.
    with interrupts.deferred():
        write_folder(out, config, record, curve_csv_text(curve.rows, CURVE_COLUMNS), summary, rows,
                     lambda folder: save_model(model, folder), (MODEL_FILE, WEIGHTS_FILE),
                     keep_folder=keep_folder)
    return record, summary


class _TrainingLines:
    """One line on stderr per tenth of the training budget, from the learning curve's rows
    (off a terminal SB3 shows nothing while it trains), in the form of ``handreach train``'s."""

    def __init__(self, total: int, curve_pairs: int):
        self.total, self.curve_pairs = total, curve_pairs
        self.printed_tenth = 0
        self.t0 = time.perf_counter()

    def __call__(self, row: dict):
        tenth = min(10, (10 * row["env_steps"]) // self.total)
        if tenth > self.printed_tenth:
            self.printed_tenth = tenth
            print(f"baseline: {row['env_steps']:,}/{self.total:,} environment steps ({10 * tenth}%), "
                  f"{time.perf_counter() - self.t0:.0f} s; success {100 * row['success']:.1f}% "
                  f"on {self.curve_pairs} pairs without exploration", file=sys.stderr, flush=True)


def policy_arrays(model) -> dict:
    """What ``NumpyPolicy`` needs of the model: the policy's weights under the names ``save_model``
    gives them in policy.npz (a time input is the observation's, task.clock_seen: no arrays of its own)."""
    return {name.replace(".", "/"): t.detach().cpu().numpy() for name, t in model.policy.state_dict().items()}


def _network_record(config: Config, algo: str) -> dict:
    """baseline.json's words on a policy other than the MlpPolicy (nothing for that one, so a default
    run's record is what it always was)."""
    policy, lstm_size = network(config, algo)
    record = {}
    if policy == "lstm":
        import sb3_contrib
        record.update(policy=policy, lstm_size=lstm_size, sb3_contrib=sb3_contrib.__version__)
    return record


# ---- an SB3 learner's whole state between two rollouts: plain arrays by name, never a pickle -----
STATE_FORMAT = 1
# The attributes of the wrappers around each HandReachEnv that a step reads: SB3's Monitor (its
# episode so far, whose length feeds the learning curve), TimeLimit, OrderEnforcing and the
# passive checker (whether their first-call checks are done).
WRAPPER_FIELDS = ("rewards", "needs_reset", "total_steps", "_elapsed_steps", "_has_reset", "checked_reset",
                  "checked_step")
# SAC's replay buffer as SB3 fills it (next_observations is None with optimize_memory_usage).
REPLAY_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


# RecurrentPPO's _last_lstm_states: (hidden, cell) of the actor's LSTM, then of the critic's.
LSTM_STATE_KEYS = ("lstm_states/pi/h", "lstm_states/pi/c", "lstm_states/vf/h", "lstm_states/vf/c")


def _wrapper_chain(env) -> list:
    chain = [env]
    while hasattr(chain[-1], "env"):
        chain.append(chain[-1].env)
    return chain


def _is_sac(model) -> bool:
    sb3, _ = import_sb3()
    return isinstance(model, sb3.SAC)


def _optimisers(model) -> list:
    """(name, lr key, optimiser) of every Adam the learner steps. PPO's keeps the names its
    states had before SAC had any ('adam/...', 'lr'), so that a PPO folder saved then resumes."""
    if not _is_sac(model):
        return [("adam", "lr", model.policy.optimizer)]
    named = [("actor_adam", model.actor.optimizer), ("critic_adam", model.critic.optimizer),
             ("ent_coef_adam", model.ent_coef_optimizer)]    # None with a fixed ent_coef
    return [(name, f"{name}/lr", optimiser) for name, optimiser in named if optimiser is not None]


def sb3_state(model, curve, fingerprint: str) -> dict:
    """PPO's or SAC's whole state at a rollout's start (right after the previous update) as named
    arrays: the networks (SAC's target critic included), every Adam (moments, step, lr), SB3's
    counters and progress, the last observation and episode starts, every environment (its
    wrappers' counters and ``HandReachEnv.get_state``), the random streams (torch's, numpy's global
    one that minibatches are drawn from, Python's) and the learning curve (rows, counters, training
    seconds so far); for SAC besides, the entropy coefficient, the replay buffer's filled part and
    the action space's stream that the warm-up's random actions come from."""
    import random
    _, torch = import_sb3()
    arrays = {f"policy/{k}": v.detach().cpu().numpy().copy() for k, v in model.policy.state_dict().items()}
    for name, lr_key, optimiser in _optimisers(model):
        arrays[lr_key] = np.array(optimiser.param_groups[0]["lr"], np.float64)
        for i, state in optimiser.state_dict()["state"].items():
            for key, value in state.items():
                arrays[f"{name}/{i}/{key}"] = torch.as_tensor(value).detach().cpu().numpy().copy()
    arrays.update(format=np.array(STATE_FORMAT), config=np.array(fingerprint),
                  counters=np.array([model.num_timesteps, model._n_updates, model._episode_num], np.int64),
                  progress_remaining=np.array(model._current_progress_remaining, np.float64),
                  last_obs=np.array(model._last_obs, copy=True),
                  last_episode_starts=np.array(model._last_episode_starts, dtype=np.bool_, copy=True))
    lstm = getattr(model, "_last_lstm_states", None)
    if lstm is not None:   # RecurrentPPO: the LSTMs' states after the last step, where the next rollout goes on
        arrays.update({key: tensor.detach().cpu().numpy().copy() for key, tensor in zip(LSTM_STATE_KEYS, (*lstm.pi,
                                                                                                    *lstm.vf))})
    for i, env in enumerate(model.get_env().envs):
        chain = _wrapper_chain(env)
        for d, wrapper in enumerate(chain[:-1]):
            for name in WRAPPER_FIELDS:
                value = vars(wrapper).get(name)
                if value is not None:
                    arrays[f"env/{i}/w{d}/{name}"] = np.array(value, np.float64) if name == "rewards" else \
                        np.array(value)
        arrays.update({f"env/{i}/{k}": v for k, v in chain[-1].get_state().items()})
    if _is_sac(model):
        arrays.update(_sac_arrays(model))
    _, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    arrays.update(torch_rng=torch.get_rng_state().numpy().copy(), np_rng_keys=np.array(keys, np.uint32),
                  np_rng=np.array([pos, has_gauss], np.int64), np_rng_gauss=np.array(gauss, np.float64),
                  py_random=np.array(internal, np.int64),
                  py_random_gauss=np.array(math.nan if gauss_next is None else gauss_next, np.float64))
    arrays.update(curve.curve_state())
    return arrays


def _sac_arrays(model) -> dict:
    from .hand_reach import pcg64_words
    buffer = model.replay_buffer
    # Only the filled rows: SB3 allocates the whole buffer (1,000,000 by default) as zeros, which
    # the rows not yet written stay on resume too.
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {f"replay/{name}": getattr(buffer, name)[:filled] for name in REPLAY_FIELDS
              if getattr(buffer, name, None) is not None}
    arrays["replay/pos_full"] = np.array([buffer.pos, buffer.full], np.int64)
    arrays["action_space_rng"] = pcg64_words(model.action_space.np_random, "SAC's action space stream")
    if model.log_ent_coef is not None:
        arrays["log_ent_coef"] = model.log_ent_coef.detach().cpu().numpy().copy()
    return arrays


def read_sb3_state(path, fingerprint: str, algo: str) -> dict:
    """The arrays ``sb3_state`` saved in ``path`` for the config of ``fingerprint``; a corrupt or
    foreign file is a one-line HandreachError naming it."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:   # a truncated or foreign file: zipfile, numpy and OS errors alike
        raise HandreachError(f"{path}: not a readable training state ({type(exc).__name__}: {exc})") from None
    needed = ("format", "config", "counters", "last_obs", "torch_rng", "np_rng_keys", "curve/rows") + \
        (("replay/pos_full", "action_space_rng") if algo == "sac" else ())
    for key in needed:
        if key not in arrays:
            raise HandreachError(f"{path}: no '{key}' array; the file is not a {algo.upper()} training state")
    if arrays["format"].shape != () or int(arrays["format"]) != STATE_FORMAT:
        raise HandreachError(f"{path}: format {arrays['format']!r}; this handreach reads format {STATE_FORMAT}")
    if str(arrays["config"]) != fingerprint:
        raise HandreachError(f"{path}: saved for other settings than the folder's config.toml (was config.toml "
                             f"edited or replaced?); restore it or train into another folder")
    return arrays


def _first_line(exc) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def _load_optimiser(optimiser, name: str, lr: float, arrays):
    _, torch = import_sb3()
    state = {}
    for key, value in arrays.items():
        index, sep, field = key[len(name) + 1:].partition("/")
        if key.startswith(name + "/") and sep:
            state.setdefault(int(index), {})[field] = torch.from_numpy(np.array(value))
    saved = optimiser.state_dict()
    n_params = len(saved["param_groups"][0]["params"])
    # Before its first step an Adam has no state at all; after it, one per parameter.
    if state and sorted(state) != list(range(n_params)):
        raise ValueError(f"{name} holds the state of {len(state)} parameters, the optimiser has {n_params}")
    saved["state"] = state
    saved["param_groups"][0]["lr"] = lr
    optimiser.load_state_dict(saved)


def _load_model_state(path, model, arrays):
    """Before ``learn``: the networks, every Adam, SB3's counters, and SAC's entropy coefficient
    and replay buffer."""
    _, torch = import_sb3()
    algo = "SAC" if _is_sac(model) else "PPO"
    try:
        model.policy.load_state_dict({k[len("policy/"):]: torch.from_numpy(np.array(v))
                                      for k, v in arrays.items() if k.startswith("policy/")})
        for name, lr_key, optimiser in _optimisers(model):
            _load_optimiser(optimiser, name, float(arrays[lr_key]), arrays)
        if algo == "SAC":
            _load_sac(model, arrays)
        model.num_timesteps, model._n_updates, model._episode_num = (int(v) for v in arrays["counters"].tolist())
        model._current_progress_remaining = float(arrays["progress_remaining"])
    except (RuntimeError, KeyError, ValueError, TypeError) as exc:
        raise HandreachError(f"{path}: its weights, optimiser or replay buffer do not fit this {algo} "
                             f"({_first_line(exc)})") from None


def _load_sac(model, arrays):
    _, torch = import_sb3()
    if model.log_ent_coef is not None:
        with torch.no_grad():   # in place: the entropy coefficient's Adam holds this very tensor
            model.log_ent_coef.copy_(torch.from_numpy(np.array(arrays["log_ent_coef"])))
    buffer = model.replay_buffer
    pos, full = (int(v) for v in arrays["replay/pos_full"].tolist())
    filled = buffer.buffer_size if full else pos
    for name in REPLAY_FIELDS:
        target = getattr(buffer, name, None)
        if target is None:
            continue
        saved = arrays[f"replay/{name}"]
        if saved.shape != (filled, *target.shape[1:]) or filled > len(target):
            raise ValueError(f"replay/{name} has shape {saved.shape}, expected {(filled, *target.shape[1:])}")
        target[:filled] = saved
    buffer.pos, buffer.full = pos, bool(full)


def _load_rollout_state(path, model, curve, arrays):
    """At the training's start (after SB3's own reset of the environments): the last observation,
    the environments, the learning curve, and the random streams last."""
    import random
    from .hand_reach import pcg64_generator
    _, torch = import_sb3()
    try:
        last_obs = np.array(arrays["last_obs"])
        if last_obs.shape != np.shape(model._last_obs):
            raise ValueError(f"last_obs has shape {last_obs.shape}, expected {np.shape(model._last_obs)}")
        model._last_obs = last_obs
        model._last_episode_starts = np.array(arrays["last_episode_starts"], dtype=np.bool_)
        lstm = getattr(model, "_last_lstm_states", None)
        if lstm is not None:
            from sb3_contrib.common.recurrent.type_aliases import RNNStates
            saved = []
            for key, now in zip(LSTM_STATE_KEYS, (*lstm.pi, *lstm.vf)):
                value = np.array(arrays[key], np.float32)
                if value.shape != tuple(now.shape):
                    raise ValueError(f"{key} has shape {value.shape}, expected {tuple(now.shape)}")
                saved.append(torch.from_numpy(value))
            model._last_lstm_states = RNNStates((saved[0], saved[1]), (saved[2], saved[3]))
        for i, env in enumerate(model.get_env().envs):
            chain = _wrapper_chain(env)
            for d, wrapper in enumerate(chain[:-1]):
                for name in WRAPPER_FIELDS:
                    key = f"env/{i}/w{d}/{name}"
                    if key in arrays:
                        value = arrays[key]
                        setattr(wrapper, name, [float(v) for v in value.tolist()] if name == "rewards" else
                                bool(value) if value.dtype == np.bool_ else int(value))
            prefix = f"env/{i}/"
            chain[-1].set_state({k[len(prefix):]: v for k, v in arrays.items()
                                 if k.startswith(prefix) and not k[len(prefix):].startswith("w")})
        curve.set_curve_state(arrays)
        if "action_space_rng" in arrays:
            # In place: the environments' own action space may be this very object.
            model.action_space.np_random.bit_generator.state = \
                pcg64_generator(arrays["action_space_rng"]).bit_generator.state
        np.random.set_state(("MT19937", np.array(arrays["np_rng_keys"], np.uint32), int(arrays["np_rng"][0]),
                             int(arrays["np_rng"][1]), float(arrays["np_rng_gauss"])))
        gauss = float(arrays["py_random_gauss"])
        random.setstate((3, tuple(int(v) for v in arrays["py_random"].tolist()),
                         None if math.isnan(gauss) else gauss))
        torch.set_rng_state(torch.from_numpy(np.array(arrays["torch_rng"], np.uint8)))
    except (KeyError, ValueError, TypeError, RuntimeError, HandreachError) as exc:
        raise HandreachError(f"{path}: its environments or random streams do not fit this "
                             f"{'SAC' if _is_sac(model) else 'PPO'} ({_first_line(exc)})") from None


def _learn_resumably(model, algo, steps, evaluate_curve, eval_every, say, out, path, fingerprint, seconds):
    """PPO's or SAC's ``learn`` from ``path``'s state if there is one, saving its whole state there
    every ``seconds`` at a rollout's start (PPO: between two rollouts; SAC: between two updates,
    every ``train_freq`` steps), at a signal (then ``LearnerInterrupted``, also for one that came
    after the last rollout's start) and at the end. Returns the learning-curve callback."""
    from ..runtime import interrupts
    from . import learner_folder as folder
    arrays = read_sb3_state(path, fingerprint, algo) if Path(path).is_file() else None
    last = [time.perf_counter()]
    saved_at = [None]

    def save(curve):
        atomic_savez(path, **sb3_state(model, curve, fingerprint))
        last[0], saved_at[0] = time.perf_counter(), int(model.num_timesteps)

    def boundary(curve) -> bool:
        stop = interrupts.pending() is not None
        if stop or time.perf_counter() - last[0] >= seconds:
            save(curve)
        return stop

    def resume(curve):
        _load_rollout_state(path, model, curve, arrays)
        last[0] = time.perf_counter()

    curve = _curve_callback(evaluate_curve, eval_every, say, boundary=boundary,
                            resume=None if arrays is None else resume)
    with interrupts.deferred():   # a signal only sets the flag: the state is saved whole, between rollouts
        if arrays is not None:
            _load_model_state(path, model, arrays)
        model.learn(total_timesteps=steps - model.num_timesteps, callback=curve, reset_num_timesteps=False)
        if not curve.stopped:
            save(curve)
        signum = interrupts.take()
    # A signal after the last rollout's start stops the run too, its state saved at the end: the
    # one who sent it is told so rather than finding it ignored.
    if signum is not None:
        raise folder.LearnerInterrupted(signum, saved_at[0], out, "environment step")
    return curve
