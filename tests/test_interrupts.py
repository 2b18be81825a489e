"""Ctrl-C and SIGTERM at any moment: never an exception inside a compile; from the command
line, exit 128 + signal with one line and a folder that resumes to the uninterrupted run."""
import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from handreach.runtime import interrupts
from helpers import assert_same_run

TRAIN = [sys.executable, "-m", "handreach", "train"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def _python(code: str):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


# ---- the mechanism ------------------------------------------------------------------------------

@pytest.mark.parametrize("arguments, name", [
    (["train", "--trials", "200"], "train"),
    (["--quiet", "evaluate", "RUN"], "evaluate"),
    (["--version"], ""),
    ([], ""),
])
def test_the_command_name_is_the_first_argument_not_an_option(arguments, name):
    assert interrupts.command_name(arguments) == name


def test_from_the_api_a_signal_is_recorded_and_raises_nothing():
    before = signal.getsignal(signal.SIGINT)
    with interrupts.watching():
        signal.raise_signal(signal.SIGINT)     # Python's own handler would raise KeyboardInterrupt here
        with interrupts.exit_at_once(lambda name: "never printed"):
            signal.raise_signal(signal.SIGTERM)   # the API never exits the caller's process
        assert interrupts.take() == signal.SIGTERM
        assert interrupts.pending() is None
    assert signal.getsignal(signal.SIGINT) is before


def test_from_the_command_line_a_signal_exits_at_once_with_one_line():
    done = _python("import signal, sys; from handreach.runtime import interrupts\n"
                   "interrupts.install('demo')\n"
                   "signal.raise_signal(signal.SIGTERM)\n"
                   "print('went on')")
    assert done.returncode == 143
    assert done.stderr == "handreach demo: interrupted by SIGTERM\n"
    assert "went on" not in done.stdout


def test_a_signal_inside_a_write_exits_when_the_write_is_whole(tmp_path):
    target = tmp_path / "out.txt"
    done = _python("import signal; from handreach.runtime import interrupts, files\n"
                   "interrupts.install('demo')\n"
                   "real = files._write_replacing\n"
                   "def hit(path, data):\n"
                   "    signal.raise_signal(signal.SIGINT)\n"
                   "    real(path, data)\n"
                   "    print('written')\n"
                   "files._write_replacing = hit\n"
                   f"files.atomic_write_text({str(target)!r}, 'whole')\n"
                   "print('went on')")
    assert done.returncode == 130, done.stderr
    assert done.stdout == "written\n" and done.stderr == "handreach demo: interrupted by SIGINT\n"
    assert target.read_text() == "whole"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]   # no temporary left


def _gymnasium_that_signals(tmp_path, signum) -> dict:
    """An environment whose first path holds a ``gymnasium`` that signals its own process and
    waits: the signal then lands, every time, while ``import handreach`` imports Gymnasium (about
    half a second of a real start, before ``cli.main`` runs)."""
    fake = tmp_path / "fake" / "gymnasium"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(f"import os, time\nos.kill(os.getpid(), {int(signum)})\ntime.sleep(30)\n")
    return dict(ENV, PYTHONPATH=os.pathsep.join([str(tmp_path / "fake"), os.environ.get("PYTHONPATH", "")]))


