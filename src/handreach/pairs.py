"""The start/target combinations of the paper's Fig. 3, in one place.

Fig. 3 shows 12 reaches among four points of the visual field: each point is a
start (hand at rest there) with each of the other three as the target. Rows are
(hand_x, hand_y, target_x, target_y) [m], the columns of a pairs CSV
(``handreach.evaluation.PAIR_COLUMNS``), ordered by start, then by target, both in
the order of ``FIG3_POINTS``.
"""
from __future__ import annotations

import numpy as np

FIG3_POINTS = ((0.06, 0.06), (0.24, 0.06), (0.06, 0.24), (0.24, 0.24))   # m, sensor frame


def fig3_pairs() -> np.ndarray:
    """(12, 4) array of (hand_x, hand_y, target_x, target_y) [m]."""
    return np.array([(sx, sy, tx, ty)
                     for sx, sy in FIG3_POINTS
                     for tx, ty in FIG3_POINTS
                     if (sx, sy) != (tx, ty)], dtype=float)
