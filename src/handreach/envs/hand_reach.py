"""The paper's reaching task as a Gymnasium environment (``HandReach-v0``)."""
from __future__ import annotations

import math
from pathlib import Path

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


RENDER_MODES = ("rgb_array", "human")


def as_config(config) -> Config:
    """A Config from a Config, a dict ({section: {key: value}}, as rl_zoo-style
    hyperparameter files give), a TOML path (str or Path), or None (the paper's settings)."""
    if config is None:
        return Config()
    if isinstance(config, Config):
        return config
    if isinstance(config, dict):
        return Config.from_dict(config, source="config")
    if isinstance(config, (str, Path)):
        return Config.load(config)
    raise HandreachError(f"config: expected a handreach.config.Config, a dict {{section: {{key: value}}}} "
                         f"or a TOML path, got {type(config).__name__}")


def check_render_mode(render_mode, allowed):
    if render_mode is not None and render_mode not in allowed:
        raise HandreachError(f"render_mode = {render_mode!r} is not supported; allowed: None"
                             + "".join(f", {m!r}" for m in allowed))


# Settings the environment does not simulate (it steps the paper's arm and reward rule):
# only their defaults (off) are accepted, rather than other values silently ignored.
# Sensor, joint-speed limit and arm settings it runs.
UNSUPPORTED = (("actuator", "time_constant"), ("actuator", "seen"),
               ("noise", "signal_dependent"), ("noise", "constant"), ("stopping", "dwell"))


def check_supported(config: Config) -> None:
    """A HandreachError naming the first setting the environment would ignore."""
    for section, key in UNSUPPORTED:
        value, off = getattr(getattr(config, section), key), getattr(getattr(Config(), section), key)
        if value != off:
            raise HandreachError(f"config: {section}.{key} = {value!r} is not simulated by the environment; "
                                 f"allowed: {off!r} (the learner and evaluation run it: handreach train/evaluate)")


def resolve_settings(config, obs_mode, start_radius, dt):
    """Validated (config, obs mode code, start radius) shared by the single and the vector env.

    ``dt`` goes through the config so that its range check is the config's own.
    """
    config = as_config(config)
    check_supported(config)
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
        return spaces.Box(0.0, 1.0, shape=(config.n_inputs,), dtype=np.float32)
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


NO_START = ("reset: no valid start within start_radius = {radius} m of the drawn target in the task's start "
            "range (reachable, joints inside 0..pi, not touching); check the config's ranges and start_radius")


