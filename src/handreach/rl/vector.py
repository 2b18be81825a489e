"""``HandReach-v0`` for many arms at once: a ``gymnasium.vector.VectorEnv`` that
steps every arm in one compiled call (``env_step.step_arms``)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..config import Config
from ..core import task as task_core
from ..errors import HandreachError
from ..core import env_step
from .hand_reach import (NO_START, RESET_OPTIONS, action_space, check_motor_noise, check_render_mode, episode_limit,
                         given_pair, observation_space, reset_options, resolve_settings, seed_stream)

VECTOR_RESET_OPTIONS = ("reset_mask",) + RESET_OPTIONS


class HandReachVectorEnv(VectorEnv):
    """``num_envs`` independent copies of ``HandReachEnv`` (same spaces, units,
    reward, settings and variants; see its docstring) stepped in one compiled call.

    Arm i behaves exactly as ``gymnasium.make("HandReach-v0")`` reset with seed
    ``seed + i`` inside ``gymnasium.vector.SyncVectorEnv``: each arm has its own
    ``np.random.Generator`` (``self.np_random_arms[i]``) and, from it, its own
    episode stream of targets, starts and motor noise; autoreset is Gymnasium's
    default next-step mode (``metadata["autoreset_mode"]``): the step after an
    arm terminates or truncates resets it, ignores its action, and returns its
    first observation with reward 0 and both flags false. Arms are truncated by
    this env itself (Gymnasium has no vector ``TimeLimit``) after
    ``max_episode_steps`` steps: made directly, by default task.max_time / dt of
    the config; made by ``gymnasium.make_vec``, the registration's 200 unless
    given, as ``gymnasium.make``'s ``TimeLimit``.

    ``reset(seed=s)`` seeds arm i with s + i (a list gives one seed per arm);
    ``options`` may hold ``"reset_mask"`` (bool array, (num_envs,)) to reset only
    some arms, and ``"start"`` / ``"target"`` arrays (num_envs, 2) [m] to set
    the pairs (each checked as ``HandReachEnv.reset`` checks one: no start
    equal to its target); another key is refused.

    Infos have the keys and masks ``SyncVectorEnv`` builds from the single
    env's infos: after ``reset``, "start" and "target" ((num_envs, 2) float64
    [m]) with "_start", "_target" marking the arms reset; after ``step``,
    "is_success" (bool) with "_is_success" marking the arms that stepped, and
    "start", "target" for the arms autoreset on this step. ``torques`` are the
    commanded torques [N m] of the last step.

    With ``task.clock_seen`` each arm's observation carries its own time since its reset, as
    ``HandReachEnv``'s does.

    ``render_mode="rgb_array"``: ``render()`` returns one frame per arm (a tuple,
    as ``SyncVectorEnv`` does), each as ``HandReachEnv.render`` draws it.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1.0 / Config().task.dt,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, config=None, *, obs_mode: str = "inputs",
                 start_radius: float | None = None, dt: float | None = None,
                 max_episode_steps: int | None = None, motor_noise: bool = True, render_mode=None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise HandreachError(f"num_envs = {num_envs!r}: must be a whole number of at least 1")
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.config, self._mode, self.start_radius = resolve_settings(config, obs_mode, start_radius, dt)
        self.obs_mode = obs_mode
        self.num_envs = int(num_envs)
        self.dt = self.config.task.dt
        self.max_steps = episode_limit(max_episode_steps, self.config)
        self.motor_noise = check_motor_noise(motor_noise)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self._params = self.config.rollout_params(self.dt)
        self._p = self.config.arm_params()
        self.single_observation_space = observation_space(self.config, self._mode)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self.np_random_arms = [None] * n
        self._arms = env_step.make_arms(n, self.single_observation_space.shape[0], self.config.n_inputs)
        self._autoreset = np.zeros(n, np.bool_)

    @property
    def states(self) -> np.ndarray:
        """(num_envs, 4): theta1, theta2 [rad], dtheta1, dtheta2 [rad/s], a copy."""
        return self._arms.states.copy()

    @property
    def targets(self) -> np.ndarray:
        """(num_envs, 2) [m], a copy."""
        return self._arms.targets.copy()

    @property
    def torques(self) -> np.ndarray:
        """(num_envs, 2) commanded torques [N m] of the last step, clip(a, -1, 1) tau_max (before
        motor noise and the actuator), a copy; an arm reset on that step keeps its previous ones."""
        return self._arms.torques.copy()

    @property
    def noise_states(self) -> np.ndarray:
        """(num_envs, 4) uint64: each arm's episode stream (``HandReachEnv.noise_state``), a copy."""
        return self._arms.rngs.copy()

    def _draw_rngs(self, mask):
        """One integer from each masked arm's generator seeds its episode stream, as in ``HandReachEnv.reset``."""
        for i in np.flatnonzero(mask):
            if self.np_random_arms[i] is None:
                self.np_random_arms[i], _ = seeding.np_random(None)
            self._arms.rngs[i] = seed_stream(self.np_random_arms[i])

    def reset(self, *, seed=None, options=None):
        return self._reset(seed, options, equal=False)

    def _reset(self, seed, options, equal):
        """``reset``; ``equal`` lets a start equal its target, as a pairs file may
        (``pairs.check_pair``), so that ``reach_pairs`` reaches every pair ``Policy.reach`` does."""
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise HandreachError(f"reset seed: a list of {len(seeds)} seeds for {n} arms")
        options = dict(reset_options(options, VECTOR_RESET_OPTIONS))
        mask = options.pop("reset_mask", None)
        mask = np.ones(n, np.bool_) if mask is None else np.asarray(mask)
        if mask.shape != (n,) or mask.dtype != np.bool_:
            raise HandreachError(f"options['reset_mask']: expected a bool array of shape ({n},)")
        if ("start" in options) != ("target" in options):
            raise HandreachError("reset options: give both 'start' and 'target' arrays (num_envs, 2) in m, or neither")
        pairs = None
        if "start" in options:
            starts = np.asarray(options["start"], dtype=float)
            targets = np.asarray(options["target"], dtype=float)
            if starts.shape != (n, 2) or targets.shape != (n, 2):
                raise HandreachError(f"options 'start' and 'target': expected arrays of shape ({n}, 2) in m")
            pairs = {i: given_pair(starts[i], targets[i], self._p, f"reset options, arm {i}", equal)
                     for i in np.flatnonzero(mask)}
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self.np_random_arms[i] is None:
                self.np_random_arms[i], _ = seeding.np_random(seeds[i])
        self._draw_rngs(mask)
        tp = self._params.task
        if pairs is not None:
            for i, pair in pairs.items():
                env_step.place_arm(self._arms, i, *pair, self._mode, tp.sensor, self._p)
        elif not env_step.reset_arms(mask, self._arms, self.start_radius, self._mode, tp, self._p):
            raise HandreachError(NO_START.format(radius=self.start_radius))
        self._arms.terminated[mask] = False
        self._arms.truncated[mask] = False
        self._autoreset[mask] = False
        return self._arms.obs.copy(), self._reset_infos(mask, {})

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise HandreachError(f"actions: expected shape ({self.num_envs}, 2), got shape {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise HandreachError(f"actions: {int(bad.sum())} value(s) not finite, the first at arm {i}, joint {j} "
                                 f"({a[i, j]}); expected finite values in [-1, 1]")
        arms = self._arms
        self._draw_rngs(self._autoreset)
        if not env_step.step_arms(a, self._autoreset, arms, self.start_radius, self.dt, self.max_steps, self._mode,
                                  self._params, self._p, self.motor_noise):
            raise HandreachError(NO_START.format(radius=self.start_radius))
        infos = {}
        stepped = ~self._autoreset
        if stepped.any():
            infos["is_success"] = arms.outcomes == task_core.REACHED
            infos["_is_success"] = stepped
        self._reset_infos(self._autoreset, infos)
        self._autoreset = arms.terminated | arms.truncated
        return (arms.obs.copy(), arms.rewards.copy(), arms.terminated.copy(), arms.truncated.copy(), infos)

    def render(self):
        """One (320, 600, 3) uint8 frame per arm (``render_mode="rgb_array"``), as a tuple; None otherwise."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        from .rendering import draw_frame
        arms = self._arms
        return tuple(draw_frame(arms.states[i], arms.targets[i], self._p, t=arms.steps[i] * self.dt)
                     for i in range(self.num_envs))

    def _reset_infos(self, mask, infos):
        """The single env's reset info of the arms in ``mask``, batched as ``SyncVectorEnv`` does."""
        if mask.any():
            starts = np.empty((self.num_envs, 2))
            env_step.hand_positions(self._arms.states, mask, self._p, starts)
            infos["start"], infos["_start"] = starts, mask.copy()
            infos["target"], infos["_target"] = np.where(mask[:, None], self._arms.targets, 0.0), mask.copy()
        return infos
