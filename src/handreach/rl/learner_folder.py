"""The run folder of a learner other than the paper's (``training.learner`` = 'ppo', 'sac' or
'gradient'), from its first write to its last: one contract for every learner.

RUN/ while training
  .lock                 the one writer's lock (``runtime.files.FolderLock``)
  config.toml           the whole config, written first (the folder resumes from here on)
  training-state.npz    the learner's whole state between two steps, plain arrays (no pickle),
                        replaced atomically every ``checkpoint_seconds`` and on Ctrl-C / SIGTERM
                        (PPO and SAC: at a rollout's start, ``rl.baselines.sb3_state``, SAC's
                        replay buffer included)
RUN/ once finished, besides: the baseline folder of ``rl.baseline_folder`` (policy.npz,
  learning.csv, evaluation.json + .reaches.csv, and baseline.json last, which marks it whole)

- a kill at any moment leaves a folder that ``--resume`` continues (nothing but config.toml:
  from step 0, which is the same run); a finished folder resumed says so and changes nothing;
- a folder with only a lock and the temporaries of a killed write holds nothing: it is
  taken as empty;
- Ctrl-C or SIGTERM: a checkpoint, then one line that says how to continue.
"""
from __future__ import annotations

import json
import signal
from contextlib import contextmanager
from pathlib import Path

from ..config import Config
from ..errors import HandreachError
from ..learning.runs import BASELINE_FILE, CONFIG_FILE, LOCK_FILE, load_config, save_config
from ..learning.training import TrainingInterrupted, config_difference
from ..runtime import interrupts
from .baseline_folder import EVALUATION_FILE
from ..runtime.files import FolderLock, TMP_SUFFIX, remove_stale_temporaries, write_error

STATE_FILE = "training-state.npz"

# Each learner's budget, in its own unit: (section, key, unit of one count).
BUDGETS = {"paper": ("training", "trials", "trial"), "ppo": ("ppo", "steps", "environment step"),
           "sac": ("sac", "steps", "environment step"), "gradient": ("gradient", "steps", "gradient step")}


def budget(config: Config) -> int:
    section, key, _ = BUDGETS[config.training.learner]
    return getattr(getattr(config, section), key)


def budget_unit(config: Config) -> str:
    return BUDGETS[config.training.learner][2]


class LearnerInterrupted(TrainingInterrupted):
    """Ctrl-C or SIGTERM stopped a learner after its whole state was saved."""

    def __init__(self, signum: int, done: int, out, unit: str):
        super().__init__(signum, done, out)
        self.unit = unit
        Exception.__init__(self, f"interrupted by {signal.Signals(signum).name} at {unit} {done:,}")

    def __reduce__(self):
        return (LearnerInterrupted, (self.signum, self.trials, str(self.out), self.unit))


def interrupted_line(stop: LearnerInterrupted) -> str:
    return (f"handreach train: interrupted by {signal.Signals(stop.signum).name} at {stop.unit} {stop.trials:,}; "
            f"its state is saved, continue with 'handreach train --out {stop.out} --resume'")


def not_started_line(out):
    """What a signal before anything is on disk says (the folder is then removed or untouched)."""
    return lambda name: f"handreach train: interrupted by {name} before the run started; nothing was saved in {out}"


def saved_line(out, what: str):
    """What a signal says once config.toml is on disk: the folder resumes."""
    return lambda name: (f"handreach train: interrupted by {name} {what}; the folder resumes: "
                         f"'handreach train --out {out} --resume'")


def folder_line(out):
    """What a signal says where the folder may stand anywhere from empty to whole (in the lock's
    block, between the learner's own): read from it at that moment, when none of its writes is
    half-done (each makes a signal wait). A fixed 'nothing was saved' would be false once
    config.toml landed, e.g. right after ``start``'s write."""
    def line(name):
        if (out / BASELINE_FILE).is_file():
            return f"handreach train: interrupted by {name} after the run finished; it is saved whole in {out}"
        if (out / CONFIG_FILE).is_file():
            return (f"handreach train: interrupted by {name}; the folder resumes: "
                    f"'handreach train --out {out} --resume'")
        return not_started_line(out)(name)
    return line


def leftovers(out: Path) -> list[str]:
    """What ``out`` holds besides its lock and the temporaries of an interrupted write."""
    if not out.is_dir():
        return []
    return sorted(p.name for p in out.iterdir() if p.name != LOCK_FILE and not p.name.endswith(TMP_SUFFIX))


def prepare(out: Path, config: Config | None, resume: bool) -> tuple[Config, bool]:
    """Check ``out`` (its lock held) for a run; returns (config, finished).

    A new run needs a folder that holds nothing (``leftovers``); ``resume`` needs its
    config.toml, and a config given with it must be the saved one."""
    holds_run = (out / CONFIG_FILE).is_file()
    if resume:
        if not holds_run:
            raise HandreachError(f"{out} holds no run to resume (no {CONFIG_FILE}); start it without --resume")
        saved = load_config(out)
        if config is not None:
            difference = config_difference(saved, config)
            if difference:
                raise HandreachError(f"{out} holds a run whose config differs at {difference}; a run keeps its "
                                     f"settings: choose another folder")
        return saved, (out / BASELINE_FILE).is_file()
    if holds_run:
        raise HandreachError(f"{out} already holds a run; continue it with 'handreach train --out {out} --resume' "
                             f"or choose another folder")
    others = leftovers(out)
    if others:
        raise HandreachError(f"{out} is not empty and holds no run (it has {others[0]}); choose an empty or new "
                             f"folder")
    return config or Config(), False


def finished_record(out: Path) -> tuple[dict, dict | None]:
    """(baseline.json, evaluation.json or None) of a finished folder, which a resume returns as it is."""
    record = json.loads((out / BASELINE_FILE).read_text(encoding="utf-8"))
    try:
        summary = json.loads((out / EVALUATION_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = None
    return record, summary


@contextmanager
def locked(out: Path):
    """Hold ``out``'s lock (making the folder); on the way out, release it, and remove the
    folder if this made it and nothing was saved in it."""
    created = not out.exists()
    if out.exists() and not out.is_dir():
        raise HandreachError(f"{out} is a file, not a run folder; choose a folder")
    lock = None

    def release():
        nonlocal lock
        if lock is None:
            return
        lock.release()
        lock = None
        if created and not (out / CONFIG_FILE).exists():
            remove_stale_temporaries(out)
            try:
                out.rmdir()
            except OSError:
                pass

    with interrupts.exit_at_once(folder_line(out), cleanup=release):
        with interrupts.deferred():
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise write_error(out, exc, "create the run folder") from None
            lock = FolderLock(out, "handreach train").acquire()
        try:
            remove_stale_temporaries(out)
            yield release
        finally:
            release()


def start(out: Path, config: Config):
    """Write config.toml whole (a signal waits for it): from here on the folder resumes."""
    with interrupts.deferred():
        save_config(out, config)
