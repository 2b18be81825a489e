"""The run folder written by ``handreach train``, and its checkpoint.

RUN/
  config.toml      the whole resolved config
  checkpoint.npz   weights, learner state, random state, partial block statistics (no pickle)
  learning.csv     one row per block of trials, never ahead of the checkpoint
  train.json       trials, steps, wall seconds, microseconds per learning step, versions
  .lock            held (flock) by the one process that writes the run

Every file but learning.csv is replaced atomically (``handreach.runtime.files``);
learning.csv is appended block by block and cut back to the checkpoint when a
write fails or a run resumes. A folder with config.toml but no checkpoint is a
run at trial 0: its checkpoint is drawn again from the config's seed.
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import Config, added_settings, read_limited
from ..core import learner as learner_core
from ..errors import HandreachError
from ..runtime.files import atomic_savez, atomic_write_text

CONFIG_FILE = "config.toml"
CHECKPOINT_FILE = "checkpoint.npz"
LEARNING_FILE = "learning.csv"
TRAIN_FILE = "train.json"
LOCK_FILE = ".lock"
LEARNING_COLUMNS = ("trial_end", "trials", "success", "penalty", "timeout", "mean_steps",
                    "mean_steps_success", "n_max", "amplitude", "start_radius")   # learning.csv, in order
RUN_FILES = (CONFIG_FILE, CHECKPOINT_FILE, LEARNING_FILE, TRAIN_FILE, LOCK_FILE)  # a run's own files
# Format 2 saves the learner state and the block statistics slot by slot, under their names
# (``learner.n_max``, ``block.trials``, ...); format 1 saved them as two arrays in the core's
# slot order, which it still reads.
CHECKPOINT_FORMAT = 2
CHECKPOINT_FORMATS = (1, 2)
LEARNER_PREFIX, BLOCK_PREFIX = "learner.", "block."
MAX_COUNT = 2.0**53   # the largest whole number a checkpoint's float counters hold exactly
BASELINE_FILE = "baseline.json"   # what marks a folder of 'handreach baseline' (``is_baseline``)


@dataclass
class Checkpoint:
    """Everything a resumed run needs, besides the config."""
    w_in: np.ndarray           # (n_inputs + 1, hidden)
    w_out: np.ndarray          # (hidden + 1, 3)
    learner_state: np.ndarray  # the core's slots, named by core.learner.LEARNER_STATE_NAMES
    rng_state: np.ndarray      # 4 x uint64, xoshiro256**
    block_stats: np.ndarray    # statistics of the block of trials in progress (core.learner.STATS_NAMES)

    @property
    def learner(self) -> dict:
        """The learner state by name (``n_max``, ``gain``, ``radius``, ..., ``trials``, ``steps``)."""
        return dict(zip(learner_core.LEARNER_STATE_NAMES, self.learner_state.tolist()))

    @property
    def block(self) -> dict:
        """The block statistics by name (``trials``, ``reached``, ..., ``amplitude``)."""
        return dict(zip(learner_core.STATS_NAMES, self.block_stats.tolist()))

    @property
    def trials(self) -> int:
        return int(self.learner["trials"])

    @property
    def steps(self) -> int:
        return int(self.learner["steps"])


# The sections every config had from the start: kept in the fingerprint even when empty.
_FIRST_SECTIONS = ("arm", "task", "learner", "curriculum", "sensor", "critic", "effort", "actuator", "noise",
                   "stopping", "training", "evaluation")


def config_fingerprint(config: Config) -> str:
    """A digest of every setting but the trial budget (which a resumed run may raise) and
    the settings added later while at their defaults (``config.added_settings``: the
    digest of a run saved before one existed stays its own): the checkpoint carries it,
    so that a config.toml edited or replaced under it is noticed."""
    added = added_settings()
    settings = {section: {k: v for k, v in keys.items() if not ((section, k) in added and added[section, k] == v)}
                for section, keys in config.to_dict().items()}
    settings["training"] = {k: v for k, v in settings["training"].items() if k != "trials"}
    # A section added later whose settings are all at their defaults ([gradient], [ppo], [sac]
    # of a paper run) is no section of the digest, as before it existed.
    settings = {section: keys for section, keys in settings.items() if keys or section in _FIRST_SECTIONS}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]


def save_checkpoint(run_dir, ckpt: Checkpoint, config: Config):
    named = {LEARNER_PREFIX + k: np.array(v) for k, v in ckpt.learner.items()}
    named.update({BLOCK_PREFIX + k: np.array(v) for k, v in ckpt.block.items()})
    atomic_savez(Path(run_dir) / CHECKPOINT_FILE, format=np.array(CHECKPOINT_FORMAT),
                 config=np.array(config_fingerprint(config)),
                 w_in=ckpt.w_in, w_out=ckpt.w_out, rng_state=ckpt.rng_state, **named)


def _slots(arrays: dict, prefix: str, names: tuple, path) -> np.ndarray:
    """The named scalars ``prefix + name`` of a checkpoint as one array in the core's order."""
    values = []
    for name in names:
        key = prefix + name
        if key not in arrays:
            raise HandreachError(f"{path}: corrupt checkpoint (no '{key}' value)")
        value = arrays[key]
        if value.shape != () or not np.issubdtype(value.dtype, np.floating):
            raise HandreachError(f"{path}: corrupt checkpoint ('{key}' is {value.dtype}{list(value.shape)}, "
                                 f"expected one float)")
        if not np.isfinite(value):
            raise HandreachError(f"{path}: corrupt checkpoint ('{key}' holds NaN or infinity)")
        values.append(float(value))
    return np.array(values)


