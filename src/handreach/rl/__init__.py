"""The paper's task as Gymnasium environments.

``HandReach-v0`` is registered when ``handreach`` is imported, so
``gymnasium.make("HandReach-v0")`` works after ``import handreach``, and
``gymnasium.make("handreach:HandReach-v0")`` works without it (Gymnasium 1.x
imports the module named before the colon; it has no plugin entry points any
more). ``gymnasium.make_vec("HandReach-v0", num_envs=N)`` gives
``HandReachVectorEnv``, which steps all N arms in one compiled call.

Episodes are truncated by the environments themselves, after task.max_time / dt
steps of their own config (200 for the paper's 4 s at 0.02 s) or their
``max_episode_steps``: the registration sets no limit, since a fixed one could
not follow a config given to ``gymnasium.make``.

The classes are imported on first use, so registering costs only the
Gymnasium import (numba and the core load when an environment is made).
"""
ENV_ID = "HandReach-v0"

__all__ = ["ENV_ID", "HandReachEnv", "HandReachVectorEnv", "register_envs"]


def register_envs():
    """Register ``HandReach-v0`` (single and vector entry points), once."""
    import gymnasium
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="handreach.rl.hand_reach:HandReachEnv",
                           vector_entry_point="handreach.rl.vector:HandReachVectorEnv")


def __getattr__(name):
    if name == "HandReachEnv":
        from .hand_reach import HandReachEnv
        return HandReachEnv
    if name == "HandReachVectorEnv":
        from .vector import HandReachVectorEnv
        return HandReachVectorEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
