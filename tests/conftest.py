"""Shared fixtures: small trained runs, made once per test session."""
import os
import time

# torch.compile's inductor compiles its C++ in a pool of subprocesses (one per core, each
# importing torch) unless told otherwise; scripts/test.sh already runs a pytest worker per
# core, so the pool only adds processes for no free core. Compiled in the worker itself, the
# same code (tests/test_gradient_controller.py's compiled rollout, a cold compile of ~30 s of CPU).
os.environ.setdefault("TORCHINDUCTOR_COMPILE_THREADS", "1")

import pytest

from handreach.config import Config
from handreach.learning.training import train

SMALL_TRIALS = 3000


@pytest.fixture(scope="session", autouse=True)
def sb3_log_folder(tmp_path_factory):
    """Where Stable-Baselines3's default logger makes its folder (``SB3_LOGDIR``): the tests that
    call ``learn`` on an SB3 model of their own would otherwise leave an empty SB3-<date> folder in
    the system's temp folder each time (handreach's own training sets a logger with no outputs)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))
        yield


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A run folder trained for a few thousand trials (seconds): for commands that read a run."""
    out = tmp_path_factory.mktemp("runs") / "tiny"
    config = Config().replace("training", trials=SMALL_TRIALS, seed=7, log_block=1000, checkpoint_every=1000)
    train(out, config, progress=False)
    return out


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """A run trained long enough to reach most targets (about 100k trials, ~5 s)."""
    out = tmp_path_factory.mktemp("runs") / "trained"
    config = Config().replace("training", trials=100_000, seed=1, log_block=10_000)
    train(out, config, progress=False)
    return out


# ---- pytest-xdist (scripts/test.sh runs the suite on two workers, --dist loadgroup) -----------

# The groups that take longest, first (a name stands for every group it begins): a worker takes
# the next group in this order when it is free, so that the long ones do not start last and
# leave one core idle at the end. From the files' times in one run on the 2-core dev machine
# (benchmarks/README.md, "The test suite's time"): the Ray group first (it makes the undisturbed
# plan the other test_experiment.py groups wait for); the groups not named here (each under
# ~30 s) follow in the files' order. Only an order: a missing or renamed group costs time, never a test.
LONGEST_FIRST = ["test_experiment.py-ray", "test_docs_site.py", "test_figures.py", "test_report.py",
                 "test_experiment.py", "test_motornet_peer.py", "test_learners.py", "test_readme_commands.py",
                 "test_own_model.py", "test_experiment_outputs.py", "test_faults.py", "test_baseline.py",
                 "test_report_browser.py", "test_run_folder.py", "test_compile_cache.py", "test_notebook.py",
                 "test_cli.py", "test_interrupts.py", "test_compare.py", "test_resume.py", "test_evaluate.py",
                 "test_reachers.py", "test_gradient_controller.py", "test_ppo_resume.py", "test_recurrent_ppo.py"]


def _group(item):
    mark = item.get_closest_marker("xdist_group")
    return mark.args[0] if mark.args else mark.kwargs.get("name", "default")


def pytest_collection_modifyitems(config, items):
    """With ``--dist loadgroup``: the tests of a file form one group (one worker runs them in
    order, so its module fixtures are made once), unless a test names a group of its own
    (``pytest.mark.xdist_group``: a long file is split where its fixtures allow); the longest
    groups go first."""
    if not getattr(config.option, "loadgroup", False):     # set by pytest-xdist on its workers
        return
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0].rsplit("/", 1)[-1]))

    def rank(item):    # a group named in LONGEST_FIRST, or whose name starts with one there
        group = _group(item)
        return next((i for i, name in enumerate(LONGEST_FIRST) if group.startswith(name)), len(LONGEST_FIRST))
    items.sort(key=rank)        # stable: the files' order within a rank


# ---- each worker's time, said at the end of the run: is one core idle while the other works? --

_STARTED = time.perf_counter()      # this process's start, near enough (conftest is imported first)
_WORKER_SECONDS = {}


def pytest_sessionfinish(session):
    workeroutput = getattr(session.config, "workeroutput", None)     # set on pytest-xdist's workers
    if workeroutput is not None:
        workeroutput["handreach_seconds"] = time.perf_counter() - _STARTED


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    seconds = getattr(node, "workeroutput", {}).get("handreach_seconds")
    if seconds is not None:
        _WORKER_SECONDS[node.gateway.id] = seconds


def pytest_terminal_summary(terminalreporter):
    if len(_WORKER_SECONDS) > 1:
        times = sorted(_WORKER_SECONDS.items())
        idle = max(_WORKER_SECONDS.values()) - min(_WORKER_SECONDS.values())
        terminalreporter.write_line("workers, start to end: " + ", ".join(f"{name} {s:.0f} s" for name, s in times)
                                    + f" (the first to finish then idled {idle:.0f} s)")
