"""The files of an evaluation beside a run: the summary ``X.json`` and the per-reach rows
``X.reaches.csv`` (``reaches_path``), checked so that they never replace anything else
(``output_paths``) and written so that no half of them is left (``write_outputs``)."""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..analysis.evaluation import rows_csv_text
from ..config import said
from ..errors import HandreachError
from ..runtime.files import atomic_write_text, write_error
from .runs import RUN_FILES

# The first columns of every per-reach CSV, and the keys of every summary JSON, that
# evaluate has written (this version and the earlier ones): how an existing file is
# told apart from one that evaluate may not replace.
_ROWS_HEADER_START = "index,hand_x,hand_y,target_x,target_y,outcome,"
_SUMMARY_KEYS = ("n", "dt", "success_rate", "penalty_rate", "timeout_rate", "pairs")


def _is_evaluation_output(path: Path) -> bool:
    """True if ``path`` holds a summary JSON or per-reach CSV that evaluate wrote."""
    try:
        with open(path, encoding="utf-8") as f:
            if path.suffix == ".csv":
                return f.readline().startswith(_ROWS_HEADER_START)
            data = json.load(f)
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and all(k in data for k in _SUMMARY_KEYS)


def reaches_path(json_path) -> Path:
    """The per-reach CSV written beside the summary ``X.json``: ``X.reaches.csv``. A name of
    its own, so that it is never a pairs file ``X.csv`` given to the same evaluation."""
    json_path = Path(json_path)
    return json_path.with_name(json_path.stem + ".reaches.csv")


def output_paths(run_dir, json_out=None, name: str = "--json") -> tuple[Path, Path]:
    """The summary JSON (default RUN/evaluation.json) and the per-reach CSV beside it
    (``reaches_path``: X.json -> X.reaches.csv), checked before any reach is made.

    Refused, in one line that starts with the argument ``name`` (``--json``, or the API's
    ``json_out``): a JSON path that does not end in .json, a folder, a missing or
    read-only folder, a run's own file names (``runs.RUN_FILES``), and any existing file
    that evaluate did not write (so a run's config, checkpoint, learning curve or a user's
    file is never replaced).
    """
    json_path = Path(json_out) if json_out else Path(run_dir) / "evaluation.json"
    culprit = said(name, json_path)
    if json_path.is_dir():
        raise HandreachError(f"{culprit}: is a folder; give a file path ending in .json")
    if json_path.suffix != ".json":
        raise HandreachError(f"{culprit}: must end in .json (the per-reach CSV goes beside it, "
                             f"as {reaches_path(json_path.with_suffix('.json')).name})")
    csv_path = reaches_path(json_path)
    folder = json_path.parent
    if not folder.is_dir():
        raise HandreachError(f"{culprit}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise HandreachError(f"{culprit}: folder {folder} is not writable")
    for path in (json_path, csv_path):
        if path.name in RUN_FILES:
            raise HandreachError(f"{culprit}: would write {path}, a run's own file name "
                                 f"({', '.join(RUN_FILES)})")
        if path.is_dir():
            raise HandreachError(f"{culprit}: would write {path}, which is a folder")
        if (path.exists() or path.is_symlink()) and not _is_evaluation_output(path):
            raise HandreachError(f"{culprit}: would replace {path}, which evaluate did not write; "
                                 f"choose another name")
    return json_path, csv_path


def write_outputs(json_path: Path, csv_path: Path, summary: dict, rows: list):
    """Write the CSV, then the JSON, each atomically; if the JSON fails the new CSV is removed,
    so that no half of an evaluation is left. A failed write (read-only folder, full disk)
    is a one-line HandreachError naming the file."""
    try:
        atomic_write_text(csv_path, rows_csv_text(rows))
    except OSError as exc:
        raise write_error(csv_path, exc) from None
    try:
        atomic_write_text(json_path, json.dumps(summary, indent=2) + "\n")
    except (OSError, HandreachError) as exc:
        try:
            csv_path.unlink()
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise write_error(json_path, exc) from None
        raise
