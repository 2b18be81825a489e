"""The training driver behind ``handreach train``: runs the compiled trial loop in
chunks, logs a row of ``learning.csv`` per block of trials, checkpoints
periodically and on Ctrl-C, and resumes bit for bit.

Chunks end at every log and checkpoint boundary, and everything the core
carries between trials (weights, learner state, random state, the statistics
of the block in progress) is in the checkpoint, so where a run is split does
not change a single number.
"""
from __future__ import annotations

import json
import platform
import signal
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .config import Config
from .core import learner as learner_core
from .core import network as network_core
from .core import rng as rng_core
from .core import sensor as sensor_core
from .errors import HandreachError
from .files import atomic_write_text
from .runs import (CHECKPOINT_FILE, CONFIG_FILE, LEARNING_FILE, TRAIN_FILE, Checkpoint,
                   load_checkpoint, load_config, save_checkpoint, save_config)

LEARNING_COLUMNS = ("trial_end", "trials", "success", "penalty", "timeout", "mean_steps",
                    "mean_steps_success", "n_max", "amplitude", "start_radius")


def fresh_checkpoint(config: Config) -> Checkpoint:
    """Initial weights and learner state, all drawn from the run's seed."""
    rng = rng_core.seed_state(config.training.seed)
    w_in, w_out = network_core.init_weights(sensor_core.N_INPUTS, config.learner.hidden,
                                            config.learner.init_range, rng)
    ls = learner_core.initial_learner_state(config.learner.n_max_start, config.curriculum.radius_start)
    return Checkpoint(w_in=w_in, w_out=w_out, learner_state=ls, rng_state=rng,
                      block_stats=np.zeros(learner_core.N_STATS))


def learning_row(trial_end: int, stats: np.ndarray, ls: np.ndarray) -> dict:
    n = stats[learner_core.S_TRIALS]
    reached = stats[learner_core.S_REACHED]
    steps = stats[learner_core.S_STEPS]
    return dict(
        trial_end=trial_end, trials=int(n),
        success=stats[learner_core.S_REACHED] / n, penalty=stats[learner_core.S_PENALTY] / n,
        timeout=stats[learner_core.S_TIMEOUT] / n, mean_steps=steps / n,
        mean_steps_success=stats[learner_core.S_REACH_STEPS] / reached if reached else float("nan"),
        n_max=float(ls[learner_core.N_MAX]),
        amplitude=stats[learner_core.S_AMPLITUDE] / steps if steps else float("nan"),
        start_radius=float(ls[learner_core.RADIUS]))


def _format_row(row: dict) -> str:
    return ",".join(repr(float(row[c])) if c not in ("trial_end", "trials") else str(row[c])
                    for c in LEARNING_COLUMNS)


def _read_learning_rows(path: Path, keep_through: int, block: int) -> list[str]:
    """Lines of learning.csv for complete blocks up to ``keep_through`` trials (a resume drops the rest)."""
    if not path.is_file():
        return []
    lines = path.read_text(encoding="utf-8").splitlines()[1:]
    kept = []
    for line in lines:
        end = int(line.split(",", 1)[0])
        if end <= keep_through and end % block == 0:
            kept.append(line)
    return kept


class _Interrupt:
    """Turns Ctrl-C into a flag checked between chunks, so a checkpoint is always whole."""

    def __init__(self):
        self.requested = False

    def __enter__(self):
        self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.requested = True

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._previous)
        return False


class _Progress:
    """A one-line progress bar on a terminal; a line per tenth of the run otherwise."""

    def __init__(self, total: int, enabled: bool):
        self.total = total
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.next_tenth = 0.1
        self.t0 = time.perf_counter()

    def update(self, done: int, start_done: int, recent_success: float):
        if not self.enabled:
            return
        elapsed = max(1e-9, time.perf_counter() - self.t0)
        rate = (done - start_done) / elapsed
        frac = done / self.total
        bar = "#" * int(30 * frac)
        line = (f"[{bar:<30}] {done:>9,}/{self.total:,} trials  {rate:,.0f} trials/s  "
                f"recent success {100 * recent_success:5.1f}%")
        if self.tty:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        elif frac >= self.next_tenth or done == self.total:
            print(line, file=sys.stderr, flush=True)
            while self.next_tenth <= frac:
                self.next_tenth += 0.1

    def close(self):
        if self.enabled and self.tty:
            print(file=sys.stderr)


