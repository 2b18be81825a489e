"""The visual sensor and the localisation of continuous inputs (paper §2.1).

Sensor geometry (docs/readings.md): by default 5 x 5 cells of 0.06 x 0.06 m
covering the field 0 <= x, y <= 0.3 m (``FIELD_SIZE``), origin at its
bottom-left corner. Hand and target are squares of side 0.06 m centred on their
points; a cell's output is (area covered by target + area covered by hand) /
cell area, clipped at 1. ``SensorParams`` (config [sensor]) sets the cells per
side and the field (the objects keep their size), or replaces the image by the
"oracle" coordinates.

Network input vector (``n_inputs(sensor)``; 65 by default, ``N_INPUTS``):
  [0:V]     visual cells, flattened as ix * n + iy (ix along x, iy along y), V = n^2;
            or, in "oracle" mode, hand x, hand y, target x, target y, each
            localised over [0, field size] (V = 40)
  [V:V+10]  theta1 localised over [0, pi]
  then      theta2 localised over [0, pi]
  then      dtheta1 localised over [-v, v], v = the joint-speed limit (pi rad/s by default)
  then      dtheta2 localised over [-v, v]
  then      (only with ``torque_input``, [actuator] seen) the actuator's torque on
            joint 1 localised over [-tau_max1, tau_max1], then joint 2's (20 more)
  then      (only with ``held_input``, [stopping] seen) the time held on the target so
            far as a fraction of the dwell (``task.held_fraction``) localised over [0, 1]
            (10 more)
  then      (only with ``clock_input``, task.clock_seen) the time since the trial's start as
            a fraction of its time limit task.max_time (``task.clock_fraction``), clipped to
            [0, 1] and localised over [0, 1] (10 more): always the last inputs
"""
import math
from typing import NamedTuple

import numpy as np

from .arm import ARM_PARAMS
from .compile import compiled, compiled_inline, kernel_inline

N_CELLS = 5
FIELD_SIZE = 0.3      # m, side of the square visual field, whose bottom-left corner is the origin
CELL_SIZE = FIELD_SIZE / N_CELLS   # m (0.06, exactly the double 0.06)
OBJECT_SIZE = 0.06    # m, side of the hand and target squares
N_LOCAL = 10          # signals per localised variable
N_VISUAL = N_CELLS * N_CELLS
N_INPUTS = N_VISUAL + 4 * N_LOCAL   # the paper's 65 inputs

ANGLE_LOW, ANGLE_HIGH = 0.0, math.pi
VELOCITY_LOW, VELOCITY_HIGH = -math.pi, math.pi   # the default coding range (task.velocity_limit = pi)

# Localisation shapes (config ``localization``).
TRIANGLE = 0
GAUSSIAN = 1

# Input modes (config ``sensor.input``).
VISUAL = 0
ORACLE = 1


class SensorParams(NamedTuple):
    """What the network sees ([sensor], task.localization, task.velocity_limit)."""
    n_cells: int                 # cells per side of the visual field
    cell_size: float             # m, field_size / n_cells
    field_size: float            # m, side of the visual field
    object_size: float           # m, side of the hand and target squares
    input_mode: int              # VISUAL or ORACLE
    localization: int            # TRIANGLE or GAUSSIAN
    velocity_range: float        # rad/s, joint velocities are coded over [-this, this]
    torque_input: bool           # the actuator's torques are inputs too ([actuator] seen)
    torque_range1: float         # N m, joint 1's torque is coded over [-this, this] (tau_max1)
    torque_range2: float         # N m, joint 2's
    held_input: bool = False     # the time held on the target is an input too ([stopping] seen)
    clock_input: bool = False    # the time since the trial's start is an input too (task.clock_seen)


# The paper's sensor (its torque ranges, the paper's tau_max, are unused while torque_input is off).
SENSOR_PARAMS = SensorParams(N_CELLS, CELL_SIZE, FIELD_SIZE, OBJECT_SIZE, VISUAL, TRIANGLE, VELOCITY_HIGH,
                             False, ARM_PARAMS.tau_max1, ARM_PARAMS.tau_max2)


@compiled_inline
def n_inputs(sp):
    """The number of network inputs for ``SensorParams`` ``sp`` (65 for the paper's sensor)."""
    first = sp.n_cells * sp.n_cells if sp.input_mode == VISUAL else 4 * N_LOCAL
    return first + (4 + (2 if sp.torque_input else 0) + (1 if sp.held_input else 0)
                    + (1 if sp.clock_input else 0)) * N_LOCAL


@compiled_inline
def _overlap(a_lo, a_hi, b_lo, b_hi):
    return max(0.0, min(a_hi, b_hi) - max(a_lo, b_lo))


@compiled
def visual_cells(hand_x, hand_y, target_x, target_y, out, offset, sp=SENSOR_PARAMS):
    """Write the n x n cell outputs into ``out[offset:offset + n * n]`` (index ix * n + iy)."""
    for i in range(sp.n_cells * sp.n_cells):
        out[offset + i] = 0.0
    _visual_active(hand_x, hand_y, target_x, target_y, out, offset, np.empty(0, np.int64), 0, False, sp)


