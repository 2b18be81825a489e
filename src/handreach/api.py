"""The Python API: train a run, load it, evaluate it, from a notebook or a script.

The CLI's ``handreach train`` and ``handreach evaluate`` call these same
functions, so a run made here is the run the command would make, bit for bit.

Examples
--------
>>> import handreach
>>> run = handreach.train("runs/demo", {"training": {"trials": 50_000}})  # doctest: +SKIP
>>> run.learning.to_pandas().plot(x="trial_end", y="success")            # doctest: +SKIP
>>> evaluation = run.evaluate(n=200)                                     # doctest: +SKIP
>>> evaluation.summary["success_rate"]                                   # doctest: +SKIP
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path


from .analysis.evaluation import Evaluation
from .analysis.table import Table
from .config import JSON_LIMIT, Config, as_config, read_limited
from .errors import HandreachError
from .learning.policy import Policy
from .learning.runs import BASELINE_FILE, LEARNING_FILE, TRAIN_FILE, is_baseline, load_config

__all__ = ["Config", "Evaluation", "Policy", "Run", "Table", "evaluate", "train"]


@dataclass
class Run:
    """A run folder written by [`train`][handreach.api.train] (or ``handreach train``), loaded.

    Attributes
    ----------
    path : pathlib.Path
        The run folder.
    config : Config
        The run's whole resolved config (``config.toml``).
    summary : dict
        ``train.json``: trials, steps, wall time, microseconds per learning step, versions.
    learning : Table
        The learning curve, ``learning.csv``: one row per block of trials, its
        columns as in the file (``trial_end``, ``success``, ``mean_steps``, ...).
    """
    path: Path
    config: Config
    summary: dict
    learning: Table

    def __repr__(self):
        # Short: the folder, how far it trained and the settings that are not the paper's
        # defaults (the whole config is ``run.config``, or ``config.toml`` in the folder).
        changed = _changed_settings(self.config)
        trials = self.summary.get("trials")
        shown = ", ".join(changed[:REPR_SETTINGS]) + (f", ... ({len(changed)} in all)"
                                                      if len(changed) > REPR_SETTINGS else "")
        return (f"Run({str(self.path)!r}, trials={trials!r}, "
                f"settings: {shown or 'the defaults'})")

    @classmethod
    def load(cls, path) -> "Run":
        """Load the run in folder ``path``.

        Parameters
        ----------
        path : str or os.PathLike
            A folder written by [`train`][handreach.api.train].

        Returns
        -------
        Run

        Raises
        ------
        HandreachError
            If the folder, its config, ``train.json`` or ``learning.csv`` is missing or corrupt;
            for a baseline's folder, one line naming ``handreach.reachers.load_any``.
        """
        path = Path(path)
        if is_baseline(path):   # a learner other than the paper's (training.learner): its record is baseline.json
            config = load_config(path)
            summary = _read_summary(path / BASELINE_FILE, path)
            return cls(path=path, config=config, summary=summary, learning=Table.read_csv(path / LEARNING_FILE))
        config = load_config(path)
        summary_path = path / TRAIN_FILE
        try:
            summary = json.loads(read_limited(summary_path, "summary", JSON_LIMIT))
        except HandreachError:
            if not summary_path.exists():
                raise HandreachError(f"{summary_path}: missing (is {path} a folder written by "
                                     f"'handreach train'?)") from None
            raise
        except (UnicodeDecodeError, ValueError) as exc:
            raise HandreachError(f"{summary_path}: not a readable JSON summary ({exc})") from None
        if not isinstance(summary, dict):
            raise HandreachError(f"{summary_path}: expected a JSON object")
        return cls(path=path, config=config, summary=summary, learning=Table.read_csv(path / LEARNING_FILE))

    def policy(self):
        """The learned policy, ready to reach: the paper's network
        ([`Policy`][handreach.learning.policy.Policy]), or any other learner's reacher
        (``handreach.reachers.load_any``)."""
        if is_baseline(self.path):
            from .reachers import load_any
            return load_any(self.path)
        return Policy.load(self.path)

    def evaluate(self, pairs=None, *, n=None, dt=None, json_out=None, progress=True) -> "Evaluation":
        """Evaluate this run without exploration; see [`evaluate`][handreach.api.evaluate]."""
        return evaluate(self, pairs, n=n, dt=dt, json_out=json_out, progress=progress)


def _read_summary(path: Path, folder: Path) -> dict:
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise HandreachError(f"{path}: missing (is {folder} a folder written by 'handreach train'?)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise HandreachError(f"{path}: not a readable JSON summary ({exc})") from None
    if not isinstance(summary, dict):
        raise HandreachError(f"{path}: expected a JSON object")
    return summary


# Settings a Run's repr lists, at most; the rest are counted.
REPR_SETTINGS = 6


def _changed_settings(config: Config) -> list:
    """'section.key=value' for each setting of ``config`` that differs from the defaults."""
    ours, defaults = config.to_dict(), Config().to_dict()
    return [f"{section}.{key}={value!r}" for section, keys in ours.items()
            for key, value in keys.items() if value != defaults[section][key]]


def train(out, config=None, *, trials=None, steps=None, resume=False, progress=True, n_eval=0, _names=None) -> Run:
    """Train (or resume) the learner the config names (``training.learner``: 'paper', the default,
    'ppo', 'sac' or 'gradient') into the run folder ``out``.

    Parameters
    ----------
    out : str or os.PathLike
        Run folder: new or empty, or one that holds a run when ``resume``.
    config : Config, dict, str or os.PathLike, optional
        The settings: a Config, a dict of any subset ({section: {key: value}})
        or a TOML path. Default: the paper's settings (with ``resume``: the run's own).
    trials : int, optional
        The paper's learner: total trials of the run (overrides ``training.trials``).
    steps : int, optional
        The other learners' budget: environment steps ('ppo', 'sac') or gradient steps
        ('gradient'), over ``ppo.steps``, ``sac.steps`` or ``gradient.steps``.
    resume : bool
        Continue the run in ``out`` from its checkpoint, bit for bit.
    progress : bool
        Show a progress bar on stderr.
    n_eval : int
        Random pairs to evaluate on after training (0, the default: none; evaluate with
        [`evaluate`][handreach.api.evaluate]); ``None``: ``evaluation.n``.
    _names : dict, optional
        For ``handreach train``: how its errors spell ``trials`` and ``resume`` (its flags).

    Returns
    -------
    Run
        The run, loaded from ``out``.

    Raises
    ------
    HandreachError
        On a bad config, a folder that holds another run, or ``trials`` below 1
        or below the trials already done.
    handreach.learning.training.TrainingInterrupted
        On Ctrl-C (SIGINT) or SIGTERM, after a whole checkpoint is saved
        (continue with ``resume=True``).
    """
    from . import learners
    from .learning.training import API_NAMES, check_request
    check_request(out, resume, trials, _names)
    check_request(out, resume, steps, {**(_names or API_NAMES), "trials": "--steps" if _names else "steps ="})
    config = None if config is None else as_config(config)  # None: the defaults, or with resume the run's own
    learner, _ = learners.learner_of(out, config, resume)
    budget = trials if learner == "paper" else steps
    other = steps if learner == "paper" else trials
    if other is not None:
        raise HandreachError(f"{'steps' if learner == 'paper' else 'trials'} = {other!r}: not the {learner} "
                             f"learner's budget; give {'trials' if learner == 'paper' else 'steps'} = N")
    learners.train(out, config, resume=resume, budget_=None if budget is None else int(budget),
                   n_eval=n_eval, progress=progress, names=_names)
    return Run.load(out)


def evaluate(run, pairs=None, *, n=None, dt=None, json_out=None, progress=True) -> Evaluation:
    """Reach without exploration with a run's policy and measure the movements.

    Writes the summary JSON (default ``RUN/evaluation.json``) and the per-reach
    CSV beside it (``RUN/evaluation.reaches.csv``), as ``handreach evaluate`` does.

    Parameters
    ----------
    run : Run, str or os.PathLike
        The run, or its folder.
    pairs : str, os.PathLike or array_like of shape (n, 4), optional
        Start/target pairs (hand_x, hand_y, target_x, target_y) [m]: a CSV path
        or an array. Default: ``n`` random pairs from the full start range drawn
        with the config's evaluation seed.
    n : int, optional
        Number of random pairs (default ``evaluation.n`` of the config).
    dt : float, optional
        Integration step [s] (default ``task.eval_dt``, 0.01 s).
    json_out : str or os.PathLike, optional
        Summary JSON path ``X.json``; the per-reach CSV goes beside it as ``X.reaches.csv``.
    progress : bool
        Show on stderr what it is doing and how far, as ``train`` does: a compile
        notice when the first evaluation on a machine compiles (a minute or more),
        then the count of reaches (a bar on a terminal, a line per tenth elsewhere).

    Returns
    -------
    Evaluation

    Raises
    ------
    HandreachError
        On a missing or corrupt run, bad pairs (shape, non-finite, out of reach,
        target outside the visual field), or ``n``/``dt`` out of range.
    """
    from .reachers import API_NAMES, evaluate_run
    run_dir = run.path if isinstance(run, Run) else run
    # A pairs array is checked row by row (``pairs.check_pairs``), as a file is line by line.
    summary, rows, json_path, csv_path = evaluate_run(run_dir, pairs, n, dt, json_out, progress=progress,
                                                      names=API_NAMES)
    return Evaluation(summary=summary, rows=Table.from_rows(rows), json_path=Path(json_path),
                      csv_path=Path(csv_path))

