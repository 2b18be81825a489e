"""Stable-Baselines3 PPO and SAC on ``HandReach-v0``, evaluated like the paper's learner
(``handreach baseline``).

Stable-Baselines3 and torch are an optional extra (``pip install 'handreach[sb3]'``)
and are imported only inside the functions that need them.

Evaluation: every start/target pair is reached from rest by the trained policy
acting deterministically in the environment at ``task.eval_dt`` (0.01 s, as
``handreach evaluate``), all pairs at once in ``HandReachVectorEnv``; the reaches
go through ``handreach.evaluation.evaluate_policy``, so the metrics are those of
``handreach evaluate``. SB3 policies have no critic output comparable to the
paper's V, so ``Reach.values`` is NaN.
"""
from __future__ import annotations

import io
import json
import platform
import time
from pathlib import Path

import numpy as np

from . import __version__
from .config import Config
from .core import arm as arm_core
from .core.task import OUTCOME_NAMES, PENALTY, REACHED, TIMEOUT
from .errors import HandreachError
from .evaluation import evaluate_policy, random_pairs, read_pairs, write_rows_csv
from .files import atomic_savez, atomic_write_bytes, atomic_write_text
from .policy import Reach

ALGOS = ("ppo", "sac")
MODEL_FILE = "model.zip"
WEIGHTS_FILE = "policy.npz"
BASELINE_FILE = "baseline.json"
EVALUATION_FILE = "evaluation.json"

# Settings tried (docs/baselines.md). PPO: 8 environments x 256 steps per update
# (so it trains in whole rollouts of 2048 steps), otherwise SB3's defaults.
# SAC: SB3's defaults (one gradient step per environment step).
PPO_SETTINGS = dict(n_envs=8, n_steps=256, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                    gae_lambda=0.95, ent_coef=0.0)
SAC_SETTINGS = dict(n_envs=1, buffer_size=1_000_000, learning_starts=1000, batch_size=256,
                    learning_rate=3e-4, gamma=0.99, tau=0.005, train_freq=1, gradient_steps=1)


def import_sb3():
    """(stable_baselines3, torch), or a HandreachError saying how to install them."""
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise HandreachError(f"the baselines need Stable-Baselines3 and torch ({exc.name} is missing): "
                             f"pip install 'handreach[sb3]'") from None
    return stable_baselines3, torch


def settings_for(algo: str) -> dict:
    if algo not in ALGOS:
        raise HandreachError(f"algo {algo!r} is not allowed; allowed: {', '.join(ALGOS)}")
    return dict(PPO_SETTINGS if algo == "ppo" else SAC_SETTINGS)


