"""``HandReach-v0`` for many arms at once: a ``gymnasium.vector.VectorEnv`` that
steps every arm in one compiled call (``_kernels.step_arms``)."""
from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..core import rng as rng_core
from ..core import task as task_core
from ..errors import HandreachError
from . import _kernels
from .hand_reach import NO_START, action_space, check_render_mode, observation_space, resolve_settings, start_state, target_point


class HandReachVectorEnv(VectorEnv):
    """``num_envs`` independent copies of ``HandReachEnv`` (same spaces, units,
    reward and settings; see its docstring) stepped in one compiled call.

    Arm i behaves exactly as ``gymnasium.make("HandReach-v0")`` (the env in
    Gymnasium's ``TimeLimit``) reset with seed ``seed + i`` inside
    ``gymnasium.vector.SyncVectorEnv``: each arm has its own
    ``np.random.Generator`` (``self.np_random_arms[i]``), and autoreset is
    Gymnasium's default next-step mode (``metadata["autoreset_mode"]``): the step
    after an arm terminates or truncates resets it, ignores its action, and
    returns its first observation with reward 0 and both flags false. Arms are
    truncated after ``max_episode_steps`` steps, as ``TimeLimit`` does (default:
    round(task.max_time / dt) of the config; ``gymnasium.make_vec`` passes the
    registered 200).

    ``reset(seed=s)`` seeds arm i with s + i (a list gives one seed per arm);
    ``options`` may hold ``"reset_mask"`` (bool array, (num_envs,)) to reset only
    some arms, and ``"start"`` / ``"target"`` arrays (num_envs, 2) [m] to set
    the pairs.

    Infos have the keys and masks ``SyncVectorEnv`` builds from the single
    env's infos: after ``reset``, "start" and "target" ((num_envs, 2) float64
    [m]) with "_start", "_target" marking the arms reset; after ``step``,
    "is_success" (bool) with "_is_success" marking the arms that stepped, and
    "start", "target" for the arms autoreset on this step.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, config=None, *, obs_mode: str = "inputs",
                 start_radius: float | None = None, dt: float | None = None,
                 max_episode_steps: int | None = None, render_mode=None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise HandreachError(f"num_envs = {num_envs!r}: must be a whole number of at least 1")
        check_render_mode(render_mode, ())
        self.config, self._mode, self.start_radius = resolve_settings(config, obs_mode, start_radius, dt)
        self.obs_mode = obs_mode
        self.num_envs = int(num_envs)
        self.dt = self.config.task.dt
        if max_episode_steps is None:
            max_episode_steps = self.config.max_steps
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) \
                or max_episode_steps < 1:
            raise HandreachError(f"max_episode_steps = {max_episode_steps!r}: must be a whole number of at least 1")
        self.max_steps = int(max_episode_steps)
        self._hp = self.config.task_params()
        self._p = self.config.arm_params()
        self.single_observation_space = observation_space(self.config, self._mode)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self.np_random_arms = [None] * n
        self._states = np.zeros((n, 4))
        self._targets = np.zeros((n, 2))
        self._steps = np.zeros(n, np.int64)
        self._obs = np.zeros((n,) + self.single_observation_space.shape, np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, np.bool_)
        self._truncated = np.zeros(n, np.bool_)
        self._outcomes = np.zeros(n, np.int64)
        self._autoreset = np.zeros(n, np.bool_)
        self._rngs = np.zeros((n, 4), np.uint64)

    @property
    def states(self) -> np.ndarray:
        """(num_envs, 4): theta1, theta2 [rad], dtheta1, dtheta2 [rad/s], a copy."""
        return self._states.copy()

    @property
    def targets(self) -> np.ndarray:
        """(num_envs, 2) [m], a copy."""
        return self._targets.copy()

    def _draw_rngs(self, mask):
        """One integer from each masked arm's generator seeds its xoshiro state, as in ``HandReachEnv.reset``."""
        for i in np.flatnonzero(mask):
            if self.np_random_arms[i] is None:
                self.np_random_arms[i], _ = seeding.np_random(None)
            self._rngs[i] = rng_core.seed_state(int(self.np_random_arms[i].integers(2**63)))

    def reset(self, *, seed=None, options=None):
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
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(n, np.bool_) if mask is None else np.asarray(mask)
        if mask.shape != (n,) or mask.dtype != np.bool_:
            raise HandreachError(f"options['reset_mask']: expected a bool array of shape ({n},)")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self.np_random_arms[i] is None:
                self.np_random_arms[i], _ = seeding.np_random(seeds[i])
        if ("start" in options) != ("target" in options):
            raise HandreachError("reset options: give both 'start' and 'target' arrays (num_envs, 2) in m, or neither")
        if "start" in options:
            starts = np.asarray(options["start"], dtype=float)
            targets = np.asarray(options["target"], dtype=float)
            if starts.shape != (n, 2) or targets.shape != (n, 2):
                raise HandreachError(f"options 'start' and 'target': expected arrays of shape ({n}, 2) in m")
            for i in np.flatnonzero(mask):
                self._states[i] = start_state(starts[i], self.config)
                self._targets[i] = target_point(targets[i])
            self._steps[mask] = 0
            x = np.zeros(self.config.n_inputs)
            for i in np.flatnonzero(mask):
                _kernels.observe(self._states[i], self._targets[i, 0], self._targets[i, 1], self._mode,
                                 self._hp.sensor, self._p, x, self._obs[i])
        else:
            self._draw_rngs(mask)
            if not _kernels.reset_arms(mask, self._rngs, self.start_radius, self._mode, self._hp, self._p,
                                       self._states, self._targets, self._steps, self._obs):
                raise HandreachError(NO_START.format(radius=self.start_radius))
        self._terminated[mask] = False
        self._truncated[mask] = False
        self._autoreset[mask] = False
        return self._obs.copy(), self._reset_infos(mask, {})

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2) or not np.all(np.isfinite(a)):
            raise HandreachError(f"actions: expected ({self.num_envs}, 2) finite values in [-1, 1], "
                                 f"got shape {a.shape}")
        self._draw_rngs(self._autoreset)
        if not _kernels.step_arms(a, self._autoreset, self._rngs, self.start_radius, self._mode, self.dt,
                                  self.max_steps, self._hp, self._p, self._states, self._targets, self._steps,
                                  self._obs, self._rewards, self._terminated, self._truncated, self._outcomes):
            raise HandreachError(NO_START.format(radius=self.start_radius))
        infos = {}
        stepped = ~self._autoreset
        if stepped.any():
            infos["is_success"] = self._outcomes == task_core.REACHED
            infos["_is_success"] = stepped
        self._reset_infos(self._autoreset, infos)
        self._autoreset = self._terminated | self._truncated
        return (self._obs.copy(), self._rewards.copy(), self._terminated.copy(), self._truncated.copy(), infos)

    def _reset_infos(self, mask, infos):
        """The single env's reset info of the arms in ``mask``, batched as ``SyncVectorEnv`` does."""
        if mask.any():
            starts = np.empty((self.num_envs, 2))
            _kernels.hand_positions(self._states, mask, self._p, starts)
            infos["start"], infos["_start"] = starts, mask.copy()
            infos["target"], infos["_target"] = np.where(mask[:, None], self._targets, 0.0), mask.copy()
        return infos