@pytest.mark.parametrize("launch", ["module", "script"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_import_handreach_loads_gymnasium_gives_the_one_line(tmp_path, launch, signum):
    command = {"module": [sys.executable, "-m", "handreach"],
               "script": [os.path.join(os.path.dirname(sys.executable), "handreach")]}[launch]
    if launch == "script" and not os.path.exists(command[0]):
        pytest.fail(f"no console script beside {sys.executable}: the package is not installed in this environment")
    out = tmp_path / "run"
    done = subprocess.run([*command, "train", "--trials", "200", "--out", str(out)], env=_gymnasium_that_signals(tmp_path, signum),
                          capture_output=True, text=True, timeout=60)
    name = signal.Signals(signum).name
    assert done.returncode == 128 + signum, done.stderr
    assert done.stderr == f"handreach train: interrupted by {name}\n"
    assert not out.exists()


def test_import_handreach_elsewhere_keeps_the_callers_handlers(tmp_path):
    # a script, a notebook or pytest that imports handreach: Ctrl-C stays Python's KeyboardInterrupt
    done = _python("import signal\n"
                   "before = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]\n"
                   "import handreach\n"
                   "assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == before\n")
    assert done.returncode == 0, done.stderr


def test_a_signal_acted_on_inside_deferred_does_not_exit_again():
    done = _python("import signal; from handreach.runtime import interrupts\n"
                   "interrupts.install('demo')\n"
                   "with interrupts.deferred():\n"
                   "    signal.raise_signal(signal.SIGINT)\n"
                   "    assert interrupts.take() == signal.SIGINT\n"
                   "print('went on')")
    assert done.returncode == 0, done.stderr
    assert done.stdout == "went on\n"


# ---- handreach train, cold numba cache, signal at a given moment ----------------------------------

def _catches_sigterm(pid: int) -> bool:
    """Whether the process has a handler for SIGTERM (Python has none of its own: the CLI's is on)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            caught = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(caught >> (signal.SIGTERM - 1) & 1)


def _wait_for_the_cli(proc):
    """Until ``handreach`` has installed its handlers: before that, in Python's start-up and
    imports, Python's own handler raises KeyboardInterrupt (no compile runs there)."""
    deadline = time.monotonic() + 120
    while not _catches_sigterm(proc.pid):
        assert proc.poll() is None and time.monotonic() < deadline, "the CLI never installed its handlers"
        time.sleep(0.005)


def _interrupt_train(tmp_path, name, delay=None, trials=600, signum=signal.SIGINT):
    """Start ``handreach train`` with an empty numba cache and send ``signum`` ``delay``
    seconds after the CLI is up, or when the learning loop's compile is announced (None).
    Returns (exit code, stderr lines, run folder)."""
    env = dict(ENV, NUMBA_CACHE_DIR=str(tmp_path / f"cache-{name}"))
    out = tmp_path / name
    proc = subprocess.Popen(TRAIN + ["--out", str(out), "--trials", str(trials), "--seed", "3"], env=env,
                            stderr=subprocess.PIPE, text=True)
    if delay is None:
        lines = []
        for line in proc.stderr:
            lines.append(line)
            if "compiling the learning loop" in line:
                break
        proc.send_signal(signum)
        _, rest = proc.communicate(timeout=300)
        err = "".join(lines) + rest
    else:
        _wait_for_the_cli(proc)
        time.sleep(delay)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=300)
    return proc.returncode, err.splitlines(), out


def _check_interrupted(returncode, lines, out, whole, signum=signal.SIGINT, trials=600):
    """Exit 128 + signal, no Traceback or ignored exception, a last line that tells the truth,
    and a folder that is either absent (nothing saved) or resumes to the whole run."""
    text = "\n".join(lines)
    name = signal.Signals(signum).name
    if returncode == 0:   # the signal came after the run had finished: nothing to check but a whole run
        assert_same_run(whole, out)
        return "finished"
    assert returncode == 128 + signum, text
    assert "Traceback" not in text and "Exception ignored" not in text, text
    last = lines[-1]
    assert last.startswith(f"handreach train: interrupted by {name}"), text
    if "after the run finished" in last:   # the signal came once the whole run was saved
        assert_same_run(whole, out)
        return "finished"
    if "nothing was saved" in last or last == f"handreach train: interrupted by {name}":   # before train() began
        assert not out.exists(), list(out.iterdir())
        return "nothing saved"
    assert "checkpoint saved" in last and f"handreach train --out {out} --resume" in last, text
    resumed = subprocess.run(TRAIN + ["--out", str(out), "--resume", "--quiet"], env=ENV,
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(whole, out)
    return "resumed"


@pytest.fixture(scope="module")
def whole_600(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "run"
    subprocess.run(TRAIN + ["--out", str(out), "--trials", "600", "--seed", "3", "--quiet"], env=ENV, check=True,
                   timeout=600)
    return out


def test_sigint_at_the_compile_notice_exits_130_with_its_checkpoint(tmp_path, whole_600):
    returncode, lines, out = _interrupt_train(tmp_path, "cut")
    assert _check_interrupted(returncode, lines, out, whole_600) == "resumed"
    assert "at trial 0" in lines[-1]


def test_sigterm_at_the_compile_notice_exits_143(tmp_path, whole_600):
    returncode, lines, out = _interrupt_train(tmp_path, "cut", signum=signal.SIGTERM)
    assert _check_interrupted(returncode, lines, out, whole_600, signum=signal.SIGTERM) == "resumed"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigint_as_soon_as_the_cli_is_up_exits_130_in_one_line(tmp_path, whole_600):
    """Early: the config's checks (they compile too) or the folder's first writes."""
    returncode, lines, out = _interrupt_train(tmp_path, "cut", delay=0.0)
    assert _check_interrupted(returncode, lines, out, whole_600) in ("nothing saved", "resumed")


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigint_at_thirty_random_moments_of_a_cold_start(tmp_path):
    """5,000 trials, SIGINT 0-8 s after the CLI is up: every phase of a cold start."""
    whole = tmp_path / "whole"
    subprocess.run(TRAIN + ["--out", str(whole), "--trials", "5000", "--seed", "3", "--quiet"], env=ENV,
                   check=True, timeout=600)
    moments = random.Random(15).sample(range(0, 800), 30)
    outcomes = []
    for k, centiseconds in enumerate(moments):
        returncode, lines, out = _interrupt_train(tmp_path, f"cut{k}", delay=centiseconds / 100, trials=5000)
        outcomes.append(_check_interrupted(returncode, lines, out, whole, trials=5000))
    assert len(outcomes) == 30


# ---- a signal once the run is saved: the line says so ------------------------------------------

_HOOKS = {   # where SIGINT lands, each after the last checkpoint and train.json are written
    "as the loop's signal is taken": "from handreach.runtime import interrupts as owner\n"
                                     "real = owner.take\n"
                                     "owner.take = lambda: (real(), signal.raise_signal(signal.SIGINT))[0]\n",
    "as the lock is released": "from handreach.runtime.files import FolderLock as owner\n"
                               "real = owner.release\n"
                               "owner.release = lambda self: (signal.raise_signal(signal.SIGINT), real(self))[1]\n",
    "as the last line is made": "import handreach.learners as owner\n"
                                "real = owner.summary_line\n"
                                "owner.summary_line = lambda t: (signal.raise_signal(signal.SIGINT), real(t))[1]\n",
}


def _train_with_signal_at(out, hook: str, trials=600):
    """``handreach train`` in a subprocess patched by ``hook`` to raise SIGINT at one moment."""
    code = ("import signal, sys\n" + hook + "from handreach.cli import main\n"
            f"sys.exit(main(['train', '--out', {str(out)!r}, '--trials', '{trials}', '--seed', '3', '--quiet', "
            "'--n-eval', '0']))\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=ENV)


@pytest.mark.parametrize("moment", sorted(_HOOKS))
def test_a_signal_after_the_run_is_saved_says_it_finished(tmp_path, whole_600, moment):
    out = tmp_path / "run"
    done = _train_with_signal_at(out, _HOOKS[moment])
    assert done.returncode == 130, done.stderr
    assert done.stderr.splitlines() == [f"handreach train: interrupted by SIGINT after the run finished; "
                                        f"all 600 trials are saved in {out}"], done.stderr
    assert json.loads((out / "train.json").read_text())["finished"] is True
    assert_same_run(whole_600, out)
