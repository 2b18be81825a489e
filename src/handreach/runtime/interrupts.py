"""How SIGINT and SIGTERM stop handreach: never by an exception raised from a signal handler.

An exception raised from a handler surfaces wherever the main thread happens to be.
Inside numba's compiler that is often a ctypes callback of llvmlite or an
``ObjectRef.__del__``, which swallow it (the compile then fails with another error,
or the signal is lost) or crash the process on its way out. So the handler here
never raises. It does one of two things:

- **exit at once** (the command line, while nothing is half-written): print the
  command's one line and leave with ``os._exit(128 + signum)``. Whatever is on disk
  is then what a kill would leave, which every writer here survives (atomic
  writes; a run folder is resumable at every moment). Only ``handreach``'s own
  command line turns this on (``install``): a Python session that calls the API
  keeps its process.
- **defer** (inside ``deferred()``, and always from the Python API): record the
  signal; the code asks ``pending()`` at its next safe point. Leaving the last
  ``deferred()`` block with a signal pending exits at once where that is on.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _State:
    def __init__(self):
        self.installed = False        # our handler is on (by the CLI or by ``watching``)
        self.cli = False              # installed by handreach's command line: exiting at once is allowed
        self.exit_line = None         # None: defer; else f(signal name) -> the line printed before exiting at once
        self.cleanup = None           # called before exiting at once (e.g. release a lock)
        self.pending = None
        self.previous = {}


_state = _State()


def exit_code(signum: int) -> int:
    return 128 + signum


def _exit_now(signum: int):
    line = _state.exit_line(signal.Signals(signum).name)
    try:
        if _state.cleanup is not None:
            _state.cleanup()
    finally:
        try:
            sys.stdout.flush()
        except Exception:   # a closed or broken stdout must not stop the exit
            pass
        try:
            print(line, file=sys.stderr, flush=True)
        finally:
            os._exit(exit_code(signum))


def _handle(signum, frame):
    _state.pending = signum
    if _state.exit_line is not None:
        _exit_now(signum)


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def install(command: str):
    """For ``handreach COMMAND``, from its first line: a signal exits at once with
    ``handreach COMMAND: interrupted by SIGNAL``, except inside ``deferred()``.
    ``uninstall()`` puts the previous handlers back (those from before the first
    ``install``, where ``install_for_command_line`` came first)."""
    if not _on_main_thread():
        return
    previous = {s: signal.signal(s, _handle) for s in SIGNALS}
    if _state.cli:
        previous = _state.previous
    _state.__init__()
    _state.installed = _state.cli = True
    _state.previous = previous
    _state.exit_line = lambda name: f"handreach {command}: interrupted by {name}"


def command_name(arguments) -> str:
    """The command's name in ``handreach``'s arguments: the first one not starting with '-'
    ('' where there is none, as for ``handreach --version``)."""
    return next((a for a in arguments if not a.startswith("-")), "").strip()


def _command_line_argv() -> list[str] | None:
    """The arguments after the command's name where this process is the ``handreach`` command
    line (its console script, ``python -m handreach`` or ``python -m handreach.cli``), else None."""
    argv, orig = sys.argv, getattr(sys, "orig_argv", [])
    if argv and os.path.basename(argv[0]).removesuffix(".exe") == "handreach":
        return argv[1:]
    if argv and argv[0] == "-m":   # runpy imports the package before it finds __main__
        for i, arg in enumerate(orig[:-1]):
            if arg == "-m":
                return argv[1:] if orig[i + 1] in ("handreach", "handreach.cli") else None
    return None


def install_for_command_line():
    """Called by ``import handreach`` before anything heavy: where this process is the
    ``handreach`` command line, ``install`` at once, so a Ctrl-C during the half second of
    importing Gymnasium gives the command's one line, not a ``KeyboardInterrupt`` traceback.
    Any other process that imports handreach (a notebook, pytest, a user's script) keeps
    its own handlers."""
    argv = _command_line_argv()
    if argv is not None:
        install(command_name(argv))


def uninstall():
    """The handlers from before ``install`` (the CLI called in-process, as tests do)."""
    if _on_main_thread() and _state.cli:
        for s, handler in _state.previous.items():
            signal.signal(s, handler)
    _state.__init__()


def finish():
    """The command line's own process, its command done and its exit code decided: a signal from
    here to the exit (the interpreter's teardown, which with torch loaded takes a while) is
    ignored. Else the handlers from before ``install`` (the defaults) would end the process by
    the signal, silently, its work whole on disk but its exit code and its one line lost."""
    if _on_main_thread() and _state.cli:
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
    _state.__init__()


def pending() -> int | None:
    """The signal received and not yet acted on, if any."""
    return _state.pending


def take() -> int | None:
    """The pending signal, now acted on by the caller (it is cleared)."""
    signum, _state.pending = _state.pending, None
    return signum


@contextmanager
def watching():
    """Make sure signals are recorded (not raised) while inside; restores the previous
    handlers afterwards where the CLI had not installed ours. Off the main thread,
    where Python allows no handler, nothing is recorded."""
    if _state.installed or not _on_main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handle) for s in SIGNALS}
    _state.installed = True
    _state.pending = None
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _state.__init__()


@contextmanager
def _mode(exit_line, cleanup):
    saved = _state.exit_line, _state.cleanup
    _state.exit_line, _state.cleanup = exit_line, cleanup
    try:
        yield
    finally:
        _state.exit_line, _state.cleanup = saved


@contextmanager
def deferred():
    """A signal inside is recorded; the code inside may act on it (``take()``). One left
    pending at the block's end exits at once there, where the enclosing mode does."""
    with _mode(None, None):
        yield
    if _state.pending is not None and _state.exit_line is not None:
        _exit_now(_state.pending)


@contextmanager
def exit_at_once(line, cleanup=None):
    """Where the CLI installed the handler: inside, a signal (or one already pending)
    runs ``cleanup``, prints ``line(signal_name)`` and exits at once. From the Python
    API signals stay recorded for ``pending()``."""
    if not _state.cli:
        yield
        return
    with _mode(line, cleanup):
        if _state.pending is not None:
            _exit_now(_state.pending)
        yield
