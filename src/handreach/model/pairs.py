"""Start/target pairs: the one rule a pair must obey, and the combinations of the paper's Fig. 3.

A pair is (hand_x, hand_y, target_x, target_y) [m] in the sensor frame, the columns
of a pairs CSV (``PAIR_COLUMNS``). ``check_pair`` is the rule every way in holds a pair
to: a pairs file (``evaluation.read_pairs``), a pairs array (``check_pairs``: the API's
``handreach.evaluate(run, array)``), a single reach (``Policy.reach`` and every reacher's
``reach``) and the environment's ``reset(options=...)``. The message is the same
everywhere; only its first words, naming where the pair came from, differ.

Fig. 3 shows 12 reaches among four points of the visual field: each point is a
start (hand at rest there) with each of the other three as the target
(``fig3_pairs``), ordered by start, then by target, both in the order of ``FIG3_POINTS``.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import sensor as sensor_core
from ..core import task as task_core
from ..errors import HandreachError

PAIR_COLUMNS = ("hand_x", "hand_y", "target_x", "target_y")
FIG3_POINTS = ((0.06, 0.06), (0.24, 0.06), (0.06, 0.24), (0.24, 0.24))   # m, sensor frame


def visual_field() -> tuple[float, float]:
    """(low, high) [m] of the visual field in x and y: a target outside it is never seen."""
    return 0.0, float(sensor_core.FIELD_SIZE)


def check_pair(hx, hy, tx, ty, arm_params, where: str) -> tuple[float, float, float, float]:
    """The pair as four floats, or a one-line HandreachError ``"{where}: ..."``.

    The rule: four finite numbers; the hand within the arm's reach with both joints
    inside 0..pi (``core.task.reachable_start``, the start rule of training), so that
    the arm can be put there at rest; the target inside the visual field (edges
    included), where the sensor can see it. A start that already touches the target
    is allowed (the reach ends at once). ``where`` names the source, e.g.
    ``"pairs.csv: line 3"``, ``"pairs array: row 0"``, ``"Policy.reach"``.
    """
    values = []
    for column, value in zip(PAIR_COLUMNS, (hx, hy, tx, ty)):
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise HandreachError(f"{where}: {column} = {str(value)!r} is not a number") from None
        if not math.isfinite(number):
            raise HandreachError(f"{where}: {column} = {str(value)!r} is not a finite number")
        values.append(number)
    hx, hy, tx, ty = values
    if not task_core.reachable_start(hx, hy, arm_params):
        raise HandreachError(f"{where}: hand ({hx}, {hy}) is out of reach "
                             f"(must be within the arm's reach with both joints inside 0..pi)")
    low, high = visual_field()
    if not (low <= tx <= high and low <= ty <= high):
        raise HandreachError(f"{where}: target ({tx}, {ty}) is outside the visual field {low}..{high}")
    return hx, hy, tx, ty


def check_start_target(start, target, arm_params, where: str) -> tuple[float, float, float, float]:
    """``check_pair`` for a ``start`` (x, y) and a ``target`` (x, y), as a reach takes them."""
    try:
        (hx, hy), (tx, ty) = start, target
    except (TypeError, ValueError):
        raise HandreachError(f"{where}: start = {start!r}, target = {target!r}: expected (x, y) pairs in m") \
            from None
    return check_pair(hx, hy, tx, ty, arm_params, where)


def check_pairs(pairs, arm_params, source: str = "pairs array") -> np.ndarray:
    """An (n, 4) float array of pairs, every row held to ``check_pair`` (errors say
    ``"{source}: row i: ..."``, rows from 0); a one-line HandreachError for another shape."""
    try:
        array = np.asarray(pairs, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.ndim != 2 or array.shape[1] != 4 or array.shape[0] < 1:
        shape = "not numbers" if array is None else f"shape {array.shape}"
        raise HandreachError(f"{source}: expected an (n, 4) array of {', '.join(PAIR_COLUMNS)} with n >= 1, "
                             f"got {shape}")
    for i, row in enumerate(array.tolist()):
        check_pair(*row, arm_params, f"{source}: row {i}")
    return array


def fig3_pairs() -> np.ndarray:
    """(12, 4) array of (hand_x, hand_y, target_x, target_y) [m]."""
    return np.array([(sx, sy, tx, ty)
                     for sx, sy in FIG3_POINTS
                     for tx, ty in FIG3_POINTS
                     if (sx, sy) != (tx, ty)], dtype=float)
