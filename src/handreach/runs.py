"""The run folder written by ``handreach train``, and its checkpoint.

RUN/
  config.toml      the whole resolved config
  checkpoint.npz   weights, learner state, random state, partial block statistics (no pickle)
  learning.csv     one row per block of trials, never ahead of the checkpoint
  train.json       trials, steps, wall seconds, microseconds per learning step, versions
  .lock            held (flock) by the one process that writes the run

Every file but learning.csv is replaced atomically (``handreach.files``);
learning.csv is appended block by block and cut back to the checkpoint when a
write fails or a run resumes. A folder with config.toml but no checkpoint is a
run at trial 0: its checkpoint is drawn again from the config's seed.
"""
from __future__ import annotations

import hashlib
import json
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import Config, added_settings
from .core import learner as learner_core
from .errors import HandreachError
from .files import atomic_savez, atomic_write_text

CONFIG_FILE = "config.toml"
CHECKPOINT_FILE = "checkpoint.npz"
LEARNING_FILE = "learning.csv"
TRAIN_FILE = "train.json"
LOCK_FILE = ".lock"
LEARNING_COLUMNS = ("trial_end", "trials", "success", "penalty", "timeout", "mean_steps",
                    "mean_steps_success", "n_max", "amplitude", "start_radius")   # learning.csv, in order
RUN_FILES = (CONFIG_FILE, CHECKPOINT_FILE, LEARNING_FILE, TRAIN_FILE, LOCK_FILE)  # a run's own files
CHECKPOINT_FORMAT = 1
BASELINE_FILE = "baseline.json"   # what marks a folder of 'handreach baseline' (``is_baseline``)


@dataclass
class Checkpoint:
    """Everything a resumed run needs, besides the config."""
    w_in: np.ndarray           # (n_inputs + 1, hidden)
    w_out: np.ndarray          # (hidden + 1, 3)
    learner_state: np.ndarray  # core.learner indices N_MAX ... STEPS
    rng_state: np.ndarray      # 4 x uint64, xoshiro256**
    block_stats: np.ndarray    # statistics of the block of trials in progress

    @property
    def trials(self) -> int:
        return int(self.learner_state[learner_core.TRIALS])

    @property
    def steps(self) -> int:
        return int(self.learner_state[learner_core.STEPS])


def config_fingerprint(config: Config) -> str:
    """A digest of every setting but the trial budget (which a resumed run may raise) and
    the settings added later while at their defaults (``config.added_settings``: the
    digest of a run saved before one existed stays its own): the checkpoint carries it,
    so that a config.toml edited or replaced under it is noticed."""
    added = added_settings()
    settings = {section: {k: v for k, v in keys.items() if not ((section, k) in added and added[section, k] == v)}
                for section, keys in config.to_dict().items()}
    settings["training"] = {k: v for k, v in settings["training"].items() if k != "trials"}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]


def save_checkpoint(run_dir, ckpt: Checkpoint, config: Config):
    atomic_savez(Path(run_dir) / CHECKPOINT_FILE, format=np.array(CHECKPOINT_FORMAT),
                 config=np.array(config_fingerprint(config)),
                 w_in=ckpt.w_in, w_out=ckpt.w_out, learner_state=ckpt.learner_state,
                 rng_state=ckpt.rng_state, block_stats=ckpt.block_stats)


