"""The paper's reaching task as a Gymnasium environment (``HandReach-v0``)."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..config import Config, as_config
from ..core import arm as arm_core
from ..core import rng as rng_core
from ..core import sensor as sensor_core
from ..core import task as task_core
from ..errors import HandreachError
from ..model.pairs import check_start_target
from ..core import env_step

OBS_MODES = ("inputs", "raw")


RENDER_MODES = ("rgb_array", "human")


def check_render_mode(render_mode, allowed):
    if render_mode is not None and render_mode not in allowed:
        raise HandreachError(f"render_mode = {render_mode!r} is not supported; allowed: None"
                             + "".join(f", {m!r}" for m in allowed))


class ResetNeeded(HandreachError, gym.error.ResetNeeded):
    """step() outside an episode: before the first reset() or after the episode ended.
    Also Gymnasium's own ``gymnasium.error.ResetNeeded`` (what its ``OrderEnforcing`` raises)."""


def resolve_settings(config, obs_mode, start_radius, dt):
    """Validated (config, obs mode code, start radius) shared by the single and the vector env.

    ``dt`` goes through the config so that its range check is the config's own. Every
    setting marked simulated (``config.setting``'s ``env``, ``core.task.plant_step``) is;
    one not marked is refused off its default.
    """
    config = as_config(config)
    config.refuse_in_env("HandReach-v0")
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
    mode = env_step.INPUTS if obs_mode == "inputs" else env_step.RAW
    return config, mode, float(radius)


def episode_limit(max_episode_steps, config: Config) -> int:
    """Steps after which an episode is truncated: ``max_episode_steps``, or by default
    task.max_time at the config's task.dt (``Config.max_steps``), as a learning trial."""
    if max_episode_steps is None:
        return config.max_steps
    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) \
            or max_episode_steps < 1:
        raise HandreachError(f"max_episode_steps = {max_episode_steps!r}: must be a whole number of at least 1 "
                             f"(default: task.max_time / task.dt = {config.max_steps})")
    return int(max_episode_steps)


def check_motor_noise(motor_noise) -> bool:
    if not isinstance(motor_noise, (bool, np.bool_)):
        raise HandreachError(f"motor_noise = {motor_noise!r}: allowed: True, False")
    return bool(motor_noise)


def observation_space(config: Config, mode: int) -> spaces.Box:
    if mode == env_step.INPUTS:
        return spaces.Box(0.0, 1.0, shape=(config.n_inputs,), dtype=np.float32)
    # task.clock_seen: the raw state is followed by the inputs' 10 clock fields (env_step.observe).
    extra = sensor_core.N_LOCAL if config.task.clock_seen else 0
    # Angles can leave [0, pi] by one step before the penalty ends the episode,
    # so the raw box is wide enough for that last observation. Joint speeds are
    # unbounded without task.velocity_clip.
    reach = config.arm.length1 + config.arm.length2
    v = config.task_params().velocity_limit
    low = [-math.pi, -math.pi, -v, -v, config.arm.base_x - reach, config.arm.base_y - reach, -1.0, -1.0] + [0.0] * extra
    high = [2 * math.pi, 2 * math.pi, v, v, config.arm.base_x + reach, config.arm.base_y + reach, 1.0, 1.0] + \
        [1.0] * extra
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


RESET_OPTIONS = ("start", "target")

# A step limit no episode reaches: the env's own truncation off (gymnasium.make's TimeLimit truncates).
NO_LIMIT = np.iinfo(np.int64).max