class HandReachEnv(gym.Env):
    """The two-link arm of Shibata, Sugisaka & Ito reaching a target it sees on a 5 x 5 sensor.

    ## Description

    A planar two-link arm (Table 1 of the paper: links 0.3 m and 2 kg each,
    shoulder at (-0.12, 0) m in the sensor frame, viscous joint friction) must
    bring its hand onto a target seen through a 5 x 5 visual sensor over
    0 <= x, y <= 0.3 m, from rest, with the paper's sparse reward. One step is
    one training step of ``handreach train`` without learning or exploration:
    the same compiled ``core.task.advance`` (RK4 + joint-velocity clipping),
    ``core.task.trial_outcome`` and ``core.sensor.encode_inputs``, and at reset
    the training samplers ``core.task.sample_target`` / ``sample_start``.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: torque_i = clip(a_i, -1, 1) * tau_max_i,
    held for one step of ``dt`` s (default task.dt = 0.02 s). Actions are used
    in float64 as given: a float64 action a = 2 clip(m, -0.5, 0.5) reproduces
    the network's torque for motion signal m exactly.

    | index | action          | range | torque                                 |
    |-------|-----------------|-------|----------------------------------------|
    | 0     | shoulder torque | -1..1 | a_0 * arm.tau_max1 (8 N m by default)  |
    | 1     | elbow torque    | -1..1 | a_1 * arm.tau_max2 (4 N m by default)  |

    ## Observation Space

    ``obs_mode="inputs"`` (default): ``Box(0, 1, (65,), float32)``, the paper's
    network inputs (``core.sensor``):

    | index | meaning                                                                 | range |
    |-------|-------------------------------------------------------------------------|-------|
    | 0-24  | visual cells, index ix*5 + iy: (target + hand area) / cell area, at most 1 | 0..1  |
    | 25-34 | theta1 localised over [0, pi] rad (10 fields)                           | 0..1  |
    | 35-44 | theta2 localised over [0, pi] rad                                       | 0..1  |
    | 45-54 | dtheta1 localised over [-pi, pi] rad/s                                  | 0..1  |
    | 55-64 | dtheta2 localised over [-pi, pi] rad/s                                  | 0..1  |

    The visual cells are 0.06 m squares over 0 <= x, y <= 0.3 m.

    ``obs_mode="raw"``: ``Box((8,), float32)``, the state itself:

    | index | name        | unit  | note                                                             |
    |-------|-------------|-------|------------------------------------------------------------------|
    | 0, 1  | theta1, 2   | rad   | 0..pi inside the limits (theta2: elbow flexion, clockwise from link 1) |
    | 2, 3  | dtheta1, 2  | rad/s | clipped to +-task.velocity_limit (pi)                            |
    | 4, 5  | hand x, y   | m     | sensor frame, origin its bottom-left corner                      |
    | 6, 7  | target x, y | m     |                                                                  |

    ## Rewards

    Sparse, as in the paper (section 2.1): task.reward (+0.4) when the hand
    square touches the target square (|dx|, |dy| < task.touch_size = 0.06 m)
    with hand speed below task.speed_limit (0.06 sqrt(8) m/s); task.penalty
    (-0.4) when a joint angle leaves [0, pi]; 0 otherwise.

    ## Starting State

    From rest. The target is uniform in (0.03, 0.27)^2 m and the start uniform
    in the square of half-width ``start_radius`` [m] around the target,
    restricted to the start range of the task (-0.09..0.39 m, inside the reach
    circle, not already touching). ``start_radius`` defaults to
    curriculum.radius_max, the full range the paper's learner ends with.
    ``reset(options={"start": (x, y), "target": (x, y)})`` [m] sets the pair
    instead. All randomness comes from ``self.np_random``: each reset draws one
    integer from it to seed the xoshiro state of the compiled samplers.

    ## Episode End

    Terminated when the target is reached (reward +0.4, ``info["is_success"]``
    True) or a joint leaves its limits (reward -0.4). Truncated by Gymnasium's
    ``TimeLimit``: ``gymnasium.make`` applies the registered
    ``max_episode_steps`` = round(task.max_time / task.dt) of the default config
    (200 steps, 4 s at 0.02 s); ``gymnasium.make(..., max_episode_steps=N)``
    overrides it. The step count of task.max_time at this env's dt is
    ``env.unwrapped.max_time_steps``: pass it as ``max_episode_steps`` when dt or
    task.max_time differ from the defaults (e.g. 400 at dt = 0.01 s). The class
    made directly has no step limit.

    ``info``: ``reset`` gives {"start": hand (x, y), "target": (x, y)} as float64
    arrays [m]; ``step`` gives {"is_success": True when this step reached the
    target}, so Stable-Baselines3's success rate and ``EvalCallback`` work.

    ## Rendering

    ``render_mode="rgb_array"``: ``render()`` returns a (320, 600, 3) uint8
    frame (``rendering.HEIGHT``, ``rendering.WIDTH``), the arm over the visual field beside the 5 x 5 sensor image, drawn
    like the animation of ``handreach figures``. ``render_mode="human"``: the
    same frame in a matplotlib window at every reset and step; it needs an
    interactive matplotlib backend (a display) and raises a one-line error
    otherwise. ``metadata["render_fps"]`` = 1 / dt, so
    ``gymnasium.wrappers.RecordVideo`` plays in real time.

    ## Arguments

    - ``config``: a ``handreach.config.Config``, a dict {section: {key: value}}
      or a TOML path (default: the paper's settings). The environment steps the
      paper's arm and reward rule: a config with an actuator lag, motor noise or a
      stopping dwell is refused (``UNSUPPORTED``); sensor, joint-speed and arm
      settings are simulated.
    - ``obs_mode``: "inputs" (the 65 network inputs) or "raw" (the 8 state values).
    - ``start_radius``: half-width of the start square around the target [m].
    - ``dt``: integration step [s] (overrides task.dt).
    - ``render_mode``: None, "rgb_array" or "human".

    ```python
    import gymnasium, handreach
    env = gymnasium.make("HandReach-v0", config={"task": {"max_time": 2.0}}, max_episode_steps=100)
    ```

    ## Version History

    - v0: the paper's task; the step limit moved from the env into the
      registration's ``TimeLimit``; ``info["is_success"]``; rendering.
    """

    # render_fps: 1 / task.dt of the default config here; each instance has 1 / its own dt.
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 1.0 / Config().task.dt}

    def __init__(self, config=None, *, obs_mode: str = "inputs",
                 start_radius: float | None = None, dt: float | None = None, render_mode: str | None = None):
        check_render_mode(render_mode, RENDER_MODES)
        self.config, self._mode, self.start_radius = resolve_settings(config, obs_mode, start_radius, dt)
        self.obs_mode = obs_mode
        self.dt = self.config.task.dt
        self.max_time_steps = self.config.max_steps
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self.render_mode = render_mode
        self._window = None
        if render_mode == "human":
            from .rendering import HumanWindow
            self._window = HumanWindow(self.metadata["render_fps"])
        self._hp = self.config.task_params()
        self._p = self.config.arm_params()
        self.observation_space = observation_space(self.config, self._mode)
        self.action_space = action_space()
        self._state = np.zeros(4)
        self._targets = np.zeros((1, 2))
        self._scratch = np.zeros(4)
        self._x = np.zeros(self.config.n_inputs)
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
        """Steps since the last reset."""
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
            if not _kernels.reset_arm(self._state, self._targets, 0, self.start_radius, rng, self._hp, self._p):
                raise HandreachError(NO_START.format(radius=self.start_radius))
        self._steps = 0
        if self.render_mode == "human":
            self.render()
        return self._observe(), {"start": np.array(self.hand), "target": self._targets[0].copy()}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise HandreachError(f"action {action!r}: expected 2 finite values in [-1, 1]")
        tx, ty = self._targets[0]
        outcome, reward = _kernels.env_step(self._state, tx, ty, a[0], a[1], self.dt, self._mode, self._hp,
                                            self._p, self._scratch, self._x, self._obs)
        self._steps += 1
        if self.render_mode == "human":
            self.render()
        return (self._obs.copy(), float(reward), outcome != task_core.CONTINUE, False,
                {"is_success": outcome == task_core.REACHED})

    def render(self):
        """The frame (rgb_array), or show it in the window (human); see the class docstring."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with "
                            "render_mode='rgb_array' or 'human'")
            return None
        from .rendering import draw_frame
        frame = draw_frame(self._state, self.target, self._p, t=self._steps * self.dt)
        if self.render_mode == "rgb_array":
            return frame
        self._window.show(frame)
        return None

    def close(self):
        if self._window is not None:
            self._window.close()

    def _observe(self) -> np.ndarray:
        tx, ty = self._targets[0]
        _kernels.observe(self._state, tx, ty, self._mode, self._hp.sensor, self._p, self._x, self._obs)
        return self._obs.copy()
