"""Every learner behind one call: ``train(out, config)`` trains whichever learner the config
names (``training.learner``), into a run folder every command reads.

| learner    | settings     | budget, unit                      | folder                                   |
|------------|--------------|-----------------------------------|------------------------------------------|
| 'paper'    | [learner] .. | training.trials, trials           | ``learning.runs`` (checkpoint.npz)       |
| 'gradient' | [gradient]   | gradient.steps, gradient steps    | ``rl.learner_folder`` + baseline folder  |
| 'ppo'      | [ppo]        | ppo.steps, environment steps      | ``rl.learner_folder`` + baseline folder  |
| 'sac'      | [sac]        | sac.steps, environment steps      | ``rl.learner_folder`` + baseline folder  |

'ppo' with ppo.policy = 'lstm' is sb3-contrib's RecurrentPPO (``rl.baselines.make_model``); the
same section, budget and folder. A time input is the task's, task.clock_seen, for every learner
that sees the sensor's inputs (its environments' observations then carry it).

Each is resumed with ``resume=True`` from where Ctrl-C, SIGTERM or a kill left it; each ends
with an evaluation on ``evaluation.n`` random pairs (``n_eval``; 0: none) whose success and
human-like share (the movement rule, ``analysis.metrics``) ``summary_line`` states. The
command line's ``handreach train`` and the API's ``handreach.train`` both call this.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .config import LEARNERS, Config
from .errors import HandreachError
from .learning.runs import BASELINE_FILE, CONFIG_FILE, load_config
from .rl.learner_folder import BUDGETS, STATE_FILE

__all__ = ["LEARNERS", "Trained", "learner_of", "summary_line", "train"]


@dataclass
class Trained:
    """What ``train`` did: the learner, its budget done and in what unit, the wall time of the
    training, and the evaluation's summary (None without one)."""
    learner: str
    done: int
    unit: str
    seconds: float | None
    evaluation: dict | None
    out: Path
    already: bool = False   # the folder held the whole run already
    detail: str = ""        # what else the learner measures of its training (the paper's: us per step)


def learner_of(out, config: Config | None, resume: bool) -> tuple[str, Config | None]:
    """The learner to run: the config's, or with ``resume`` and no config the saved run's."""
    if config is None and resume and (Path(out) / CONFIG_FILE).is_file():
        return load_config(out).training.learner, None
    return (config or Config()).training.learner, config


def train(out, config: Config | None = None, *, resume: bool = False, budget_: int | None = None,
          n_eval: int | None = None, progress: bool = True, names: dict | None = None) -> Trained:
    """Train (or resume) the learner ``config`` names into ``out``, then evaluate it on
    ``n_eval`` random pairs (default evaluation.n; 0: none). ``budget_``: the learner's budget
    in its own unit, over the config's (the paper's trials may grow on resume)."""
    learner, config = learner_of(out, config, resume)
    if n_eval is not None and (isinstance(n_eval, bool) or not isinstance(n_eval, int) or not 0 <= n_eval <= 10**6):
        raise HandreachError(f"--n-eval {n_eval!r}: allowed: a whole number from 0 (no evaluation) to 1,000,000")
    if learner == "paper":
        return _train_paper(out, config, resume, budget_, n_eval, progress, names)
    # A finished folder resumed is returned as it is (its budget unchanged, or it would differ).
    finished = resume and (Path(out) / BASELINE_FILE).is_file()
    if budget_ is not None:
        section, key, _ = BUDGETS[learner]
        config = (config or load_config(out)).replace(section, key, value=budget_)
    if learner == "gradient":
        if progress:   # torch takes seconds to import: say so from the first second
            import sys
            print("train: gradient learner; importing torch", file=sys.stderr, flush=True)
        try:
            from .gradient import controller
        except ImportError as exc:
            raise HandreachError(f"training.learner = 'gradient' needs torch ({exc.name} is missing): "
                                 f"pip install 'handreach[sb3]'") from None
        record, summary = controller.train_folder(out, config, resume=resume, n_eval=n_eval, progress=progress)
        return Trained(learner, record.get("gradient_steps", record.get("requested_steps")), "gradient step",
                       record.get("train_seconds"), summary, Path(out), already=finished,
                       detail="stopped by the plateau rule" if record.get("reason") == "plateau" else "")
    from .rl import baselines
    record, summary = baselines.train_folder(out, config, resume=resume, n_eval=n_eval, progress=progress)
    return Trained(learner, record["steps"], "environment step", record.get("train_seconds"), summary, Path(out),
                   already=finished)


def _train_paper(out, config, resume, trials, n_eval, progress, names) -> Trained:
    from .learning.training import train as train_run
    from .reachers import evaluate_run
    from .runtime import interrupts
    summary = train_run(out, config, resume=resume, trials=trials, progress=progress, names=names)
    evaluation = None
    n = load_config(out).evaluation.n if n_eval is None else n_eval
    if n:
        line = (lambda name: f"handreach train: interrupted by {name} while evaluating; the run is saved whole, "
                             f"evaluate it with 'handreach evaluate {out}'")
        with interrupts.exit_at_once(line):
            evaluation, _, _, _ = evaluate_run(out, n=n, progress=progress)
    us = summary["us_per_step"]
    return Trained("paper", summary["trials"], "trial", summary["wall_seconds"] if us else None, evaluation,
                   Path(out), already=not us,
                   detail=f"{summary['steps']:,} learning steps, {us:.2f} us per learning step" if us else "")


def folder_line(signal_name: str, out, resume: bool) -> str:
    """What a signal outside a learner's own blocks says (the command line before and after
    it), read from the folder, which is then untouched or whole."""
    from .learning.training import folder_line as paper_line
    out = Path(out)
    if (out / BASELINE_FILE).is_file():
        return (f"handreach train: interrupted by {signal_name} after the run finished; it is saved whole "
                f"in {out}")
    if (out / STATE_FILE).is_file():
        return (f"handreach train: interrupted by {signal_name}; its state is saved in {out}, continue with "
                f"'handreach train --out {out} --resume'")
    return paper_line(signal_name, out, resume)


def summary_line(t: Trained) -> str:
    """The last line of ``handreach train``: what was trained, and how well it reaches."""
    head = (f"run {t.out} already has {t.done:,} {t.unit}s ({t.learner} learner)" if t.already else
            f"trained the {t.learner} learner: {t.done:,} {t.unit}s" + (f" ({t.detail})" if t.detail else "")
            + ("" if t.seconds is None else f" in {t.seconds:.1f} s"))
    e = t.evaluation
    if e is None:
        return f"{head}; not evaluated -> {t.out}"
    like = e.get("human_like_fraction")
    share = "n/a (no reach succeeded)" if like is None else f"{100 * like:.1f}%"
    return (f"{head}; success {100 * e['success_rate']:.1f}%, human-like {share} (the movement rule) "
            f"on {e['n']} pairs -> {t.out}")