def load_checkpoint(run_dir, config: Config) -> Checkpoint:
    """Load and check a checkpoint against the config; a clear error if missing or corrupt."""
    path = Path(run_dir) / CHECKPOINT_FILE
    if not path.is_file():
        raise HandreachError(f"{path}: no checkpoint here (is {run_dir} a folder written by 'handreach train'?)")
    hidden = config.learner.hidden
    expected = {
        "format": ((), np.integer),
        "w_in": ((config.n_inputs + 1, hidden), np.floating),
        "w_out": ((hidden + 1, 3), np.floating),
        "learner_state": ((learner_core.N_LEARNER_STATE,), np.floating),
        "rng_state": ((4,), np.unsignedinteger),
        "block_stats": ((learner_core.N_STATS,), np.floating),
    }
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {}
            for key, (shape, kind) in expected.items():
                if key not in data.files:
                    raise HandreachError(f"{path}: corrupt checkpoint (no '{key}' array)")
                value = data[key]
                if value.shape != shape or not np.issubdtype(value.dtype, kind):
                    raise HandreachError(f"{path}: corrupt checkpoint ('{key}' is {value.dtype}{list(value.shape)}, "
                                         f"expected shape {list(shape)} for hidden = {hidden})")
                arrays[key] = value.copy()
            fingerprint = str(data["config"]) if "config" in data.files else None   # older checkpoints have none
    except HandreachError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise HandreachError(f"{path}: corrupt checkpoint ({type(exc).__name__}: {exc})") from None
    if int(arrays.pop("format")) != CHECKPOINT_FORMAT:
        raise HandreachError(f"{path}: checkpoint format is not {CHECKPOINT_FORMAT}")
    for key in ("w_in", "w_out", "learner_state", "block_stats"):
        if not np.all(np.isfinite(arrays[key])):
            raise HandreachError(f"{path}: corrupt checkpoint ('{key}' holds NaN or infinity)")
    if fingerprint is not None and fingerprint != config_fingerprint(config):
        raise HandreachError(f"{path}: written for other settings than {Path(run_dir) / CONFIG_FILE} holds "
                             f"(was config.toml edited or replaced?); restore the run's config.toml")
    ls = arrays["learner_state"]
    for name, value, low in (("trial counter", ls[learner_core.TRIALS], 0.0),
                             ("step counter", ls[learner_core.STEPS], ls[learner_core.TRIALS]),
                             ("trials of the block in progress", arrays["block_stats"][learner_core.S_TRIALS], 0.0)):
        if not (value >= low and value == np.floor(value)):
            raise HandreachError(f"{path}: corrupt checkpoint ({name} = {value!r}; allowed: a whole number "
                                 f">= {low:g})")
    if not ls[learner_core.N_MAX] >= 1.0:
        raise HandreachError(f"{path}: corrupt checkpoint (N_max = {ls[learner_core.N_MAX]!r} steps; allowed: >= 1)")
    if not ls[learner_core.RADIUS] > config.task.touch_size:
        raise HandreachError(f"{path}: corrupt checkpoint (start radius = {ls[learner_core.RADIUS]!r} m; allowed: "
                             f"above task.touch_size, {config.task.touch_size} m)")
    ckpt = Checkpoint(w_in=arrays["w_in"].astype(np.float64), w_out=arrays["w_out"].astype(np.float64),
                      learner_state=arrays["learner_state"].astype(np.float64),
                      rng_state=arrays["rng_state"].astype(np.uint64),
                      block_stats=arrays["block_stats"].astype(np.float64))
    return ckpt


def load_config(run_dir) -> Config:
    path = Path(run_dir) / CONFIG_FILE
    if not Path(run_dir).is_dir():
        raise HandreachError(f"{run_dir}: no such run folder")
    if not path.is_file():
        raise HandreachError(f"{path}: missing (is {run_dir} a folder written by 'handreach train'?)")
    config = Config.load(path)
    missing = _missing_settings(tomllib.loads(path.read_bytes().decode("utf-8-sig")))
    if missing:
        what = "empty" if len(missing) == len(_missing_settings({})) else f"has no {missing[0]}"
        raise HandreachError(f"{path}: {what} ({len(missing)} settings missing); a run's config is written whole "
                             f"by 'handreach train' and is never filled with defaults: restore the file")
    return config


def _missing_settings(data: dict) -> list[str]:
    """The section.key names of the full config that ``data`` (a parsed TOML) lacks."""
    added = added_settings()
    return [f"{section}.{key}" for section, keys in Config().to_dict().items() for key in keys
            if (section, key) not in added and (not isinstance(data.get(section), dict) or key not in data[section])]


def save_config(run_dir, config: Config):
    atomic_write_text(Path(run_dir) / CONFIG_FILE, config.to_toml())


def is_baseline(run_dir) -> bool:
    """True if ``run_dir`` holds a Stable-Baselines3 baseline (``handreach baseline``
    writes baseline.json last, so its presence marks a complete one): the one test that
    tells a baseline's folder from a run of the paper's learner."""
    return (Path(run_dir) / BASELINE_FILE).is_file()


def refuse_baseline(run_dir, loader: str):
    """A one-line HandreachError if ``run_dir`` holds a baseline, which ``loader`` (a loader
    of the paper's learner) cannot load; it names the loader that can."""
    if is_baseline(run_dir):
        raise HandreachError(f"{run_dir}: holds a Stable-Baselines3 baseline ({BASELINE_FILE}), not a run of "
                             f"'handreach train', so {loader} cannot load it; load any folder with "
                             f"handreach.reachers.load_any({str(run_dir)!r}) (reach, evaluate), "
                             f"or evaluate it with handreach.evaluate")
