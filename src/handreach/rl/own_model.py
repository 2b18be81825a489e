"""A Stable-Baselines3 model trained the user's own way, saved as a baseline's folder.

``save_model_folder(model, out)`` writes the folder that ``handreach baseline`` writes
(``rl.baseline_folder``), so that ``handreach evaluate``, ``compare-runs``, ``figures``,
``compare`` and ``report`` read it as they read any baseline:

DIR/
  policy.npz       the policy's weights under their torch names ('.' written '/'), and the
                   observation statistics of the ``VecNormalize`` it was trained behind
                   (``vec_normalize/obs_rms/mean``, ``.../obs_rms/var``, ``.../clip_obs``,
                   ``.../epsilon``, ``.../norm_obs``): plain arrays, no pickle
  model.zip        SB3's own save (``PPO.load``; handreach never reads it)
  config.toml      the config the policy reaches in
  learning.csv     the header of a baseline's curve and no rows: the model's training was not
                   logged by handreach ("no learning curve" in ``figures`` and ``report``)
  evaluation.json, evaluation.reaches.csv   its evaluation (unless ``evaluate=False``)
  baseline.json    algo ('ppo' or 'sac', from the model's class), ``source: "own"``, steps,
                   seed, the model's settings, versions (written last: marks a complete folder)

``baseline_folder.NumpyPolicy`` runs the weights in numpy and normalises each observation
as ``VecNormalize.normalize_obs`` does at inference. Reward normalisation (``norm_reward``)
changes only the rewards the model learned from, never its actions, so it is recorded
in baseline.json and not needed to reach.

Needs Stable-Baselines3 and torch (the model is theirs); reading the folder back needs neither.
"""
from __future__ import annotations

import inspect
import io
import math
import os
import platform
from pathlib import Path

import numpy as np

from .._version import __version__
from ..analysis.evaluation import random_pairs, read_pairs
from ..config import Config
from ..errors import HandreachError
from ..model.pairs import check_pairs
from ..runtime.files import atomic_savez, atomic_write_bytes
from . import ENV_ID
from .baseline_folder import (MODEL_FILE, NORMALIZE_PREFIX, WEIGHTS_FILE, BaselineReacher, NumpyPolicy,
                              check_out, curve_csv_text, write_folder)

__all__ = ["SOURCE", "save_model_folder"]

SOURCE = "own"              # baseline.json's "source" of a folder written here
CHECK_OBSERVATIONS = 64     # random observations on which the saved policy must act as the model does
CHECK_TOLERANCE = 1e-4      # largest action difference allowed there (float32 rounding is ~1e-6)


