"""The paper's reaching task as a Gymnasium environment (``HandReach-v0``)."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..config import Config
from ..core import arm as arm_core
from ..core import rng as rng_core
from ..core import sensor as sensor_core
from ..core import task as task_core
from ..errors import HandreachError
from . import _kernels

OBS_MODES = ("inputs", "raw")


def resolve_settings(config, obs_mode, start_radius, dt):
    """Validated (config, obs mode code, start radius) shared by the single and the vector env.

    ``dt`` goes through the config so that its range check is the config's own.
    """
    config = Config() if config is None else config
    if not isinstance(config, Config):
        raise HandreachError(f"config: expected a handreach.config.Config, got {type(config).__name__}")
    if obs_mode not in OBS_MODES:
        raise HandreachError(f"obs_mode = {obs_mode!r} is not allowed; allowed: {', '.join(OBS_MODES)}")
    if dt is not None:
        config = config.replace("task", dt=dt)
    touch = config.task.touch_size
    radius = config.curriculum.radius_max if start_radius is None else start_radius
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not math.isfinite(radius) \
            or not touch < radius <= 1.0:
        raise HandreachError(f"start_radius = {start_radius!r} is out of range; allowed: above task.touch_size "
                             f"({touch}) up to 1.0 m (default curriculum.radius_max = {config.curriculum.radius_max})")
    mode = _kernels.INPUTS if obs_mode == "inputs" else _kernels.RAW
    return config, mode, float(radius)


def observation_space(config: Config, mode: int) -> spaces.Box:
    if mode == _kernels.INPUTS:
        return spaces.Box(0.0, 1.0, shape=(sensor_core.N_INPUTS,), dtype=np.float32)
    # Angles can leave [0, pi] by one step before the penalty ends the episode,
    # so the raw box is wide enough for that last observation.
    reach = config.arm.length1 + config.arm.length2
    v = config.task.velocity_limit
    low = [-math.pi, -math.pi, -v, -v, config.arm.base_x - reach, config.arm.base_y - reach, -1.0, -1.0]
    high = [2 * math.pi, 2 * math.pi, v, v, config.arm.base_x + reach, config.arm.base_y + reach, 1.0, 1.0]
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def start_state(start, config: Config) -> np.ndarray:
    """The arm at rest with the hand at ``start``; HandreachError if out of reach or past a joint limit."""
    p = config.arm_params()
    try:
        x, y = float(start[0]), float(start[1])
    except (TypeError, ValueError, IndexError):
        raise HandreachError(f"options['start'] = {start!r}: expected (x, y) in m") from None
    th1, th2 = arm_core.joint_angles(x, y, p)
    if math.isnan(th1) or not (0.0 <= th1 <= math.pi and 0.0 <= th2 <= math.pi):
        raise HandreachError(f"options['start'] = ({x}, {y}): out of reach or past a joint limit "
                             f"(both joint angles must be in 0..pi)")
    return np.array([th1, th2, 0.0, 0.0])


def target_point(target) -> tuple[float, float]:
    try:
        x, y = float(target[0]), float(target[1])
    except (TypeError, ValueError, IndexError):
        raise HandreachError(f"options['target'] = {target!r}: expected (x, y) in m") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise HandreachError(f"options['target'] = ({x}, {y}): must be finite")
    return x, y


class HandReachEnv(gym.Env):
    """The two-link arm of Shibata, Sugisaka & Ito reaching a target it sees on a 5 x 5 sensor.

    One step is one training step of ``handreach train`` without learning or
    exploration: the same compiled ``core.task.advance`` (RK4 + joint-velocity
    clipping), ``core.task.trial_outcome``, ``core.sensor.encode_inputs``, and the
    training samplers ``core.task.sample_target`` / ``sample_start`` at reset.

    Observation, ``obs_mode="inputs"`` (default): Box(0, 1, (65,), float32), the
    paper's network inputs (``core.sensor``):

        =========  =====================================================  ========
        index      meaning                                                 range
        =========  =====================================================  ========
        0-24       visual cells, index ix*5 + iy: (target area + hand      0..1
                   area) / cell area, clipped at 1; cells 0.06 m square
                   over 0 <= x, y <= 0.3 m
        25-34      theta1 localised over [0, pi] rad (10 fields)           0..1
        35-44      theta2 localised over [0, pi] rad                       0..1
        45-54      dtheta1 localised over [-pi, pi] rad/s                  0..1
        55-64      dtheta2 localised over [-pi, pi] rad/s                  0..1
        =========  =====================================================  ========

    Observation, ``obs_mode="raw"``: Box((8,), float32), the state itself:

        =====  ==========  =========  =============================================
        index  name        unit       note
        =====  ==========  =========  =============================================
        0, 1   theta1, 2   rad        0..pi inside the limits (theta2: elbow
                                      flexion, clockwise from link 1)
        2, 3   dtheta1, 2  rad/s      clipped to +-task.velocity_limit (pi)
        4, 5   hand x, y   m          sensor frame, origin its bottom-left corner
        6, 7   target x,y  m
        =====  ==========  =========  =============================================

    Action: Box(-1, 1, (2,), float32). Torque_i = clip(a_i, -1, 1) * tau_max_i
    [N m], tau_max = (8, 4) by default (arm.tau_max1, arm.tau_max2), held for one
    step of ``dt`` s (default task.dt = 0.02 s). Actions are used in float64 as
    given: a float64 action a = 2 clip(m, -0.5, 0.5) reproduces the network's
    torque for motion signal m exactly.

    Reward (paper §2.1, sparse): task.reward (+0.4) when the hand square touches
    the target square (|dx|, |dy| < 0.06 m) with hand speed below 0.06 sqrt(8)
    m/s, and the episode terminates; task.penalty (-0.4) when a joint angle
    leaves [0, pi], and the episode terminates; 0 otherwise. Truncation after
    round(task.max_time / dt) steps (200 by default: 4 s).

    Reset: the target uniform in (0.03, 0.27)^2 m and the start, from rest,
    uniform in the square of half-width ``start_radius`` [m] around the target,
    restricted to the start range of the task (-0.09..0.39 m inside the reach
    circle, not already touching). ``start_radius`` defaults to
    curriculum.radius_max, the full range the paper's learner ends with.
    ``reset(options={"start": (x, y), "target": (x, y)})`` sets the pair instead.
    All randomness comes from ``self.np_random``: each reset draws one integer
    from it to seed the xoshiro state of the compiled samplers.

    Info: ``reset`` gives {"start": (x, y), "target": (x, y)}; ``step`` gives
    {"outcome": "continue" | "reached" | "penalty" | "timeout"}.

    Args:
        config: a ``handreach.config.Config`` (default: the paper's settings).
        obs_mode: "inputs" or "raw".
        start_radius: half-width of the start square around the target [m].
        dt: integration step [s] (overrides task.dt; the step limit follows).
        render_mode: None only (no rendering).
    """

    metadata = {"render_modes": []}

    def __init__(self, config: Config | None = None, *, obs_mode: str = "inputs",
                 start_radius: float | None = None, dt: float | None = None, render_mode=None):
        if render_mode is not None:
            raise HandreachError(f"render_mode = {render_mode!r} is not supported; allowed: None")
        self.config, self._mode, self.start_radius = resolve_settings(config, obs_mode, start_radius, dt)
        self.obs_mode = obs_mode
        self.dt = self.config.task.dt
        self.max_steps = self.config.max_steps
        self._hp = self.config.task_params()
        self._p = self.config.arm_params()
        self.observation_space = observation_space(self.config, self._mode)
        self.action_space = action_space()
        self._state = np.zeros(4)
        self._targets = np.zeros((1, 2))
        self._scratch = np.zeros(4)
        self._x = np.zeros(sensor_core.N_INPUTS)
        self._obs = np.zeros(self.observation_space.shape, np.float32)
        self._steps = 0

    # ---- what the arm is doing ---------------------------------------
    @property
    def state(self) -> np.ndarray:
        """(theta1, theta2 [rad], dtheta1, dtheta2 [rad/s]), a copy."""
        return self._state.copy()

    @property
    def target(self) -> tuple[float, float]:
        return float(self._targets[0, 0]), float(self._targets[0, 1])

    @property
    def hand(self) -> tuple[float, float]:
        return arm_core.hand_position(self._state[0], self._state[1], self._p)

    @property
    def elapsed_steps(self) -> int:
        return self._steps

    # ---- Gymnasium API -------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = options or {}
        if ("start" in options) != ("target" in options):
            raise HandreachError("reset options: give both 'start' and 'target' (x, y) in m, or neither")
        if "start" in options:
            self._state[:] = start_state(options["start"], self.config)
            self._targets[0] = target_point(options["target"])
        else:
            rng = rng_core.seed_state(int(self.np_random.integers(2**63)))
            _kernels.reset_arm(self._state, self._targets, 0, self.start_radius, rng, self._hp, self._p)
        self._steps = 0
        return self._observe(), {"start": self.hand, "target": self.target}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise HandreachError(f"action {action!r}: expected 2 finite values in [-1, 1]")
        tx, ty = self._targets[0]
        outcome = _kernels.step_arm(self._state, tx, ty, a[0], a[1], self.dt, self._hp, self._p, self._scratch)
        self._steps += 1
        terminated = outcome != task_core.CONTINUE
        truncated = not terminated and self._steps >= self.max_steps
        name = "timeout" if truncated else task_core.OUTCOME_NAMES[outcome]
        reward = float(_kernels.reward_of(outcome, self._hp))
        return self._observe(), reward, terminated, truncated, {"outcome": name}

    def _observe(self) -> np.ndarray:
        tx, ty = self._targets[0]
        _kernels.observe(self._state, tx, ty, self._mode, self._hp.localization, self._p, self._x, self._obs)
        return self._obs.copy()
