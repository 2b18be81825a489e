"""What a long wait is doing and how far it is, on stderr, on a terminal and off it.

Two kinds of wait, each off when ``enabled`` is false:

- ``Progress(label, total, unit)``: counted work (reaches, trials, pairs). On a
  terminal a tqdm bar; off it (a log file, CI, a pipe), one line per tenth of the
  total, each tenth printed once, with the count, the elapsed time and the time
  left at the rate so far::

      evaluate: 300/1,000 reaches (30%), 2.1 s, about 4.9 s left

- ``Waiting(label)``: work with no count (a numba compile). Silent when it ends
  within ``after_s``; past that it says what it is doing and how long it has
  taken: on a terminal one line whose seconds tick, off it a line at the start,
  one every ``every_s`` and one at the end::

      evaluate: compiling the reach and its metrics (once; numba caches it) ... 12 s

Both are context managers; leaving them on an exception prints no "done" line.
"""
from __future__ import annotations

import sys
import threading
import time


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):   # no isatty, or a closed stream
        return False


def _seconds(s: float) -> str:
    """A duration in words a reader takes in at a glance: 2.1 s, 48 s, 3 min 05 s."""
    if s < 10:
        return f"{s:.1f} s"
    if s < 60:
        return f"{s:.0f} s"
    minutes, seconds = divmod(int(round(s)), 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class Progress:
    """Counted work on stderr: a tqdm bar on a terminal, one line per tenth off it.

    Parameters
    ----------
    label : str
        What is being done, the line's first word(s) (e.g. ``"evaluate"``).
    total : int
        How many units the whole job has; 0 shows nothing.
    unit : str
        The unit's name, singular (``"reach"``); lines say it in the plural.
    enabled : bool
        False: show nothing.
    done : int
        Units already done when it starts (a resumed run).
    stream : file, optional
        Where to write (default: ``sys.stderr`` at the time of the call).
    unit_scale : bool
        Let tqdm write 12.3k for 12,300.
    """

    def __init__(self, label: str, total: int, unit: str = "item", *, enabled: bool = True, done: int = 0,
                 stream=None, unit_scale: bool = False):
        self.label, self.total, self.unit, self.unit_scale = label, int(total), unit, unit_scale
        self.enabled = bool(enabled) and self.total > 0
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.enabled and _is_tty(self.stream)
        self.bar = None
        self.done = self.start_done = int(done)
        self.printed_tenth = (10 * self.done) // self.total if self.total else 0
        self.t0 = time.perf_counter()

    def __enter__(self) -> "Progress":
        self.start()
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def start(self, done: int | None = None) -> None:
        """Start the clock (and the bar) now: rates and the time left count from here,
        e.g. once a compile is over."""
        if done is not None:
            self.done = self.start_done = int(done)
        self.t0 = time.perf_counter()
        if self.tty and self.bar is None:
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, initial=self.done, desc=self.label, unit=self.unit,
                            unit_scale=self.unit_scale, file=self.stream, dynamic_ncols=True, smoothing=0.1)

    def update(self, done: int, note: str = "") -> None:
        """``done`` units are complete (a count, not an increment); ``note``: a few words
        shown after the count (e.g. ``"recent success 42.0%"``)."""
        if not self.enabled:
            return
        self.done = int(done)
        if self.bar is not None:
            self.bar.update(self.done - self.bar.n)
            if note:
                self.bar.set_postfix_str(note, refresh=False)
            return
        if self.tty:
            return   # start() not called yet: nothing to draw into
        tenth = (10 * self.done) // self.total
        if tenth > self.printed_tenth:
            self.printed_tenth = tenth
            print(self.line(note), file=self.stream, flush=True)

    def line(self, note: str = "") -> str:
        """The off-terminal line for the count so far."""
        elapsed = time.perf_counter() - self.t0
        text = (f"{self.label}: {self.done:,}/{self.total:,} {_plural(self.unit)} "
                f"({100 * self.done // self.total}%), {_seconds(elapsed)}")
        new = self.done - self.start_done
        if 0 < new and self.done < self.total:
            text += f", about {_seconds(elapsed / new * (self.total - self.done))} left"
        return text + (f"; {note}" if note else "")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _plural(unit: str) -> str:
    if unit.endswith(("s", "x", "ch", "sh")):
        return unit + "es"
    return unit + "s"


class Waiting:
    """A wait with no count (a numba compile) on stderr, once it takes over ``after_s``.

    Parameters
    ----------
    label : str
        What is being done (e.g. ``"evaluate: compiling the reach and its metrics"``).
    hint : str
        A few words in parentheses after the label (e.g. ``"once; numba caches it"``).
    enabled : bool
        False: show nothing.
    after_s : float
        Say nothing if the wait ends within this many seconds (a warm cache).
    every_s : float
        Off a terminal, a "still" line this often [s]; on one, the seconds tick each second.
    stream : file, optional
        Where to write (default: ``sys.stderr`` at the time of the call).
    """

    def __init__(self, label: str, hint: str = "", *, enabled: bool = True, after_s: float = 2.0,
                 every_s: float = 30.0, stream=None):
        self.label, self.hint = label, hint
        self.enabled, self.after_s, self.every_s = bool(enabled), float(after_s), float(every_s)
        self.stream = sys.stderr if stream is None else stream
        self.tty = _is_tty(self.stream)
        self.shown = False
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = None
        self.t0 = time.perf_counter()

    def _head(self) -> str:
        return self.label + (f" ({self.hint})" if self.hint else "")

    def __enter__(self) -> "Waiting":
        self.t0 = time.perf_counter()
        if self.enabled:
            # daemon: a wait that never ends (a killed process) does not hold the interpreter
            self._thread = threading.Thread(target=self._run, name="handreach-waiting", daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        if self._stop.wait(self.after_s):
            return
        interval = 1.0 if self.tty else self.every_s
        while True:
            elapsed = time.perf_counter() - self.t0
            with self._lock:
                if self._stop.is_set():
                    return
                if self.tty:
                    # padded: a shorter figure (9.9 s -> 10 s) leaves no old character behind
                    self.stream.write(f"\r{self._head()} ... {_seconds(elapsed):<12}")
                elif not self.shown:
                    self.stream.write(f"{self._head()} ...\n")
                else:
                    self.stream.write(f"{self.label}: still at it, {_seconds(elapsed)} so far\n")
                self.stream.flush()
                self.shown = True
            if self._stop.wait(interval):
                return

    def __exit__(self, exc_type, *exc) -> bool:
        self._stop.set()
        with self._lock:   # the thread writes nothing after this
            if self.shown:
                elapsed = _seconds(time.perf_counter() - self.t0)
                if self.tty:
                    end = f" done in {elapsed}\n" if exc_type is None else "\n"
                    self.stream.write(f"\r{self._head()} ...{end}")
                elif exc_type is None:
                    self.stream.write(f"{self.label}: done in {elapsed}\n")
                self.stream.flush()
        return False