def make_model(algo: str, config: Config, seed: int, start_radius: float | None = None, threads: int = 1):
    """An untrained SB3 model on ``HandReach-v0`` (65 inputs, training dt) with the settings above.

    ``threads`` torch threads: one is fastest for these small networks.
    """
    sb3, torch = import_sb3()
    from stable_baselines3.common.env_util import make_vec_env

    from .envs.hand_reach import HandReachEnv
    settings = settings_for(algo)
    torch.set_num_threads(threads)
    n_envs = settings.pop("n_envs")
    env = make_vec_env(HandReachEnv, n_envs=n_envs, seed=seed,
                       env_kwargs=dict(config=config, start_radius=start_radius))
    cls = sb3.PPO if algo == "ppo" else sb3.SAC
    return cls("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **settings)


def reach_pairs(predict, config: Config, pairs: np.ndarray, dt: float) -> list[Reach]:
    """Reach every pair from rest with ``predict(obs (n, 65)) -> actions (n, 2)``, all arms at once."""
    from .envs.vector import HandReachVectorEnv
    pairs = np.asarray(pairs, dtype=float)
    n = len(pairs)
    env = HandReachVectorEnv(n, config, dt=dt)
    obs, _ = env.reset(options={"start": pairs[:, :2], "target": pairs[:, 2:]})
    p = env.config.arm_params()
    tau_max = np.array([p[arm_core.TAU_MAX1], p[arm_core.TAU_MAX2]])
    states = np.zeros((env.max_steps + 1, n, 4))
    torques = np.zeros((env.max_steps, n, 2))
    states[0] = env.states
    alive = np.ones(n, np.bool_)
    lengths = np.full(n, env.max_steps)
    outcomes = np.full(n, TIMEOUT)
    for k in range(env.max_steps):
        actions = np.asarray(predict(obs), dtype=np.float64).reshape(n, 2)
        torques[k] = np.clip(actions, -1.0, 1.0) * tau_max
        obs, rewards, terminated, truncated, _ = env.step(actions)
        # Arms that ended are autoreset by the next step: their rows stop here.
        states[k + 1, alive] = env.states[alive]
        ended = alive & (terminated | truncated)
        outcomes[ended & terminated & (rewards > 0)] = REACHED
        outcomes[ended & terminated & (rewards < 0)] = PENALTY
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
    """(summary, rows) of ``evaluate_policy`` for an SB3 model acting deterministically."""
    dt = config.task.eval_dt if dt is None else dt
    reaches = reach_pairs(lambda obs: model.predict(obs, deterministic=True)[0], config, pairs, dt)
    by_pair = iter(reaches)

    def reach_fn(start, target, _dt):
        reach = next(by_pair)
        assert reach.start == (float(start[0]), float(start[1]))
        assert reach.target == (float(target[0]), float(target[1]))
        return reach

    return evaluate_policy(reach_fn, pairs, dt)


def save_model(model, out: Path):
    """The SB3 zip (SB3's own format) and the policy's weights as a plain npz (no pickle)."""
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(out / MODEL_FILE, buffer.getvalue())
    weights = {name.replace(".", "/"): t.detach().cpu().numpy() for name, t in model.policy.state_dict().items()}
    atomic_savez(out / WEIGHTS_FILE, **weights)


def check_out(out: Path):
    if out.exists() and not out.is_dir():
        raise HandreachError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if (out / BASELINE_FILE).is_file():
            raise HandreachError(f"--out {out}: already holds a baseline ({BASELINE_FILE}); "
                                 f"choose a new or empty folder")
        raise HandreachError(f"--out {out}: is not empty; choose a new or empty folder")


def run_baseline(out, algo: str, steps: int, config: Config | None = None, seed: int = 0,
                 n_eval: int | None = None, pairs_path=None, start_radius: float | None = None) -> dict:
    """Train ``algo`` for ``steps`` environment steps, save it and evaluate it into ``out``.

    Writes out/model.zip, out/policy.npz, out/config.toml, out/baseline.json,
    out/evaluation.json and out/evaluation.csv; returns (baseline.json dict, evaluation summary).
    """
    out = Path(out)
    config = config or Config()
    settings = settings_for(algo)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise HandreachError(f"--steps {steps!r}: must be a whole number of at least 1")
    if n_eval is not None and n_eval < 1:
        raise HandreachError(f"--n-eval {n_eval}: must be at least 1")
    check_out(out)
    pairs = read_pairs(pairs_path, config) if pairs_path else \
        random_pairs(config, n_eval or config.evaluation.n, config.evaluation.seed)
    sb3, torch = import_sb3()
    model = make_model(algo, config, seed, start_radius)

    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    train_seconds = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    save_model(model, out)
    atomic_write_text(out / "config.toml", config.to_toml())

    t0 = time.perf_counter()
    summary, rows = evaluate_model(model, config, pairs)
    eval_seconds = time.perf_counter() - t0
    summary["pairs"] = str(pairs_path) if pairs_path else f"random (seed {config.evaluation.seed})"
    write_rows_csv(out / "evaluation.csv", rows)
    atomic_write_text(out / EVALUATION_FILE, json.dumps(summary, indent=2) + "\n")

    record = dict(
        handreach_version=__version__, algo=algo, env="HandReach-v0", obs_mode="inputs",
        steps=int(model.num_timesteps), requested_steps=steps, seed=seed,
        start_radius=start_radius if start_radius is not None else config.curriculum.radius_max,
        settings=settings, train_seconds=train_seconds, eval_seconds=eval_seconds,
        success_rate=summary["success_rate"],
        stable_baselines3=sb3.__version__, torch=torch.__version__,
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(), python=platform.python_version(),
    )
    atomic_write_text(out / BASELINE_FILE, json.dumps(record, indent=2) + "\n")
    return record, summary