def reset_options(options, allowed=RESET_OPTIONS) -> dict:
    """``reset``'s options as a dict (None: empty), checked: a misspelt key would otherwise
    be ignored and give a random episode instead of the pair asked for."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise HandreachError(f"reset options = {options!r}: expected a dict with keys {', '.join(allowed)}, "
                             f"or None")
    for key in options:
        if key not in allowed:
            raise HandreachError(f"options key {key!r} is not allowed; allowed: {', '.join(allowed)}")
    return options


def given_pair(start, target, p, source="reset options", equal=False) -> tuple[float, float, float, float]:
    """(start_x, start_y, target_x, target_y) [m] from reset options, checked with the rule
    every pair is held to (``pairs.check_start_target``): a one-line HandreachError otherwise.

    A start equal to the target is refused too, unless ``equal``: it is the same point given
    twice, not a reach. A start that only touches the target stays allowed, as in a pairs
    file (the reach ends at once): it is how the reward at rest is set up on purpose."""
    hx, hy, tx, ty = check_start_target(start, target, p, source)
    if not equal and (hx, hy) == (tx, ty):
        raise HandreachError(f"{source}: start ({hx}, {hy}) equals target ({tx}, {ty}); allowed: "
                             f"a start apart from the target")
    return hx, hy, tx, ty


def seed_stream(np_random) -> np.ndarray:
    """An episode's xoshiro state, from one integer of the env's Gymnasium generator."""
    return rng_core.seed_state(int(np_random.integers(2**63)))


NO_START = ("reset: no valid start within start_radius = {radius} m of the drawn target in the task's start "
            "range (reachable, joints inside 0..pi, not touching); check the config's ranges and start_radius")


MASK64 = (1 << 64) - 1


def pcg64_words(generator, what: str) -> np.ndarray:
    """A PCG64 ``np.random.Generator``'s whole state as six uint64 (state and increment as
    64-bit halves, then its cached 32 bits): a plain array where numpy gives 128-bit ints.
    ``what`` names the generator in the one-line error for another bit generator."""
    bits = generator.bit_generator.state
    if bits["bit_generator"] != "PCG64":
        raise HandreachError(f"{what} is {bits['bit_generator']}, not PCG64")
    return np.array([bits["state"]["state"] >> 64, bits["state"]["state"] & MASK64, bits["state"]["inc"] >> 64,
                     bits["state"]["inc"] & MASK64, bits["has_uint32"], bits["uinteger"]], np.uint64)


def pcg64_generator(words) -> np.random.Generator:
    """The generator ``pcg64_words`` saved, in the state it was."""
    w = [int(v) for v in np.asarray(words, np.uint64)]
    if len(w) != 6:
        raise HandreachError(f"a PCG64 state has 6 words, not {len(w)}")
    generator = np.random.Generator(np.random.PCG64())
    generator.bit_generator.state = {"bit_generator": "PCG64", "state": {"state": (w[0] << 64) | w[1],
                                     "inc": (w[2] << 64) | w[3]}, "has_uint32": w[4], "uinteger": w[5]}
    return generator


class HandReachEnv(gym.Env):
    """The two-link arm of Shibata, Sugisaka & Ito reaching a target it sees on a 5 x 5 sensor.

    ## Description

    A planar two-link arm (Table 1 of the paper: links 0.3 m and 2 kg each,
    shoulder at (-0.12, 0) m in the sensor frame, viscous joint friction) must
    bring its hand onto a target seen through a 5 x 5 visual sensor over
    0 <= x, y <= 0.3 m, from rest, with the paper's sparse reward. One step is
    one training step of ``handreach train`` without learning or exploration:
    the core's one plant/task step ``core.task.plant_step`` (effort cost, motor
    noise, actuator lag, RK4, joint-speed clip, the stopping rule), the
    network's inputs ``core.sensor.encode_inputs``, and at reset the training
    samplers ``core.task.sample_target`` / ``sample_start``. Every setting of
    the config is simulated as the learner runs it (``configs/human-like.toml``
    included).

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: torque_i = clip(a_i, -1, 1) * tau_max_i
    (``core.task.action_torque``), the command held for one step of ``dt`` s
    (default task.dt = 0.02 s). Actions are used in float64 as given: a float64
    action a = 2 clip(m, -0.5, 0.5) reproduces the network's torque for motion
    signal m exactly. With [actuator] the command reaches the joints through
    the actuator's lag, with [noise] plus motor noise, as in learning.

    | index | action          | range | torque                                 |
    |-------|-----------------|-------|----------------------------------------|
    | 0     | shoulder torque | -1..1 | a_0 * arm.tau_max1 (8 N m by default)  |
    | 1     | elbow torque    | -1..1 | a_1 * arm.tau_max2 (4 N m by default)  |

    ## Observation Space

    ``obs_mode="inputs"`` (default): ``Box(0, 1, (65,), float32)``, the paper's
    network inputs (``core.sensor``; another size with the config's [sensor],
    ``actuator.seen``, which adds the actuator's torques, ``stopping.seen``, which
    adds the time held on the target as a fraction of the dwell, or ``task.clock_seen``,
    which adds the time since the reset as a fraction of task.max_time, ``Config.n_inputs``;
    ``Box(0, 1, (75,), float32)`` with the clock alone):

    | index | meaning                                                                 | range |
    |-------|-------------------------------------------------------------------------|-------|
    | 0-24  | visual cells, index ix*5 + iy: (target + hand area) / cell area, at most 1 | 0..1  |
    | 25-34 | theta1 localised over [0, pi] rad (10 fields)                           | 0..1  |
    | 35-44 | theta2 localised over [0, pi] rad                                       | 0..1  |
    | 45-54 | dtheta1 localised over [-pi, pi] rad/s                                  | 0..1  |
    | 55-64 | dtheta2 localised over [-pi, pi] rad/s                                  | 0..1  |
    | then  | with ``actuator.seen``: each joint's applied torque over +-tau_max (20) | 0..1  |
    | then  | with ``stopping.seen``: the time held over the dwell, over [0, 1] (10)  | 0..1  |
    | last  | with ``task.clock_seen``: steps * dt / task.max_time over [0, 1] (10)   | 0..1  |

    The visual cells are 0.06 m squares over 0 <= x, y <= 0.3 m.

    The clock (``task.clock_seen``) codes t = elapsed_steps x dt [s] as t / task.max_time,
    clipped to [0, 1] (``core.task.clock_fraction``), over [0, 1]: at reset the first field
    is 1 and the others 0, at t = task.max_time (4 s) and after it the last is 1. It counts
    the env's steps at its own dt, so a policy evaluated at another dt (``handreach
    evaluate``'s task.eval_dt) sees the same seconds. It is the one time input of every
    learner: the paper's learner and its greedy rollouts code the same fields, and the PPO
    and SAC learners see it here (a policy trained on it is evaluated in this env with the
    run's config, so it sees the clock there too).

    ``obs_mode="raw"``: ``Box((8,), float32)``, the arm's state (the actuator's
    torques, state too under [actuator], are not in it), and with ``task.clock_seen``
    the clock's 10 fields after it, indices 8-17, as above (``Box((18,), float32)``):

    | index | name        | unit  | note                                                             |
    |-------|-------------|-------|------------------------------------------------------------------|
    | 0, 1  | theta1, 2   | rad   | 0..pi inside the limits (theta2: elbow flexion, clockwise from link 1) |
    | 2, 3  | dtheta1, 2  | rad/s | clipped to +-task.velocity_limit (pi); unbounded without task.velocity_clip |
    | 4, 5  | hand x, y   | m     | sensor frame, origin its bottom-left corner                      |
    | 6, 7  | target x, y | m     |                                                                  |

    ## Rewards

    Sparse, as in the paper (section 2.1): task.reward (+0.4) when the hand
    square touches the target square (|dx|, |dy| < task.touch_size = 0.06 m)
    with hand speed below task.speed_limit (0.06 sqrt(8) m/s); task.penalty
    (-0.4) when a joint angle leaves [0, pi]; 0 otherwise. With [effort] every
    step's reward is lowered by the cost of its command, w sum_i (tau_i /
    tau_max_i)^2 dt (``core.task.effort_cost``), as the learner's value pays it.

    ## Starting State

    From rest, the actuator at rest. The target is uniform in (0.03, 0.27)^2 m
    and the start uniform in the square of half-width ``start_radius`` [m]
    around the target, restricted to the start range of the task (-0.09..0.39
    m, inside the reach circle, not already touching). ``start_radius``
    defaults to curriculum.radius_max, the full range the paper's learner ends
    with. ``reset(options={"start": (x, y), "target": (x, y)})`` [m] sets the
    pair instead, checked with the rule of a pairs file
    (``pairs.check_pair``: finite, the hand within reach with both joints
    inside 0..pi, the target inside the visual field) and apart from the
    target (a start touching it is allowed: the reach ends at once, reward
    +0.4 at rest; one equal to it is refused). ``options`` is None or a dict
    with both keys or neither; another key (a misspelt "Start") is refused.

    All randomness comes from ``self.np_random``: each reset draws one integer
    from it to seed the episode's xoshiro stream (``core.rng``), which draws the
    reset's target and start (unless given) and then, step by step, the motor
    noise, exactly as the learner draws it (``core.task.noisy_torque``).
    ``noise_state`` is that stream's state.

    ## Episode End

    Terminated when the target is reached (reward +0.4, ``info["is_success"]``
    True) or a joint leaves its limits (reward -0.4). Under [stopping] the
    reach is rewarded only after the hand has stayed on the target below
    stopping.speed for stopping.dwell s, the rule the learner's stopping
    curriculum ends with (the environment has no trial count to schedule it by).
    Truncated after the episode's step limit, which exactly one thing sets:

    - ``gymnasium.make("HandReach-v0")``: Gymnasium's ``TimeLimit`` alone, after
      the registration's ``max_episode_steps`` = 200 (the paper's task.max_time
      / task.dt, 4 s at 0.02 s), or after N with ``gymnasium.make(...,
      max_episode_steps=N)``, longer or shorter (-1: no ``TimeLimit``, no
      limit). The env made there has no limit of its own
      (``env.unwrapped.max_episode_steps`` is None), and the registration's 200
      does not follow the config: a config with another task.max_time or dt
      needs ``max_episode_steps=config.max_steps`` (as ``handreach baseline``
      passes it).
    - ``HandReachEnv(...)`` made directly: the env itself, after its
      ``max_episode_steps``, by default task.max_time / dt of its own config
      (200 steps; 400 at dt = 0.01 s). Wrapping it in a ``TimeLimit`` adds a
      second limit: the shorter ends the episode.
    - ``gymnasium.make_vec``: ``HandReachVectorEnv`` itself (Gymnasium has no
      vector ``TimeLimit``), after the limit ``gymnasium.make`` would use: the
      registration's 200 or the given ``max_episode_steps``. Made directly, it
      truncates as this class made directly does.

    ``step()`` before the first ``reset()`` or after the episode ended raises
    ``ResetNeeded`` (a ``HandreachError`` and Gymnasium's ``ResetNeeded``)
    rather than moving an arm past its end. A truncation by ``gymnasium.make``'s
    ``TimeLimit`` is the wrapper's, which the env does not see: there, as for any
    Gymnasium env, a step after it goes on and ``TimeLimit`` reports it truncated.

    ``info``: ``reset`` gives {"start": hand (x, y), "target": (x, y)} as float64
    arrays [m]; ``step`` gives {"is_success": True when this step reached the
    target}, so Stable-Baselines3's success rate and ``EvalCallback`` work.

    ## Rendering

    ``render_mode="rgb_array"``: ``render()`` returns a (320, 600, 3) uint8
    frame (``rendering.HEIGHT``, ``rendering.WIDTH``), the arm over the visual
    field beside the 5 x 5 sensor image, drawn like the animation of
    ``handreach figures``. ``render_mode="human"``: the same frame in a
    matplotlib window at every reset and step; without a display (a
    non-interactive matplotlib backend) the env is made all the same, and the
    first frame that needs the window warns once in one line and frames are not
    shown. ``metadata["render_fps"]`` = 1 / dt, so
    ``gymnasium.wrappers.RecordVideo`` plays in real time.

    ## Arguments

    - ``config``: a ``handreach.config.Config``, a dict {section: {key: value}}
      or a TOML path (default: the paper's settings); every setting is simulated.
    - ``obs_mode``: "inputs" (the network inputs) or "raw" (the 8 state values).
    - ``start_radius``: half-width of the start square around the target [m].
    - ``dt``: integration step [s] (overrides task.dt).
    - ``max_episode_steps``: the env's own step limit, a whole number >= 1
      (default task.max_time / dt); under ``gymnasium.make`` the ``TimeLimit``'s
      instead, see Episode End.
    - ``motor_noise``: True (default) draws the config's [noise] in every step, as
      in learning; False steps without it (as evaluation without noise.in_evaluation).
    - ``render_mode``: None, "rgb_array" or "human".

    ```python
    import gymnasium, handreach
    env = gymnasium.make("HandReach-v0", config="configs/human-like.toml")   # 200-step episodes
    env = gymnasium.make("HandReach-v0", max_episode_steps=500)              # 500-step episodes
    ```

    ## Version History

    - v0: the paper's task; ``info["is_success"]``; rendering; every variant of
      the config simulated; under ``gymnasium.make`` the registration's
      ``max_episode_steps`` (200) and its ``TimeLimit`` the one step limit
      (before: the env's own task.max_time / dt, which a longer ``TimeLimit``
      could not lengthen); reset options with unknown keys or a start equal
      to the target refused; ``task.clock_seen``'s clock in the observation (off by default).
    """

    # render_fps: 1 / task.dt of the default config here; each instance has 1 / its own dt.
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 1.0 / Config().task.dt}

    def __init__(self, config=None, *, obs_mode: str = "inputs", start_radius: float | None = None,
                 dt: float | None = None, max_episode_steps: int | None = None, motor_noise: bool = True,
                 render_mode: str | None = None):
        check_render_mode(render_mode, RENDER_MODES)
        self.config, self._mode, self.start_radius = resolve_settings(config, obs_mode, start_radius, dt)
        self.obs_mode = obs_mode
        self.dt = self.config.task.dt
        self.max_episode_steps = episode_limit(max_episode_steps, self.config)
        self.motor_noise = check_motor_noise(motor_noise)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self.render_mode = render_mode
        self._window = None
        if render_mode == "human":
            from .rendering import HumanWindow
            self._window = HumanWindow(self.metadata["render_fps"])
        self._params = self.config.rollout_params(self.dt)
        self._p = self.config.arm_params()
        self.observation_space = observation_space(self.config, self._mode)
        self.action_space = action_space()
        self._arms = env_step.make_arms(1, self.observation_space.shape[0], self.config.n_inputs)
        self._stepping = np.zeros(1, np.bool_)     # step_arms' autoreset mask: never set here
        self._ended = "before"                     # None inside an episode

    # ---- what the arm is doing ---------------------------------------
    @property
    def state(self) -> np.ndarray:
        """(theta1, theta2 [rad], dtheta1, dtheta2 [rad/s]), a copy."""
        return self._arms.states[0].copy()

    @property
    def target(self) -> tuple[float, float]:
        return float(self._arms.targets[0, 0]), float(self._arms.targets[0, 1])

    @property
    def hand(self) -> tuple[float, float]:
        state = self._arms.states[0]
        return arm_core.hand_position(state[0], state[1], self._p)

    @property
    def applied_torque(self) -> np.ndarray:
        """The actuator's torques on the joints [N m], a copy: the command itself without [actuator]."""
        return self._arms.applied[0, :2].copy()

    @property
    def noise_state(self) -> np.ndarray:
        """The episode's xoshiro state (4 uint64 words), a copy: the next motor noise is drawn from it."""
        return self._arms.rngs[0].copy()

    @property
    def elapsed_steps(self) -> int:
        """Steps since the last reset."""
        return int(self._arms.steps[0])

    # ---- the whole state, for a training checkpoint ----------------------
    def get_state(self) -> dict:
        """Everything a step or a reset reads, as plain named arrays (``set_state`` puts it back):
        the arm's arrays, the episode's end (''  inside one) and the reset stream ``np_random``
        (PCG64: state and increment as 64-bit halves, then its cached 32 bits)."""
        state = {f"arms/{name}": np.array(value, copy=True) for name, value in zip(self._arms._fields, self._arms)}
        state.update(ended=np.array("" if self._ended is None else self._ended),
                     np_random=pcg64_words(self.np_random, "HandReachEnv.get_state: np_random"))
        return state

    def set_state(self, state: dict):
        """The state ``get_state`` gave, back in place (the same config's env)."""
        for name, value in zip(self._arms._fields, self._arms):
            saved = np.asarray(state[f"arms/{name}"])
            if saved.shape != value.shape:
                raise HandreachError(f"HandReachEnv.set_state: arms/{name} has shape {saved.shape}, "
                                     f"expected {value.shape}")
            value[...] = saved
        ended = str(state["ended"])
        self._ended = None if ended == "" else ended
        self.np_random = pcg64_generator(state["np_random"])

    # ---- Gymnasium API -------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = reset_options(options)
        if ("start" in options) != ("target" in options):
            raise HandreachError("reset options: give both 'start' and 'target' (x, y) in m, or neither")
        pair = given_pair(options["start"], options["target"], self._p) if "start" in options else None
        arms = self._arms
        arms.rngs[0] = seed_stream(self.np_random)
        tp = self._params.task
        if pair is not None:
            env_step.place_arm(arms, 0, *pair, self._mode, tp.sensor, self._p)
        elif not env_step.reset_arm(arms, 0, self.start_radius, self._mode, tp, self._p):
            raise HandreachError(NO_START.format(radius=self.start_radius))
        self._ended = None
        if self.render_mode == "human":
            self.render()
        return arms.obs[0].copy(), {"start": np.array(self.hand), "target": arms.targets[0].copy()}

    def step(self, action):
        if self._ended is not None:
            raise ResetNeeded("step() before reset(): call reset() first" if self._ended == "before" else
                              f"step() after the episode ended ({self._ended}): call reset() first")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise HandreachError(f"action {action!r}: expected 2 finite values in [-1, 1]")
        arms = self._arms
        limit = NO_LIMIT if self.max_episode_steps is None else self.max_episode_steps
        env_step.step_arms(a.reshape(1, 2), self._stepping, arms, self.start_radius, self.dt,
                           limit, self._mode, self._params, self._p, self.motor_noise)
        terminated, truncated = bool(arms.terminated[0]), bool(arms.truncated[0])
        outcome = int(arms.outcomes[0])
        if terminated or truncated:
            self._ended = (f"{task_core.OUTCOME_NAMES[outcome]} at step {arms.steps[0]}" if terminated else
                           f"truncated after max_episode_steps = {self.max_episode_steps} steps")
        if self.render_mode == "human":
            self.render()
        return arms.obs[0].copy(), float(arms.rewards[0]), terminated, truncated, \
            {"is_success": outcome == task_core.REACHED}

    def render(self):
        """The frame (rgb_array), or show it in the window (human); see the class docstring."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with "
                            "render_mode='rgb_array' or 'human'")
            return None
        from .rendering import draw_frame
        frame = draw_frame(self._arms.states[0], self.target, self._p, t=self.elapsed_steps * self.dt)
        if self.render_mode == "rgb_array":
            return frame
        self._window.show(frame)
        return None

    def close(self):
        if self._window is not None:
            self._window.close()


def registered_env(**kwargs) -> HandReachEnv:
    """``HandReach-v0``'s entry point: ``HandReachEnv(**kwargs)`` without a step limit of its own.

    ``gymnasium.make`` consumes its ``max_episode_steps`` (the registration's, or the
    caller's) for the ``TimeLimit`` it wraps around the env and never passes it on, so
    an own limit left in the env would end episodes at the shorter of the two.
    """
    env = HandReachEnv(**kwargs)
    env.max_episode_steps = None
    return env


# gymnasium.make reads the entry point's render modes from it (its HumanRendering fallback).
registered_env.metadata = HandReachEnv.metadata