def prepare_run(out, config: Config | None, resume: bool, trials: int | None) -> tuple[Config, Checkpoint]:
    """Check the run folder and return the config and starting checkpoint.

    A new run needs an empty or missing folder; a folder that holds a run needs
    ``resume``, and a config given with ``resume`` must match the saved one
    except for the trial budget.
    """
    out = Path(out)
    holds_run = (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists()
    if resume:
        if not out.is_dir():
            raise HandreachError(f"--resume: {out} does not exist; start a new run without --resume")
        if not holds_run:
            raise HandreachError(f"--resume: {out} holds no run (no {CONFIG_FILE} or {CHECKPOINT_FILE})")
        saved = load_config(out)
        if config is not None:
            difference = _config_difference(saved, config)
            if difference:
                raise HandreachError(f"--resume: the given config differs from the run's at {difference}")
            saved = config  # the same run; its trial budget may be new
        ckpt = load_checkpoint(out, saved)
        config = saved
    else:
        config = config or Config()
        if holds_run:
            try:
                saved = load_config(out)
            except HandreachError:
                raise HandreachError(f"{out} already holds a run (unreadable config); choose another --out") from None
            difference = _config_difference(saved, config)
            if difference:
                raise HandreachError(f"{out} already holds a different run (config differs at {difference}); "
                                     f"choose another --out")
            raise HandreachError(f"{out} already holds this run; pass --resume to continue it")
        if out.exists() and any(out.iterdir()):
            raise HandreachError(f"{out} is not empty and holds no run; choose an empty or new folder")
        ckpt = fresh_checkpoint(config)
    if trials is not None:
        config = config.replace("training", trials=trials)
    if config.training.trials < ckpt.trials:
        raise HandreachError(f"--trials {config.training.trials} is below the {ckpt.trials} trials this run has done")
    return config, ckpt


def _config_difference(a: Config, b: Config) -> str | None:
    """The first key at which two configs differ, ignoring the trial budget."""
    da, db = a.to_dict(), b.to_dict()
    for section in da:
        for key in da[section]:
            if section == "training" and key == "trials":
                continue
            if da[section][key] != db[section][key]:
                return f"{section}.{key} ({da[section][key]!r} vs {db[section][key]!r})"
    return None


def train(out, config: Config | None = None, resume: bool = False, trials: int | None = None,
          progress: bool = True) -> dict:
    """Train (or resume) the run in folder ``out``; returns the train.json summary."""
    config, ckpt = prepare_run(out, config, resume, trials)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_config(out, config)

    hp = config.task_params()
    p = config.arm_params()
    target = config.training.trials
    block = config.training.log_block
    every = config.training.checkpoint_every
    learning_path = out / LEARNING_FILE
    rows = _read_learning_rows(learning_path, ckpt.trials, block)
    previous = _read_train_json(out) if resume else {}

    done = start_done = ckpt.trials
    steps_before = ckpt.steps
    core_seconds = 0.0
    t_start = time.perf_counter()
    bar = _Progress(target, progress)
    recent = float("nan")
    interrupted = False

    def write_learning():
        atomic_write_text(learning_path, ",".join(LEARNING_COLUMNS) + "\n" + "".join(r + "\n" for r in rows))

    t0 = time.perf_counter()
    learner_core.run_trials(0, ckpt.w_in, ckpt.w_out, ckpt.learner_state, ckpt.rng_state, hp, p,
                            ckpt.block_stats)  # compiles (or loads the cache) without changing anything
    compile_seconds = time.perf_counter() - t0

    with _Interrupt() as interrupt:
        while done < target:
            next_stop = min(target, (done // block + 1) * block, (done // every + 1) * every)
            t0 = time.perf_counter()
            learner_core.run_trials(next_stop - done, ckpt.w_in, ckpt.w_out, ckpt.learner_state,
                                    ckpt.rng_state, hp, p, ckpt.block_stats)
            core_seconds += time.perf_counter() - t0
            done = ckpt.trials
            if done % block == 0:
                row = learning_row(done, ckpt.block_stats, ckpt.learner_state)
                rows.append(_format_row(row))
                recent = row["success"]
                ckpt.block_stats[:] = 0.0
                write_learning()
            if done % every == 0 or interrupt.requested:
                save_checkpoint(out, ckpt)
            bar.update(done, start_done, recent)
            if interrupt.requested:
                interrupted = True
                break
    bar.close()

    if not interrupted and ckpt.block_stats[learner_core.S_TRIALS] > 0:
        # The last, partial block: reported now, dropped and recomputed if the run is resumed.
        rows.append(_format_row(learning_row(done, ckpt.block_stats, ckpt.learner_state)))
    write_learning()
    save_checkpoint(out, ckpt)

    steps = ckpt.steps - steps_before
    summary = dict(
        handreach_version=__version__,
        trials=done, target_trials=target, finished=done >= target,
        steps=ckpt.steps,
        wall_seconds=previous.get("wall_seconds", 0.0) + (time.perf_counter() - t_start),
        core_seconds=previous.get("core_seconds", 0.0) + core_seconds,
        compile_seconds=compile_seconds,
        session_steps=steps,
        us_per_step=(core_seconds / steps * 1e6) if steps else None,
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(),
        python=platform.python_version(),
    )
    atomic_write_text(out / TRAIN_FILE, json.dumps(summary, indent=2) + "\n")
    if interrupted:
        raise KeyboardInterrupt
    return summary


def _read_train_json(out: Path) -> dict:
    try:
        return json.loads((out / TRAIN_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