def save_model_folder(model, out, config: Config | None = None, *, vec_normalize=None, evaluate: bool = True,
                      n_eval: int | None = None, pairs=None, seed: int | None = None,
                      progress: bool = False) -> tuple[dict, dict | None]:
    """Save a Stable-Baselines3 PPO or SAC trained on ``HandReach-v0`` as a baseline's folder.

    Parameters
    ----------
    model : stable_baselines3.PPO or stable_baselines3.SAC
        The trained model, with SB3's default ``MlpPolicy`` network (any ``net_arch``
        sizes; PPO's tanh and SAC's ReLU activations, no gSDE, no custom features extractor).
    out : str or os.PathLike
        A new or empty folder.
    config : Config, optional
        The config the model was trained in; default: that of the environment the model
        holds (``model.get_env()``), else ``Config()``. Its ``n_inputs`` must be the width
        of the model's observations. A config whose task, arm or sensor differ from those of
        the model's environment is refused.
    vec_normalize : stable_baselines3 VecNormalize, optional
        The normalisation the model was trained behind (its observation statistics are saved
        in policy.npz); default: the ``VecNormalize`` wrapping ``model.get_env()``, if any.
    evaluate : bool
        Evaluate the saved policy into evaluation.json (as ``handreach evaluate DIR``).
    n_eval : int, optional
        Random evaluation pairs (default ``evaluation.n`` of the config, its evaluation seed).
    pairs : array_like (n, 4), str or os.PathLike, optional
        The evaluation's pairs instead: an array or a pairs CSV.
    seed : int, optional
        The seed baseline.json records (``compare-runs`` treats the seed as the unit);
        default ``model.seed``.
    progress : bool
        The evaluation's progress on stderr.

    Returns
    -------
    (dict, dict or None)
        baseline.json's record and the evaluation's summary (None with ``evaluate=False``).

    Raises
    ------
    HandreachError
        One line naming the culprit: a model other than PPO or SAC, observations of another
        width than ``config.n_inputs``, a policy network ``NumpyPolicy`` cannot run, a
        ``VecNormalize`` of another observation shape, a folder that is not new or empty.
    """
    sb3, torch = _import_sb3()
    out = Path(out)
    algo = _algo(model, sb3)
    config = _config(model, config)
    _check_spaces(model, config)
    _check_network(model, algo, torch)
    seed = _seed(model, seed)
    vec_normalize = _vec_normalize(model, vec_normalize, config)
    _api_names(check_out, out)
    if n_eval is not None and (isinstance(n_eval, bool) or not isinstance(n_eval, (int, np.integer)) or n_eval < 1):
        raise HandreachError(f"n_eval {n_eval!r}: must be a whole number of at least 1")

    weights = {name.replace(".", "/"): t.detach().cpu().numpy() for name, t in model.policy.state_dict().items()}
    weights.update(normalization_arrays(vec_normalize))
    policy = NumpyPolicy(algo, weights, f"{out / WEIGHTS_FILE}", config.n_inputs)
    _check_acts_alike(model, policy, vec_normalize, config)

    summary = rows = None
    if evaluate:
        chosen, source = _pairs(pairs, n_eval, config)
        reacher = BaselineReacher(config, policy, algo, out)
        summary, rows = reacher.evaluate_rows(chosen, config.task.eval_dt, progress=progress)
        summary["pairs"] = source
    record = dict(
        handreach_version=__version__, algo=algo, source=SOURCE, env=ENV_ID, obs_mode="inputs",
        steps=int(model.num_timesteps), seed=seed, settings=model_settings(model),
        vec_normalize=None if vec_normalize is None else dict(
            norm_obs=bool(vec_normalize.norm_obs), norm_reward=bool(vec_normalize.norm_reward),
            clip_obs=float(vec_normalize.clip_obs), clip_reward=float(vec_normalize.clip_reward),
            epsilon=float(vec_normalize.epsilon), gamma=float(vec_normalize.gamma)),
        success_rate=None if summary is None else summary["success_rate"],
        stable_baselines3=sb3.__version__, torch=torch.__version__,
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(), python=platform.python_version(),
    )

    def write_policy(folder: Path):
        buffer = io.BytesIO()
        model.save(buffer)
        atomic_write_bytes(folder / MODEL_FILE, buffer.getvalue())
        atomic_savez(folder / WEIGHTS_FILE, **weights)

    from .baselines import CURVE_COLUMNS
    _api_names(write_folder, out, config, record, curve_csv_text([], CURVE_COLUMNS), summary, rows, write_policy,
               (MODEL_FILE, WEIGHTS_FILE))
    return record, summary


def normalization_arrays(vec_normalize) -> dict:
    """The arrays of policy.npz that carry a ``VecNormalize``'s observation statistics
    (``NumpyPolicy.NORMALIZE_KEYS``); none without one."""
    if vec_normalize is None:
        return {}
    rms = vec_normalize.obs_rms
    return {f"{NORMALIZE_PREFIX}obs_rms/mean": np.array(rms.mean, dtype=np.float64),
            f"{NORMALIZE_PREFIX}obs_rms/var": np.array(rms.var, dtype=np.float64),
            f"{NORMALIZE_PREFIX}clip_obs": np.array(vec_normalize.clip_obs, dtype=np.float64),
            f"{NORMALIZE_PREFIX}epsilon": np.array(vec_normalize.epsilon, dtype=np.float64),
            f"{NORMALIZE_PREFIX}norm_obs": np.array(bool(vec_normalize.norm_obs))}