def load_checkpoint(run_dir, config: Config) -> Checkpoint:
    """Load and check a checkpoint against the config; a clear error if missing or corrupt."""
    path = Path(run_dir) / CHECKPOINT_FILE
    if not path.is_file():
        raise HandreachError(f"{path}: no checkpoint here (is {run_dir} a folder written by 'handreach train'?)")
    hidden = config.learner.hidden
    expected = {
        "w_in": ((config.n_inputs + 1, hidden), np.floating),
        "w_out": ((hidden + 1, 3), np.floating),
        "rng_state": ((4,), np.unsignedinteger),
    }
    positional = {   # format 1: the two records as arrays in the core's slot order
        "learner_state": ((learner_core.N_LEARNER_STATE,), np.floating),
        "block_stats": ((learner_core.N_STATS,), np.floating),
    }
    try:
        with np.load(path, allow_pickle=False) as data:
            if "format" not in data.files:
                raise HandreachError(f"{path}: corrupt checkpoint (no 'format' array)")
            fmt = data["format"]
            if fmt.shape != () or not np.issubdtype(fmt.dtype, np.integer) or int(fmt) not in CHECKPOINT_FORMATS:
                raise HandreachError(f"{path}: checkpoint format {fmt.tolist()!r} is not one this version reads "
                                     f"(allowed: {', '.join(map(str, CHECKPOINT_FORMATS))}); a newer handreach "
                                     f"wrote it, or it is not a checkpoint")
            fmt = int(fmt)
            arrays = {}
            for key, (shape, kind) in (expected | positional if fmt == 1 else expected).items():
                if key not in data.files:
                    raise HandreachError(f"{path}: corrupt checkpoint (no '{key}' array)")
                value = data[key]
                if value.shape != shape or not np.issubdtype(value.dtype, kind):
                    raise HandreachError(f"{path}: corrupt checkpoint ('{key}' is {value.dtype}{list(value.shape)}, "
                                         f"expected shape {list(shape)} for hidden = {hidden})")
                arrays[key] = value.copy()
            if fmt != 1:
                named = {k: data[k] for k in data.files if k.startswith((LEARNER_PREFIX, BLOCK_PREFIX))}
                arrays["learner_state"] = _slots(named, LEARNER_PREFIX, learner_core.LEARNER_STATE_NAMES, path)
                arrays["block_stats"] = _slots(named, BLOCK_PREFIX, learner_core.STATS_NAMES, path)
            fingerprint = str(data["config"]) if "config" in data.files else None   # older checkpoints have none
    except HandreachError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise HandreachError(f"{path}: corrupt checkpoint ({type(exc).__name__}: {exc})") from None
    for key in ("w_in", "w_out", "learner_state", "block_stats"):
        if not np.all(np.isfinite(arrays[key])):
            raise HandreachError(f"{path}: corrupt checkpoint ('{key}' holds NaN or infinity)")
    if fingerprint is not None and fingerprint != config_fingerprint(config):
        raise HandreachError(f"{path}: written for other settings than {Path(run_dir) / CONFIG_FILE} holds "
                             f"(was config.toml edited or replaced?); restore the run's config.toml")
    learner = dict(zip(learner_core.LEARNER_STATE_NAMES, arrays["learner_state"].tolist()))
    block = dict(zip(learner_core.STATS_NAMES, arrays["block_stats"].tolist()))
    # Each counter against its own range first, so that a wrong one is named, not the next one
    # compared with it; a float counts exactly only up to 2**53.
    for name, value in (("trial counter", learner["trials"]), ("step counter", learner["steps"]),
                        ("trials of the block in progress", block["trials"])):
        if not (0.0 <= value <= MAX_COUNT and value == np.floor(value)):
            raise HandreachError(f"{path}: corrupt checkpoint ({name} = {value!r}; allowed: a whole number "
                                 f"0..2**53)")
    if learner["steps"] < learner["trials"]:
        raise HandreachError(f"{path}: corrupt checkpoint (step counter = {learner['steps']!r} is below the trial "
                             f"counter, {learner['trials']!r}; allowed: at least one step per trial)")
    if not learner["n_max"] >= 1.0:
        raise HandreachError(f"{path}: corrupt checkpoint (N_max = {learner['n_max']!r} steps; allowed: >= 1)")
    if not learner["radius"] > config.task.touch_size:
        raise HandreachError(f"{path}: corrupt checkpoint (start radius = {learner['radius']!r} m; allowed: "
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
    if not path.exists():   # anything else there (a device, a pipe) is refused by Config.load in its words
        raise HandreachError(f"{path}: missing (is {run_dir} a folder written by 'handreach train'?)")
    config = Config.load(path)
    missing = _missing_settings(tomllib.loads(read_limited(path, "config").decode("utf-8-sig")))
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


def read_learning(source, columns=None) -> dict:
    """The columns of a learning file as float arrays, one value per row: the one reader of
    ``learning.csv``, a run's (``LEARNING_COLUMNS``) or a baseline's alike.

    ``source``: a folder (its learning.csv is read) or the path of the file itself.
    ``columns``: the columns wanted (a missing one is named in the error), or None for all.
    An unreadable file, a missing column or a cell that is not a number is a one-line
    HandreachError naming the file; a file with a header and no rows gives empty arrays.
    """
    path = Path(source)
    path = path / LEARNING_FILE if path.is_dir() else path
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise HandreachError(f"{path}: cannot read the learning log ({getattr(exc, 'strerror', None) or exc})") \
            from None
    reader = csv.DictReader(text.splitlines())
    header = reader.fieldnames or []
    wanted = tuple(header) if columns is None else tuple(columns)
    missing = [c for c in wanted if c not in header]
    if missing:
        raise HandreachError(f"{path}: not a learning log with column(s) {', '.join(wanted)} "
                             f"(missing: {', '.join(missing)})")
    records = list(reader)
    try:
        return {c: np.array([float(r[c]) for r in records]) for c in wanted}
    except (TypeError, ValueError) as exc:
        raise HandreachError(f"{path}: not a number in the learning log ({exc})") from None


def last_logged_trial(run_dir) -> int:
    """The trial_end of the last row of a run's learning.csv (0 where there is none), read
    from the file's end only: how far a run in progress is, for a plan's progress line."""
    try:
        with open(Path(run_dir) / LEARNING_FILE, "rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - 4096))
            last = f.read().rstrip(b"\n").rsplit(b"\n", 1)[-1]
        return int(last.split(b",", 1)[0])
    except (OSError, ValueError):
        return 0
