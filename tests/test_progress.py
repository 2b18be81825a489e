"""handreach.runtime.progress: what a long wait shows, on a terminal and off it (exact lines on a fake clock)."""
import io
import threading

import pytest

from handreach.runtime import progress
from handreach.runtime.progress import Progress, Waiting


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", c)
    return c


def test_off_a_terminal_one_line_per_tenth_with_the_time_left(clock):
    out = io.StringIO()
    with Progress("evaluate", 1000, "reach", stream=out) as bar:
        for done, now in ((50, 100.5), (100, 101.0), (150, 101.5), (300, 103.0), (1000, 110.0)):
            clock.now = now
            bar.update(done)
    assert out.getvalue().splitlines() == [
        "evaluate: 100/1,000 reaches (10%), 1.0 s, about 9.0 s left",
        "evaluate: 300/1,000 reaches (30%), 3.0 s, about 7.0 s left",   # 20 % at once: one line
        "evaluate: 1,000/1,000 reaches (100%), 10 s",
    ]


def test_a_resumed_count_rates_only_what_is_new_and_repeats_no_tenth(clock):
    out = io.StringIO()
    bar = Progress("train", 100, "trial", done=40, stream=out)
    bar.start()
    clock.now = 102.0
    bar.update(45)            # still in the fifth tenth, printed before the resume
    bar.update(50, note="recent success 12.5%")
    assert out.getvalue().splitlines() == [
        "train: 50/100 trials (50%), 2.0 s, about 10 s left; recent success 12.5%"]


def test_disabled_or_empty_shows_nothing(clock):
    out = Terminal()
    for bar in (Progress("x", 10, stream=out, enabled=False), Progress("x", 0, stream=out)):
        with bar:
            bar.update(10)
    assert out.getvalue() == ""


def test_on_a_terminal_a_bar_with_the_label_and_the_count():
    out = Terminal()
    with Progress("evaluate", 4, "reach", stream=out) as bar:
        bar.update(4)
    assert "evaluate" in out.getvalue() and "4/4" in out.getvalue()


def _wait_until_shown(waiting):
    event = threading.Event()
    while not waiting.shown:
        event.wait(0.01)


def test_a_short_wait_says_nothing():
    out = Terminal()
    with Waiting("compiling", after_s=60, stream=out):
        pass
    assert out.getvalue() == ""


def test_a_long_wait_off_a_terminal_says_what_and_then_how_long(clock):
    out = io.StringIO()
    with Waiting("evaluate: compiling", "once; numba caches it", after_s=0, stream=out) as waiting:
        _wait_until_shown(waiting)
        clock.now = 141.0
    assert out.getvalue().splitlines() == ["evaluate: compiling (once; numba caches it) ...",
                                           "evaluate: compiling: done in 41 s"]


def test_a_long_wait_on_a_terminal_ticks_in_one_line(clock):
    out = Terminal()
    with Waiting("compiling", after_s=0, stream=out) as waiting:
        _wait_until_shown(waiting)
        clock.now = 103.0
    text = out.getvalue()
    assert text.startswith("\rcompiling ... 0.0 s") and text.endswith("\rcompiling ... done in 3.0 s\n")
    assert text.count("\n") == 1


def test_a_wait_ended_by_an_error_prints_no_done_line(clock):
    out = io.StringIO()
    with pytest.raises(KeyError):
        with Waiting("compiling", after_s=0, stream=out) as waiting:
            _wait_until_shown(waiting)
            raise KeyError("x")
    assert out.getvalue() == "compiling ...\n"
