"""The training driver behind ``handreach train``: runs the compiled trial loop in
chunks, logs a row of ``learning.csv`` per block of trials, checkpoints, and
resumes bit for bit, whatever stopped the run before.

Chunks end at every log, checkpoint and progress boundary, and everything the
core carries between trials (weights, learner state, random state, the
statistics of the block in progress) is in the checkpoint, so where a run is
split does not change a single number.

What a run folder guarantees (``handreach.learning.runs`` lists its files):
- one writer: ``train`` holds the folder's lock (``files.FolderLock``) from
  before its first write to its end; a second writer is refused, naming it;
- always resumable: the trial-0 checkpoint is written right after the config
  and before the numba compile, so a run killed at any moment resumes (a folder
  with a config and nothing else restarts from trial 0, which is the same);
- learning.csv never runs ahead of the checkpoint: rows are appended just
  before each checkpoint and cut back if that checkpoint cannot be written;
- ``finished`` in train.json means the whole budget ran and its rows are
  written; Ctrl-C and SIGTERM save a checkpoint and exit 130 / 143.
"""
from __future__ import annotations

import json
import math
import os
import platform
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from .._version import __version__
from ..runtime import interrupts
from ..config import JSON_LIMIT, Config, read_limited
from ..core import learner as learner_core
from ..core import network as network_core
from ..core import rng as rng_core
from ..errors import HandreachError
from ..runtime.progress import Progress, Waiting
from ..runtime.files import (FolderLock, atomic_write_text, check_writable, checked_path, remove_stale_temporaries,
                             write_error)
from .runs import (CHECKPOINT_FILE, CONFIG_FILE, LEARNING_COLUMNS, LEARNING_FILE, LOCK_FILE, TRAIN_FILE, Checkpoint,
                   load_checkpoint, load_config, save_checkpoint, save_config)

CHUNK_TRIALS = 1000         # longest call into the core: Ctrl-C is answered within one chunk
CHECKPOINT_SECONDS = 15.0   # also checkpoint this often, so a kill loses at most this much work
COMPILE_NOTICE_AFTER_S = 1.0


class TrainingInterrupted(Exception):
    """Ctrl-C or SIGTERM stopped training after a whole checkpoint was saved."""

    def __init__(self, signum: int, trials: int, out):
        self.signum, self.trials, self.out = signum, trials, Path(out)
        super().__init__(f"interrupted by {signal.Signals(signum).name} at trial {trials:,}")

    def __reduce__(self):   # crosses process boundaries (a pool worker's exception)
        return (TrainingInterrupted, (self.signum, self.trials, str(self.out)))

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def fresh_checkpoint(config: Config) -> Checkpoint:
    """Initial weights and learner state, all drawn from the run's seed."""
    rng = rng_core.seed_state(config.training.seed)
    w_in, w_out = network_core.init_weights(config.n_inputs, config.learner.hidden,
                                            config.learner.init_range, rng)
    ls = learner_core.initial_learner_state(config.learner.n_max_start, config.curriculum.radius_start)
    return Checkpoint(w_in=w_in, w_out=w_out, learner_state=ls, rng_state=rng,
                      block_stats=np.zeros(learner_core.N_STATS))


def learning_row(trial_end: int, block: dict, learner: dict) -> dict:
    """One row of learning.csv from the block statistics and the learner state, by name
    (``Checkpoint.block``, ``Checkpoint.learner``)."""
    n, reached, steps = block["trials"], block["reached"], block["steps"]
    return dict(
        trial_end=trial_end, trials=int(n),
        success=reached / n, penalty=block["penalty"] / n, timeout=block["timeout"] / n, mean_steps=steps / n,
        mean_steps_success=block["reach_steps"] / reached if reached else float("nan"),
        n_max=float(learner["n_max"]),
        amplitude=block["amplitude"] / steps if steps else float("nan"),
        start_radius=float(learner["radius"]))


def _format_row(row: dict) -> str:
    return ",".join(repr(float(row[c])) if c not in ("trial_end", "trials") else str(row[c])
                    for c in LEARNING_COLUMNS)


HEADER = ",".join(LEARNING_COLUMNS)


