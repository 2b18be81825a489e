"""The visual sensor and input coding, friendly API over ``handreach.core.sensor``."""
import numpy as np

from ..core import sensor as _core
from ..errors import HandreachError
from ..core.sensor import GAUSSIAN, N_CELLS, N_INPUTS, TRIANGLE  # noqa: F401  (re-exported)

_SHAPES = {"triangle": _core.TRIANGLE, "gaussian": _core.GAUSSIAN}


def visual(hand_xy, target_xy):
    """The 5 x 5 cell outputs, indexed ``[ix, iy]`` from the bottom-left cell."""
    out = np.empty(_core.N_VISUAL)
    _core.visual_cells(float(hand_xy[0]), float(hand_xy[1]), float(target_xy[0]), float(target_xy[1]), out, 0)
    return out.reshape(_core.N_CELLS, _core.N_CELLS)


def localize(value, low, high, n=10, shape="triangle"):
    """``value`` coded into ``n`` receptive fields evenly spaced over [low, high]."""
    if shape not in _SHAPES:
        raise HandreachError(f"localize: shape {shape!r} is not allowed; allowed: {', '.join(_SHAPES)}")
    if int(n) != n or n < 2:
        raise HandreachError(f"localize: n = {n!r} is not allowed; allowed: a whole number >= 2")
    if not float(low) < float(high):
        raise HandreachError(f"localize: low = {low!r}, high = {high!r}; allowed: low < high")
    out = np.empty(int(n))
    _core.localize_into(float(value), float(low), float(high), int(n), _SHAPES[shape], out, 0)
    return out


def network_inputs(state, target_xy, params=None, shape="triangle"):
    """The 65 network inputs for an arm state and a target (layout in ``handreach.core.sensor``)."""
    from .arm import _params
    p = _params(params)
    state = np.asarray(state, dtype=float)
    from ..core import arm as arm_core
    hx, hy = arm_core.hand_position(state[0], state[1], p)
    sp = _core.SENSOR_PARAMS._replace(localization=_SHAPES[shape])
    out = np.empty(int(_core.n_inputs(sp)))
    _core.encode_inputs(state, hx, hy, float(target_xy[0]), float(target_xy[1]), sp, out)
    return out
