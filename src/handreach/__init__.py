"""handreach: a two-link arm that learns to reach a seen target by reinforcement
learning alone (Shibata, Sugisaka & Ito). See README.md and docs/."""

__version__ = "0.1.0"

from .envs import register_envs as _register_envs

_register_envs()  # HandReach-v0 for gymnasium.make; only imports Gymnasium