def model_settings(model) -> dict:
    """The model's constructor settings that are plain values (numbers, words, flags), its
    ``n_envs`` and its policy's ``net_arch``: what baseline.json records as ``settings``."""
    settings = {"n_envs": int(model.n_envs)}
    for name in inspect.signature(type(model).__init__).parameters:
        if name in ("self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, (bool, int, str)) or value is None or (isinstance(value, float) and math.isfinite(value)):
            settings[name] = value
    settings["net_arch"] = getattr(model.policy, "net_arch", None)
    return settings


# ---- the checks -------------------------------------------------------------------
def _import_sb3():
    from .baselines import import_sb3
    return import_sb3()


def _api_names(function, *args):
    """``function(*args)``, its errors naming the keyword ``out`` rather than the CLI's ``--out``."""
    try:
        return function(*args)
    except HandreachError as exc:
        text = str(exc)
        raise HandreachError("out " + text[len("--out "):] if text.startswith("--out ") else text) from None


def _algo(model, sb3) -> str:
    if isinstance(model, sb3.PPO):
        return "ppo"
    if isinstance(model, sb3.SAC):
        return "sac"
    raise HandreachError(f"model: {type(model).__name__} is not allowed; allowed: Stable-Baselines3's PPO, SAC")


# Sections of the config that the environment does not read: a config given beside the
# model's environment may differ there (evaluation pairs, the paper learner's training).
ENV_FREE_SECTIONS = ("training", "evaluation")


def _config(model, config):
    env_config = None
    env = model.get_env()
    if env is not None:
        try:
            env_config = env.get_attr("config", indices=[0])[0]
        except (AttributeError, IndexError, TypeError):
            env_config = None
        if not isinstance(env_config, Config):
            env_config = None
    if config is None:
        return env_config or Config()
    if not isinstance(config, Config):
        raise HandreachError(f"config: expected a handreach Config, got {type(config).__name__}")
    if env_config is not None:
        given, used = config.to_dict(), env_config.to_dict()
        for section in used:
            if section in ENV_FREE_SECTIONS:
                continue
            for key, value in used[section].items():
                if given.get(section, {}).get(key) != value:
                    raise HandreachError(f"config: {section}.{key} = {given.get(section, {}).get(key)!r}, but the "
                                         f"model's environment ran {section}.{key} = {value!r}; pass the config it "
                                         f"was trained in (or config=None to take the environment's)")
    return config


def _check_spaces(model, config):
    obs_space, act_space = model.observation_space, model.action_space
    shape = getattr(obs_space, "shape", None)
    if type(obs_space).__name__ != "Box" or shape != (config.n_inputs,):
        raise HandreachError(f"model: observation space {_space(obs_space)} does not match the config's "
                             f"{config.n_inputs} inputs (config.n_inputs); allowed: Box of shape "
                             f"({config.n_inputs},), HandReach-v0 with obs_mode='inputs'")
    if (type(act_space).__name__ != "Box" or act_space.shape != (2,)
            or not (np.all(act_space.low == -1.0) and np.all(act_space.high == 1.0))):
        raise HandreachError(f"model: action space {_space(act_space)} is not allowed; allowed: Box(-1, 1, (2,)), "
                             f"HandReach-v0's")


def _space(space) -> str:
    """A space in one line: its class and shape (a Box's repr lists its bounds over several lines)."""
    return f"{type(space).__name__}{getattr(space, 'shape', '')}"


def _check_network(model, algo, torch):
    """What ``NumpyPolicy`` runs: Linear layers with tanh (PPO) or ReLU (SAC) between them
    (any number, any widths), a plain FlattenExtractor, PPO's Gaussian mean / SAC's
    tanh-squashed mean, no gSDE."""
    from stable_baselines3.common.torch_layers import FlattenExtractor
    nn = torch.nn
    allowed = (f"allowed: MlpPolicy with {'tanh' if algo == 'ppo' else 'ReLU'} hidden layers of any sizes "
               f"(net_arch), no gSDE, SB3's own features extractor")
    if getattr(model, "use_sde", False):
        raise HandreachError(f"model: uses gSDE (use_sde=True), which NumpyPolicy cannot run; {allowed}")
    policy = model.policy
    if algo == "ppo":
        extractors = [getattr(policy, name, None) for name in ("features_extractor", "pi_features_extractor")]
        latent, head, activation = policy.mlp_extractor.policy_net, policy.action_net, nn.Tanh
        where = "mlp_extractor.policy_net"
        if getattr(policy, "squash_output", False):
            raise HandreachError(f"model: its policy squashes its output (squash_output=True); {allowed}")
        if type(policy.action_dist).__name__ != "DiagGaussianDistribution":
            raise HandreachError(f"model: its action distribution is {type(policy.action_dist).__name__}; "
                                 f"{allowed} (a Gaussian)")
    else:
        actor = policy.actor
        extractors = [actor.features_extractor]
        latent, head, activation = actor.latent_pi, actor.mu, nn.ReLU
        where = "actor.latent_pi"
    for extractor in extractors:
        if extractor is not None and type(extractor) is not FlattenExtractor:
            raise HandreachError(f"model: its features extractor is {type(extractor).__name__}, which NumpyPolicy "
                                 f"cannot run; {allowed}")
    if type(head) is not nn.Linear:
        raise HandreachError(f"model: its action layer is {type(head).__name__}, not one Linear layer; {allowed}")
    modules = list(latent.children()) if isinstance(latent, nn.Sequential) else [latent]
    expected = nn.Linear
    for i, module in enumerate(modules):
        if type(module) is not expected:
            raise HandreachError(f"model: {where}[{i}] is {type(module).__name__}, expected {expected.__name__}, "
                                 f"which NumpyPolicy cannot run otherwise; {allowed}")
        expected = activation if expected is nn.Linear else nn.Linear
    if modules and expected is not nn.Linear:
        raise HandreachError(f"model: {where} ends in a Linear layer without its activation; {allowed}")


def _seed(model, seed):
    seed = model.seed if seed is None else seed
    if seed is None:
        raise HandreachError("seed: the model has no seed (it was made with seed=None); pass seed=N, "
                             "which baseline.json records (compare-runs treats the seed as the unit)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise HandreachError(f"seed {seed!r}: must be a whole number of at least 0")
    return int(seed)


def _vec_normalize(model, vec_normalize, config):
    from stable_baselines3.common.vec_env import VecNormalize, unwrap_vec_normalize
    if vec_normalize is None:
        env = model.get_env()
        return None if env is None else unwrap_vec_normalize(env)
    if not isinstance(vec_normalize, VecNormalize):
        raise HandreachError(f"vec_normalize: expected SB3's VecNormalize, got {type(vec_normalize).__name__}")
    mean = getattr(vec_normalize.obs_rms, "mean", None)
    if not isinstance(mean, np.ndarray) or mean.shape != (config.n_inputs,):
        shape = dict if isinstance(vec_normalize.obs_rms, dict) else getattr(mean, "shape", None)
        raise HandreachError(f"vec_normalize: its observation statistics have shape {shape}, expected "
                             f"({config.n_inputs},) (config.n_inputs; one statistic per input)")
    return vec_normalize


def _check_acts_alike(model, policy: NumpyPolicy, vec_normalize, config):
    """The saved policy must act as the model does (``predict``, deterministic) on random
    observations: the last guard against a network the checks above did not foresee."""
    obs = np.random.default_rng(0).uniform(0.0, 1.0, (CHECK_OBSERVATIONS, config.n_inputs)).astype(np.float32)
    seen = obs if vec_normalize is None else vec_normalize.normalize_obs(obs)
    want = np.asarray(model.predict(seen, deterministic=True)[0], dtype=np.float64)
    got = policy(obs)
    worst = float(np.max(np.abs(got - want)))
    if not worst <= CHECK_TOLERANCE:
        raise HandreachError(f"model: its policy acts otherwise than NumpyPolicy runs its weights (actions differ "
                             f"by up to {worst:.3g} on random observations); allowed: SB3's default MlpPolicy "
                             f"network (any net_arch sizes)")


def _pairs(pairs, n_eval, config):
    if pairs is None:
        n = n_eval or config.evaluation.n
        return random_pairs(config, n, config.evaluation.seed), f"random (seed {config.evaluation.seed})"
    if isinstance(pairs, (str, os.PathLike)):
        return read_pairs(pairs, config), str(pairs)
    chosen = check_pairs(pairs, config.arm_params(), "pairs array")
    return chosen, f"array of {len(chosen)} pairs"