class LearningLog:
    """learning.csv of one run: complete blocks up to the checkpoint, appended as training goes.

    On opening, rows past the checkpoint (left by a kill between an append and its
    checkpoint) and the partial last row of a finished run are dropped.
    """

    def __init__(self, path: Path, keep_through: int, block: int):
        self.path = path
        self.pending: list[str] = []
        kept = self._read(keep_through, block)
        text = HEADER + "\n" + "".join(r + "\n" for r in kept)
        if not path.is_file() or path.read_bytes() != text.encode("utf-8"):
            atomic_write_text(path, text)

    def _read(self, keep_through, block) -> list[str]:
        if not self.path.is_file():
            return []
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
        except UnicodeDecodeError:
            raise HandreachError(f"{self.path}: not UTF-8 text (damaged?); restore it or delete it "
                                 f"to drop the run's learning curve before trial {keep_through:,}") from None
        except OSError as exc:
            raise write_error(self.path, exc, "read") from None
        if lines and lines[0] != HEADER:
            raise HandreachError(f"{self.path}: line 1 is not the header {HEADER}")
        kept = []
        for number, line in enumerate(lines[1:], start=2):
            try:
                end = int(line.split(",", 1)[0])
            except ValueError:
                raise HandreachError(f"{self.path}: line {number}: trial_end is not a whole number") from None
            if end <= keep_through and end % block == 0:
                kept.append(line)
        return kept

    def add(self, row: dict):
        self.pending.append(_format_row(row))

    def commit_with(self, save):
        """Append the pending rows, then ``save()`` the checkpoint; if either fails,
        cut the file back so that it never holds rows the checkpoint has not reached."""
        try:
            size = self.path.stat().st_size
            with open(self.path, "ab") as f:
                f.write("".join(r + "\n" for r in self.pending).encode("utf-8"))
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            self._cut(size if "size" in locals() else None)
            raise write_error(self.path, exc) from None
        try:
            save()
        except BaseException:
            self._cut(size)
            raise
        self.pending.clear()

    def _cut(self, size):
        if size is None:
            return
        try:
            os.truncate(self.path, size)   # needs no free space
        except OSError:
            pass


