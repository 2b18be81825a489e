"""handreach: a two-link arm that learns to reach a seen target by reinforcement
learning alone (Shibata, Sugisaka & Ito). See README.md and docs/.

The Python API (``handreach.api``)::

    import handreach
    run = handreach.train("runs/demo", {"training": {"trials": 50_000}})
    evaluation = handreach.evaluate(run, n=200)

``Config``, ``train``, ``evaluate``, ``Policy``, ``Run``, ``Evaluation`` and
``Table`` are imported on first use, so ``import handreach`` stays fast (it
loads neither numba nor the core; it registers ``HandReach-v0`` with Gymnasium).
"""
from typing import TYPE_CHECKING

from ._version import __version__

from .runtime.interrupts import install_for_command_line as _install_for_command_line

_install_for_command_line()  # the command line's Ctrl-C handler, before the Gymnasium import below

from .rl import register_envs as _register_envs  # noqa: E402

_register_envs()  # HandReach-v0 for gymnasium.make; only imports Gymnasium

# name -> module that defines it; loaded by __getattr__ on first access
_API = {"Config": "config", "Policy": "learning.policy", "train": "api", "evaluate": "api",
        "Run": "api", "Evaluation": "api", "Table": "api"}

__all__ = ["__version__", *_API]

if TYPE_CHECKING:  # what type checkers and IDEs see; at run time __getattr__ loads them lazily
    from .api import Evaluation, Run, Table, evaluate, train
    from .config import Config
    from .learning.policy import Policy
del TYPE_CHECKING   # a helper of this file, not a name of the package


def __getattr__(name):
    if name in _API:
        import importlib
        value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    # the public names and the submodules imported so far; no helpers, no dunders but __version__
    return sorted({name for name in globals() if not name.startswith("_")} | set(__all__))
