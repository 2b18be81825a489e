"""The 5 x 5 visual sensor and the localisation of continuous inputs (paper §2.1).

Sensor geometry (docs/readings.md): cells of 0.06 x 0.06 m covering 0 <= x, y <= 0.3 m,
origin at the bottom-left corner. Hand and target are squares of side 0.06 m
centred on their points; a cell's output is (area covered by target + area
covered by hand) / cell area, clipped at 1.

Network input vector (65 values, ``N_INPUTS``):
  [0:25]  visual cells, flattened as ix * 5 + iy (ix along x, iy along y)
  [25:35] theta1 localised over [0, pi]
  [35:45] theta2 localised over [0, pi]
  [45:55] dtheta1 localised over [-pi, pi]
  [55:65] dtheta2 localised over [-pi, pi]
"""
import math

import numpy as np
from .compile import compiled

N_CELLS = 5
FIELD_SIZE = 0.3      # m, side of the square visual field, whose bottom-left corner is the origin
CELL_SIZE = FIELD_SIZE / N_CELLS   # m (0.06, exactly the double 0.06)
OBJECT_SIZE = 0.06    # m, side of the hand and target squares
N_LOCAL = 10          # signals per localised variable
N_VISUAL = N_CELLS * N_CELLS
N_INPUTS = N_VISUAL + 4 * N_LOCAL

ANGLE_LOW, ANGLE_HIGH = 0.0, math.pi
VELOCITY_LOW, VELOCITY_HIGH = -math.pi, math.pi

# Localisation shapes (config ``localization``).
TRIANGLE = 0
GAUSSIAN = 1


@compiled
def _overlap(a_lo, a_hi, b_lo, b_hi):
    return max(0.0, min(a_hi, b_hi) - max(a_lo, b_lo))


@compiled
def visual_cells(hand_x, hand_y, target_x, target_y, out, offset):
    """Write the 25 cell outputs into ``out[offset:offset + 25]`` (index ix * 5 + iy)."""
    for i in range(N_VISUAL):
        out[offset + i] = 0.0
    _visual_active(hand_x, hand_y, target_x, target_y, out, offset, np.empty(0, np.int64), 0, False)


@compiled
def _visual_active(hand_x, hand_y, target_x, target_y, out, offset, active, n_active, record):
    """Write the non-zero cell outputs into ``out[offset + ix * 5 + iy]``; with
    ``record`` = 1 also append their indices, ascending, to ``active`` from
    ``n_active`` on. Returns the new count.

    A cell's output is min(1, covered / area), covered = hand overlap + target
    overlap (products of per-axis overlaps); a column that neither square
    touches is skipped, as is a cell with nothing covered.
    """
    half = 0.5 * OBJECT_SIZE
    area = CELL_SIZE * CELL_SIZE
    for ix in range(N_CELLS):
        x0 = ix * CELL_SIZE
        x1 = x0 + CELL_SIZE
        ox_h = _overlap(x0, x1, hand_x - half, hand_x + half)
        ox_t = _overlap(x0, x1, target_x - half, target_x + half)
        if ox_h == 0.0 and ox_t == 0.0:
            continue
        for iy in range(N_CELLS):
            y0 = iy * CELL_SIZE
            y1 = y0 + CELL_SIZE
            covered = (ox_h * _overlap(y0, y1, hand_y - half, hand_y + half)
                       + ox_t * _overlap(y0, y1, target_y - half, target_y + half))
            if covered > 0.0:
                i = offset + ix * N_CELLS + iy
                out[i] = min(1.0, covered / area)
                if record:
                    active[n_active] = i
                    n_active += 1
    return n_active


@compiled
def _field(value, low, spacing, k, shape):
    """Output of receptive field ``k`` (centre low + k spacing) for a value already in range."""
    d = (value - (low + k * spacing)) / spacing
    if shape == TRIANGLE:
        return max(0.0, 1.0 - abs(d))
    return math.exp(-0.5 * d * d)


@compiled
def localize_into(value, low, high, n, shape, out, offset):
    """Code ``value`` into ``n`` overlapping receptive fields evenly spaced on [low, high].

    TRIANGLE: out_k = max(0, 1 - |v - c_k| / spacing), so at most two fields are
    active and they sum to 1 inside the range. GAUSSIAN: exp(-((v - c_k)/spacing)^2 / 2).
    Values outside the range are clipped to it first.
    """
    spacing = (high - low) / (n - 1)
    v = min(max(value, low), high)
    for k in range(n):
        out[offset + k] = _field(v, low, spacing, k, shape)


@compiled
def _localize_active(value, low, high, n, shape, out, offset, active, n_active):
    """``localize_into`` for the non-zero fields only, their indices appended to
    ``active``: a triangle is non-zero only for the field just below the value
    and the next one, so four candidates around it are enough."""
    spacing = (high - low) / (n - 1)
    v = min(max(value, low), high)
    first, stop = 0, n
    if shape == TRIANGLE:
        k0 = int((v - low) / spacing)
        first, stop = max(0, k0 - 1), min(n, k0 + 3)
    for k in range(first, stop):
        f = _field(v, low, spacing, k, shape)
        if f != 0.0:
            out[offset + k] = f
            active[n_active] = offset + k
            n_active += 1
    return n_active


@compiled
def encode_active(state, hand_x, hand_y, target_x, target_y, shape, out, active):
    """The network inputs for a state, sparsely: writes the non-zero inputs into
    ``out`` (other entries are left as they were) and their indices, ascending,
    into ``active``. Returns their count. The learner's path: the network reads
    only the listed inputs."""
    n = _visual_active(hand_x, hand_y, target_x, target_y, out, 0, active, 0, 1)
    n = _localize_active(state[0], ANGLE_LOW, ANGLE_HIGH, N_LOCAL, shape, out, N_VISUAL, active, n)
    n = _localize_active(state[1], ANGLE_LOW, ANGLE_HIGH, N_LOCAL, shape, out, N_VISUAL + N_LOCAL, active, n)
    n = _localize_active(state[2], VELOCITY_LOW, VELOCITY_HIGH, N_LOCAL, shape, out, N_VISUAL + 2 * N_LOCAL,
                         active, n)
    n = _localize_active(state[3], VELOCITY_LOW, VELOCITY_HIGH, N_LOCAL, shape, out, N_VISUAL + 3 * N_LOCAL,
                         active, n)
    return n


@compiled
def encode_inputs(state, hand_x, hand_y, target_x, target_y, shape, out):
    """Fill the 65 network inputs for a state (see module docstring for the layout)."""
    visual_cells(hand_x, hand_y, target_x, target_y, out, 0)
    localize_into(state[0], ANGLE_LOW, ANGLE_HIGH, N_LOCAL, shape, out, N_VISUAL)
    localize_into(state[1], ANGLE_LOW, ANGLE_HIGH, N_LOCAL, shape, out, N_VISUAL + N_LOCAL)
    localize_into(state[2], VELOCITY_LOW, VELOCITY_HIGH, N_LOCAL, shape, out, N_VISUAL + 2 * N_LOCAL)
    localize_into(state[3], VELOCITY_LOW, VELOCITY_HIGH, N_LOCAL, shape, out, N_VISUAL + 3 * N_LOCAL)
