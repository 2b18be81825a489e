"""The paper's task as Gymnasium environments.

``HandReach-v0`` is registered when ``handreach`` is imported, so
``gymnasium.make("HandReach-v0")`` works after ``import handreach``, and
``gymnasium.make("handreach:HandReach-v0")`` works without it (Gymnasium 1.x
imports the module named before the colon; it has no plugin entry points any
more). ``gymnasium.make_vec("HandReach-v0", num_envs=N)`` gives
``HandReachVectorEnv``, which steps all N arms in one compiled call.

Episodes are truncated by Gymnasium's ``TimeLimit`` at the registered
``MAX_EPISODE_STEPS``: round(task.max_time / task.dt) of the default config,
4 s / 0.02 s = 200 (written out here so that registering imports no numba;
``tests/test_env.py`` checks it against ``Config().max_steps``).

The classes are imported on first use, so registering costs only the
Gymnasium import (numba and the core load when an environment is made).
"""
ENV_ID = "HandReach-v0"
MAX_EPISODE_STEPS = 200

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "HandReachEnv", "HandReachVectorEnv", "register_envs"]


def register_envs():
    """Register ``HandReach-v0`` (single and vector entry points), once."""
    import gymnasium
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="handreach.envs.hand_reach:HandReachEnv",
                           vector_entry_point="handreach.envs.vector:HandReachVectorEnv",
                           max_episode_steps=MAX_EPISODE_STEPS)


def __getattr__(name):
    if name == "HandReachEnv":
        from .hand_reach import HandReachEnv
        return HandReachEnv
    if name == "HandReachVectorEnv":
        from .vector import HandReachVectorEnv
        return HandReachVectorEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