@compiled_inline
def _visual_active(hand_x, hand_y, target_x, target_y, out, offset, active, n_active, record, sp):
    """Write the non-zero cell outputs into ``out[offset + ix * 5 + iy]``; with
    ``record`` = 1 also append their indices, ascending, to ``active`` from
    ``n_active`` on. Returns the new count.

    A cell's output is min(1, covered / area), covered = hand overlap + target
    overlap (products of per-axis overlaps); a column that neither square
    touches is skipped, as is a cell with nothing covered.
    """
    n, cell = sp.n_cells, sp.cell_size
    half = 0.5 * sp.object_size
    area = cell * cell
    for ix in range(n):
        x0 = ix * cell
        x1 = x0 + cell
        ox_h = _overlap(x0, x1, hand_x - half, hand_x + half)
        ox_t = _overlap(x0, x1, target_x - half, target_x + half)
        if ox_h == 0.0 and ox_t == 0.0:
            continue
        for iy in range(n):
            y0 = iy * cell
            y1 = y0 + cell
            covered = (ox_h * _overlap(y0, y1, hand_y - half, hand_y + half)
                       + ox_t * _overlap(y0, y1, target_y - half, target_y + half))
            if covered > 0.0:
                i = offset + ix * n + iy
                out[i] = min(1.0, covered / area)
                if record:
                    active[n_active] = i
                    n_active += 1
    return n_active


@compiled_inline
def _field(value, low, spacing, k, shape):
    """Output of receptive field ``k`` (centre low + k spacing) for a value already in range."""
    offset = value - (low + k * spacing)
    if shape == TRIANGLE:
        # 0 where |offset| >= spacing: |d| = |offset| / spacing rounds to 1 or more there
        # (rounding is monotonic), so the division is skipped, the result unchanged (most of
        # the candidates the sparse localisation tries lie there).
        if spacing > 0.0 and abs(offset) >= spacing:
            return 0.0
        return max(0.0, 1.0 - abs(offset / spacing))
    d = offset / spacing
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


@kernel_inline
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


@compiled_inline
def encode_active(state, hand_x, hand_y, target_x, target_y, sp, out, active, applied, held, clock):
    """The network inputs for a state, sparsely: writes the non-zero inputs into
    ``out`` (other entries are left as they were) and their indices, ascending,
    into ``active``. Returns their count. The learner's path: the network reads
    only the listed inputs. ``sp``: ``SensorParams``; ``applied``: the actuator's
    two torques [N m], read only with ``sp.torque_input``; ``held``: the time held
    as a fraction of the dwell, read only with ``sp.held_input``; ``clock``: the time
    since the trial's start as a fraction of its time limit, read only with
    ``sp.clock_input``. Both fractions are plain floats, computed by the caller even
    when unread: one compiled signature whatever the variant."""
    shape = sp.localization
    if sp.input_mode == VISUAL:
        n = _visual_active(hand_x, hand_y, target_x, target_y, out, 0, active, 0, True, sp)
        first = sp.n_cells * sp.n_cells
    else:
        # One call in a loop, its offsets and count run-time integers (``int(0)``, not a
        # literal 0): every call here shares one compiled specialisation of
        # ``_localize_active`` (a constant argument would compile one of its own).
        n = int(0)  # noqa: UP018, RUF046 - a run-time integer, not a literal (see above)
        for k in range(4):
            coordinate = hand_x if k == 0 else hand_y if k == 1 else target_x if k == 2 else target_y
            n = _localize_active(coordinate, 0.0, sp.field_size, N_LOCAL, shape, out, k * N_LOCAL, active, n)
        first = 4 * N_LOCAL
    v = sp.velocity_range
    n = _localize_active(state[0], ANGLE_LOW, ANGLE_HIGH, N_LOCAL, shape, out, first, active, n)
    n = _localize_active(state[1], ANGLE_LOW, ANGLE_HIGH, N_LOCAL, shape, out, first + N_LOCAL, active, n)
    n = _localize_active(state[2], -v, v, N_LOCAL, shape, out, first + 2 * N_LOCAL, active, n)
    n = _localize_active(state[3], -v, v, N_LOCAL, shape, out, first + 3 * N_LOCAL, active, n)
    if sp.torque_input:
        r1, r2 = sp.torque_range1, sp.torque_range2
        n = _localize_active(applied[0], -r1, r1, N_LOCAL, shape, out, first + 4 * N_LOCAL, active, n)
        n = _localize_active(applied[1], -r2, r2, N_LOCAL, shape, out, first + 5 * N_LOCAL, active, n)
        first += 2 * N_LOCAL
    if sp.held_input:
        n = _localize_active(held, 0.0, 1.0, N_LOCAL, shape, out, first + 4 * N_LOCAL, active, n)
        first += N_LOCAL
    if sp.clock_input:
        n = _localize_active(clock, 0.0, 1.0, N_LOCAL, shape, out, first + 4 * N_LOCAL, active, n)
    return n


@compiled
def encode_inputs(state, hand_x, hand_y, target_x, target_y, sp, out, applied=None, held=0.0, clock=0.0):
    """Fill the ``n_inputs(sp)`` network inputs for a state (layout in the module docstring);
    ``applied``: the actuator's torques [N m] (default: at rest, 0); ``held``: the time held
    as a fraction of the dwell (default: none); ``clock``: the time since the trial's start
    as a fraction of its time limit (default: the start)."""
    for i in range(n_inputs(sp)):
        out[i] = 0.0
    torques = np.zeros(2) if applied is None else applied
    encode_active(state, hand_x, hand_y, target_x, target_y, sp, out, np.empty(n_inputs(sp), np.int64), torques,
                  held, clock)
