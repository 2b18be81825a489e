"""The two-link arm, friendly API over ``handreach.core.arm``.

State (theta1, theta2, dtheta1, dtheta2) in rad and rad/s; theta1 is link 1's
angle from +x, theta2 the elbow's clockwise flexion from link 1 (docs/readings.md).
Positions are in the sensor's frame [m], whose origin is the sensor's
bottom-left corner; the shoulder is at (-0.12, 0).

Every function takes an optional ``params`` record (``core.arm.ArmParams``,
e.g. ``Config.arm_params()`` or ``make_arm_params(...)``); the default is Table 1.
"""
import numpy as np

from ..core import arm as _core
from ..core.arm import ARM_PARAMS, ArmParams, make_arm_params  # noqa: F401  (re-exported)
from ..errors import HandreachError


def _params(params):
    if params is None:
        return ARM_PARAMS
    if not isinstance(params, ArmParams):
        raise HandreachError(f"arm params: expected a core.arm.ArmParams (make_arm_params or Config.arm_params()), "
                             f"got {type(params).__name__}")
    return params


def step(state, torque, dt, params=None):
    """One RK4 step of ``state`` under constant ``torque`` (tau1, tau2) [N m] for ``dt`` [s].

    No clipping, no joint limits. Returns a new array.
    """
    state = np.asarray(state, dtype=float)
    out = np.empty(4)
    _core.rk4_step(state, float(torque[0]), float(torque[1]), float(dt), _params(params), out)
    return out


def hand_position(state, params=None):
    """Hand (x, y) [m] for a state (only the angles are used)."""
    return _core.hand_position(float(state[0]), float(state[1]), _params(params))


def hand_velocity(state, params=None):
    """Hand velocity (vx, vy) [m/s] for a state."""
    return _core.hand_velocity(float(state[0]), float(state[1]), float(state[2]), float(state[3]),
                               _params(params))


def hand_kinematics(states, params=None):
    """Hand positions (n, 2) [m] and velocities (n, 2) [m/s] along an (n, 4) array of states."""
    p = _params(params)
    states = np.asarray(states, dtype=float)
    hand = np.array([_core.hand_position(s[0], s[1], p) for s in states]).reshape(-1, 2)
    velocity = np.array([_core.hand_velocity(s[0], s[1], s[2], s[3], p) for s in states]).reshape(-1, 2)
    return hand, velocity


def joint_angles(x, y, params=None):
    """Inverse kinematics: (theta1, theta2) with theta2 in [0, pi]; NaNs out of reach."""
    return _core.joint_angles(float(x), float(y), _params(params))


def elbow_position(th1: float, p: ArmParams):
    """Elbow (x, y) [m]: the core's forward kinematics of an arm whose link 2 has length 0."""
    return _core.hand_position(th1, 0.0, p._replace(l2=0.0))


def arm_pose(state, p=None):
    """(base, elbow, hand) points [m] of the arm at a state."""
    p = _params(p)
    return np.array([(p.base_x, p.base_y), elbow_position(state[0], p),
                     _core.hand_position(state[0], state[1], p)])
