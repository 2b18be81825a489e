"""The paper's task as Gymnasium environments.

``HandReach-v0`` is registered when ``handreach`` is imported, so
``gymnasium.make("HandReach-v0")`` works after ``import handreach``, and
``gymnasium.make("handreach:HandReach-v0")`` works without it (Gymnasium 1.x
imports the module named before the colon; it has no plugin entry points any
more). ``gymnasium.make_vec("HandReach-v0", num_envs=N)`` gives
``HandReachVectorEnv``, which steps all N arms in one compiled call.

The registration's ``max_episode_steps`` is the task's limit, ``TASK_STEPS`` = 200
(the paper's 4 s at 0.02 s). ``gymnasium.make`` consumes it, or the caller's
``max_episode_steps``, for its ``TimeLimit``, the one place that truncates: the env
it makes has no limit of its own. ``gymnasium.make_vec`` passes it to
``HandReachVectorEnv``, which truncates itself. A config with another task.max_time
or dt needs ``max_episode_steps=config.max_steps`` given to either: a registration
cannot follow the config it is made with.

The classes are imported on first use, so registering costs only the
Gymnasium import (numba and the core load when an environment is made).
"""
ENV_ID = "HandReach-v0"
# Config().max_steps, written out: registering must not import the config (and its compiled core).
TASK_STEPS = 200

__all__ = ["ENV_ID", "TASK_STEPS", "HandReachEnv", "HandReachVectorEnv", "register_envs"]


def register_envs():
    """Register ``HandReach-v0`` (single and vector entry points), once."""
    import gymnasium
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="handreach.rl.hand_reach:registered_env",
                           vector_entry_point="handreach.rl.vector:HandReachVectorEnv",
                           max_episode_steps=TASK_STEPS)


def __getattr__(name):
    if name == "HandReachEnv":
        from .hand_reach import HandReachEnv
        return HandReachEnv
    if name == "HandReachVectorEnv":
        from .vector import HandReachVectorEnv
        return HandReachVectorEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