def tenth_boundary(done: int, total: int) -> int:
    """The first trial after ``done`` at which a new tenth of ``total`` is complete."""
    tenth = (10 * done) // total + 1
    return -(-tenth * total // 10)


def prepare_run(out, config: Config | None, resume: bool, trials: int | None,
                names: dict | None = None) -> tuple[Config, Checkpoint, bool]:
    """Check the run folder (its lock already held, its stale temporaries removed) and
    return (config, starting checkpoint, whether that checkpoint is new and not yet on disk).

    A new run needs an empty or missing folder; a folder that holds a run needs
    ``resume``, and a config given with ``resume`` must match the saved one
    except for the trial budget. ``names``: as for ``check_request``.
    """
    out = Path(out)
    resume_name = (names or API_NAMES)["resume"]
    holds_run = (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists()
    if resume:
        if not holds_run:
            # Also a run killed while its config was first written: only a lock and
            # temporaries were left, and nothing of it can be resumed.
            raise HandreachError(f"{out} holds no run (no {CONFIG_FILE} or {CHECKPOINT_FILE}) to resume; "
                                 f"start a new run there without {resume_name}")
        saved = load_config(out)
        if config is not None:
            difference = config_difference(saved, config)
            if difference:
                raise HandreachError(f"{out} holds a run whose config differs at {difference}; a run keeps its "
                                     f"settings (only its trial budget may grow): choose another folder")
            saved = config  # the same run; its trial budget may be new
        config = saved
        if (out / CHECKPOINT_FILE).exists():
            ckpt, new = load_checkpoint(out, config), False
        else:
            _check_never_checkpointed(out)
            ckpt, new = fresh_checkpoint(config), True
    else:
        config = config or Config()
        if holds_run:
            try:
                saved = load_config(out)
            except HandreachError:
                raise HandreachError(f"{out} already holds a run (unreadable config); choose another folder") from None
            difference = config_difference(saved, config)
            if difference:
                raise HandreachError(f"{out} already holds a different run (config differs at {difference}); "
                                     f"choose another folder")
            raise HandreachError(f"{out} already holds this run; resume it ({resume_name}) to continue")
        others = [p.name for p in out.iterdir() if p.name != LOCK_FILE] if out.is_dir() else []
        if others:
            raise HandreachError(f"{out} is not empty and holds no run (it has {sorted(others)[0]}); "
                                 f"choose an empty or new folder")
        ckpt, new = fresh_checkpoint(config), True
    if trials is not None:
        config = config.replace("training", trials=trials)
    if config.training.trials < ckpt.trials:
        raise HandreachError(f"trials {config.training.trials:,} is below the {ckpt.trials:,} trials this run has done")
    return config, ckpt, new


def _check_never_checkpointed(out: Path):
    """A config without a checkpoint is a run stopped before its first write; refuse
    if anything says it had trained (its checkpoint was lost, not never written)."""
    done = _read_train_json(out).get("trials", 0)
    if done:
        evidence = f"train.json says the run did {done:,} trials"
    elif (out / LEARNING_FILE).is_file() and len((out / LEARNING_FILE).read_bytes()[:4096].splitlines()) > 1:
        evidence = "learning.csv holds rows"
    else:
        return
    raise HandreachError(f"{out / CHECKPOINT_FILE}: no checkpoint here, although {evidence}; "
                         f"restore the checkpoint or train into another folder")


def config_difference(a: Config, b: Config) -> str | None:
    """The first key at which two configs differ, ignoring the trial budget."""
    da, db = a.to_dict(), b.to_dict()
    for section in da:
        for key in da[section]:
            if section == "training" and key == "trials":
                continue
            if da[section][key] != db[section][key]:
                return f"{section}.{key} ({da[section][key]!r} vs {db[section][key]!r})"
    return None


def _make_folder(out: Path):
    if out.exists() and not out.is_dir():
        raise HandreachError(f"{out} is a file, not a run folder; choose a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(out, exc, "create the run folder") from None


def check_trials(trials, name: str = "trials"):
    """A trial budget is a whole number of at least 1 (or None: the config's); ``name`` is how
    the caller spelled it (``--trials``, ``trials =``)."""
    if trials is not None and (isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials < 1):
        raise HandreachError(f"{name} {trials!r}: must be a whole number of at least 1")


API_NAMES = {"trials": "trials =", "resume": "resume = True", "out": "out ="}   # the Python API's, for errors
CLI_NAMES = {"trials": "--trials", "resume": "--resume", "out": "--out"}


def check_request(out, resume: bool, trials, names: dict | None = None):
    """What can be refused of a train request before any config is read or compiled: the
    trial budget, a resume of a folder that is not there, a folder that cannot be written.
    ``names``: how the caller spells ``trials``, ``resume`` and ``out`` (the CLI's flags, or
    the API's keywords by default)."""
    names = names or API_NAMES
    check_trials(trials, names["trials"])
    if resume and not Path(out).is_dir():
        raise HandreachError(f"{names['resume']}: {out} does not exist; there is no run to resume "
                             f"(start a new run without it)")
    check_writable(out, names.get("out", "out ="))


def train(out, config: Config | None = None, resume: bool = False, trials: int | None = None,
          progress: bool = True, names: dict | None = None) -> dict:
    """Train (or resume) the run in folder ``out``; returns the train.json summary.

    Raises ``TrainingInterrupted`` after saving a checkpoint when SIGINT or
    SIGTERM arrives, and ``HandreachError`` for anything wrong with the folder,
    the config or the disk, leaving the folder resumable. ``names``: how the
    caller spells ``trials`` and ``resume`` in its errors (``check_request``).
    """
    out = checked_path(out, "run folder")
    check_request(out, resume, trials, names)
    created = not out.exists()
    lock = None

    def release():   # also what an exit at once does first (the CLI, before anything is saved)
        nonlocal lock
        if lock is None:
            return
        holds_run = (out / CONFIG_FILE).exists()
        lock.release()
        lock = None
        if created and not holds_run:
            try:
                out.rmdir()   # refused before writing anything: leave no folder behind
            except OSError:
                pass

    # One block for the whole call, whose line follows what the folder holds (``say``): a
    # line chosen per stage would outlive its stage (e.g. "nothing was saved" once the run is whole).
    said = [(lambda name: not_resumed_line(name, out)) if resume else not_started_line]

    def say(line):   # called inside deferred blocks, right after the writes that make ``line`` true
        said[0] = line

    with interrupts.watching(), interrupts.exit_at_once(lambda name: said[0](name), cleanup=release):
        try:
            with interrupts.deferred():
                _make_folder(out)
                lock = FolderLock(out, "handreach train").acquire()
            remove_stale_temporaries(out)
            return _train_locked(out, config, resume, trials, progress, say, names)
        finally:
            release()


def not_started_line(signal_name: str) -> str:
    """What the command line says when a signal comes before a run has anything on disk."""
    return f"handreach train: interrupted by {signal_name} before the run started; nothing was saved"


def not_resumed_line(signal_name: str, out) -> str:
    """What the command line says when a signal comes before a resumed run has written anything."""
    return (f"handreach train: interrupted by {signal_name} before training resumed; {out} is as it was, "
            f"continue with 'handreach train --out {out} --resume'")


def interrupted_line(signal_name: str, trials: int, out) -> str:
    """What the command line says when a signal stops a run whose checkpoint is saved."""
    return (f"handreach train: interrupted by {signal_name} at trial {trials:,}; checkpoint saved, "
            f"continue with 'handreach train --out {out} --resume'")


def finished_line(signal_name: str, trials: int, out) -> str:
    """What the command line says when a signal comes once the whole run is saved."""
    return (f"handreach train: interrupted by {signal_name} after the run finished; "
            f"all {trials:,} trials are saved in {out}")


def folder_line(signal_name: str, out, resume: bool) -> str:
    """The line for a signal outside ``train`` (the command line before and after it), read
    from the folder: no write is under way when a signal exits at once, and train.json is
    written last, after the checkpoint it reports."""
    summary = _read_train_json(Path(out))
    if summary.get("finished") is True and isinstance(summary.get("trials"), int):
        return finished_line(signal_name, summary["trials"], out)
    if summary or resume:   # its trial count may be older than the checkpoint (a killed run)
        return (f"handreach train: interrupted by {signal_name}; checkpoint saved in {out}, "
                f"continue with 'handreach train --out {out} --resume'")
    return not_started_line(signal_name)


def _train_locked(out: Path, config, resume, trials, progress, say, names) -> dict:
    t_start = time.perf_counter()
    config, ckpt, new = prepare_run(out, config, resume, trials, names)
    previous = _read_train_json(out) if resume else {}
    done = ckpt.trials
    # Signals from here to the loop: during the writes they wait for the writes' end;
    # then, from the command line, the process exits at once with the checkpoint on disk
    # (the compile is never unwound by an exception); from the API, the run stops after it.
    with interrupts.deferred():
        save_config(out, config)
        if new:
            save_checkpoint(out, ckpt, config)
        block = config.training.log_block
        log = LearningLog(out / LEARNING_FILE, ckpt.trials, block)
        say(lambda name, trials=done: interrupted_line(name, trials, out))
    _stop_if_signalled(done, out)
    hp = config.params()
    p = config.arm_params()
    compile_seconds = _warm_up(ckpt, hp, p, progress)
    _stop_if_signalled(done, out)

    target = config.training.trials
    every = config.training.checkpoint_every
    steps_before = ckpt.steps
    core_seconds = 0.0
    bar = Progress("train", target, "trial", enabled=progress, done=done, unit_scale=True)
    recent = float("nan")   # success over the last whole block of trials
    last_checkpoint = time.perf_counter()

    def checkpoint():
        log.commit_with(lambda: save_checkpoint(out, ckpt, config))

    with interrupts.deferred():   # a signal only sets the flag: each checkpoint and train.json is written whole
        bar.start(done)
        try:
            while done < target and interrupts.pending() is None:
                next_stop = min(target, (done // block + 1) * block, (done // every + 1) * every,
                                tenth_boundary(done, target), done + CHUNK_TRIALS)
                t0 = time.perf_counter()
                status = learner_core.run_trials(next_stop - done, ckpt.w_in, ckpt.w_out, ckpt.learner_state,
                                                 ckpt.rng_state, hp, p, ckpt.block_stats)
                core_seconds += time.perf_counter() - t0
                if status == learner_core.RUN_WRONG_INPUTS:
                    raise HandreachError(f"the checkpoint's network has {ckpt.w_in.shape[0] - 1} inputs, the config's "
                                         f"sensor {config.n_inputs}")
                if status != learner_core.RUN_OK:
                    raise HandreachError(f"no valid start could be drawn near target "
                                         f"({ckpt.learner['target_x']:.3f}, {ckpt.learner['target_y']:.3f}); "
                                         f"check the task's start range and the arm's reach")
                done = ckpt.trials
                if done % block == 0:
                    row = learning_row(done, ckpt.block, ckpt.learner)
                    log.add(row)
                    recent = row["success"]
                    ckpt.block_stats[:] = 0.0
                if (done % every == 0 or time.perf_counter() - last_checkpoint >= CHECKPOINT_SECONDS
                        or interrupts.pending() is not None):
                    checkpoint()
                    last_checkpoint = time.perf_counter()
                success = recent if not math.isnan(recent) else _success_so_far(ckpt.block)
                bar.update(done, "" if math.isnan(success) else f"recent success {100 * success:.1f}%")
        finally:
            bar.close()
        if done >= target and ckpt.block["trials"] > 0:
            # The last, partial block: reported now, dropped and recomputed if the run is resumed.
            log.add(learning_row(done, ckpt.block, ckpt.learner))
        checkpoint()
        say(lambda name, trials=done: interrupted_line(name, trials, out))
        summary = _summary(config, ckpt, done, target, previous, t_start, core_seconds,
                           compile_seconds, ckpt.steps - steps_before)
        atomic_write_text(out / TRAIN_FILE, json.dumps(summary, indent=2) + "\n")
        if summary["finished"]:
            say(lambda name, trials=done: finished_line(name, trials, out))
        signum = interrupts.take()   # acted on here: a finished run ends as finished
    if signum is not None and not summary["finished"]:
        raise TrainingInterrupted(signum, done, out)
    return summary


def _success_so_far(block: dict) -> float:
    """Success over the block in progress (NaN before its first trial)."""
    return block["reached"] / block["trials"] if block["trials"] else float("nan")


def _stop_if_signalled(done: int, out: Path):
    """From the API (where nothing exits at once): a signal received so far stops the run
    here, with its checkpoint on disk."""
    if interrupts.pending() is not None:
        raise TrainingInterrupted(interrupts.take(), done, out)


def _warm_up(ckpt: Checkpoint, hp, p, progress: bool) -> float:
    """Compile the trial loop (or load numba's cache) without changing anything;
    say so when it takes a while, as it does once per machine."""
    t0 = time.perf_counter()
    # what it does and for how long, not a guess of its length: 20 s idle, minutes under load
    with Waiting("compiling the learning loop", "once per machine; numba caches it", enabled=progress,
                 after_s=COMPILE_NOTICE_AFTER_S):
        learner_core.run_trials(0, ckpt.w_in, ckpt.w_out, ckpt.learner_state, ckpt.rng_state, hp, p,
                                ckpt.block_stats)
    return time.perf_counter() - t0


def compile_learning_loop(config: Config) -> Checkpoint:
    """The trial loop ``train`` runs for ``config``, compiled (or loaded from numba's cache) on
    fresh weights, changing nothing but the cache; returns that fresh checkpoint."""
    fresh = fresh_checkpoint(config)
    _warm_up(fresh, config.params(), config.arm_params(), progress=False)
    return fresh


def _summary(config, ckpt, done, target, previous, t_start, core_seconds, compile_seconds, steps) -> dict:
    return dict(
        handreach_version=__version__,
        trials=done, target_trials=target, finished=done >= target,
        steps=ckpt.steps,
        wall_seconds=previous.get("wall_seconds", 0.0) + (time.perf_counter() - t_start),
        core_seconds=previous.get("core_seconds", 0.0) + core_seconds,
        compile_seconds=compile_seconds,
        session_steps=steps,
        us_per_step=(core_seconds / steps * 1e6) if steps else None,
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(),
        **provenance(),
    )


def provenance() -> dict:
    """What exact resumption depends on: the versions of Python and the numeric
    stack, and the git commit of the handreach source when it is a checkout."""
    import llvmlite
    import numba
    info = dict(python=platform.python_version(), numpy=np.__version__, numba=numba.__version__,
                llvmlite=llvmlite.__version__)
    source = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(source), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=5)
        if commit.returncode == 0:
            dirty = subprocess.run(["git", "-C", str(source), "status", "--porcelain", "--", "."],
                                   capture_output=True, text=True, timeout=5)
            info["git_commit"] = commit.stdout.strip()
            info["git_dirty"] = bool(dirty.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def _read_train_json(out: Path) -> dict:
    try:
        return json.loads(read_limited(out / TRAIN_FILE, "summary", JSON_LIMIT))
    except (HandreachError, ValueError):
        return {}
