"""Checks shared by the test files: a one-line CLI error, two run folders being the same run,
and the network's outputs by the dense formula (an oracle independent of the sparse core)."""
import numpy as np

from handreach.model import sensor

from handreach.cli import main


def fails(capsys, argv, *words, code=2):
    """``handreach ARGV`` exits with ``code`` and one line on stderr that holds every word."""
    returned = main(argv)
    err = capsys.readouterr().err.strip()
    assert returned == code, err
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err
    return err


def run_files(path):
    """(learning.csv, config.toml, checkpoint arrays) of a run folder."""
    with np.load(path / "checkpoint.npz") as data:
        arrays = {k: data[k].copy() for k in data.files}
    return (path / "learning.csv").read_text(), (path / "config.toml").read_text(), arrays


def assert_same_run(a, b):
    """Two run folders hold the same run, bit for bit."""
    csv_a, cfg_a, ck_a = run_files(a)
    csv_b, cfg_b, ck_b = run_files(b)
    assert csv_a == csv_b
    assert cfg_a == cfg_b
    assert ck_a.keys() == ck_b.keys()
    for key in ck_a:
        assert np.array_equal(ck_a[key], ck_b[key]), key


N_IN, N_HID = 65, 20


def sig(u):
    return 1.0 / (1.0 + np.exp(-u)) - 0.5


def outputs(state, target, w_in, w_out):
    """(V, m1, m2) by the dense formula on the 65 inputs."""
    x = sensor.network_inputs(state, target)
    h = sig(w_in[:N_IN].T @ x + w_in[N_IN])
    return sig(w_out[:N_HID].T @ h + w_out[N_HID])


def net(seed, out_scale):
    """Random weights: input->hidden in +-1, hidden->output in +-out_scale."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (N_IN + 1, N_HID)), rng.uniform(-out_scale, out_scale, (N_HID + 1, 3))


def sigint_once_under_way(cmd, started_by: str, timeout: float = 120):
    """Run ``cmd``, send SIGINT once a line of stderr starts with ``started_by`` (the work is
    under way: no race with a fixed sleep), and return (exit code, the stderr after that line,
    the lines that say 'interrupted')."""
    import signal
    import subprocess
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    for line in proc.stderr:
        if line.startswith(started_by):
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    code = proc.wait(timeout=timeout)
    return code, rest, [line for line in rest.splitlines() if "interrupted" in line]


def shared_folder(tmp_path_factory, name: str, make):
    """The folder ``name``, made by ``make(folder)`` once per test run: under pytest-xdist the
    first worker to ask makes it while the others wait on a lock, then all read the same folder
    (without xdist: once per session). For the runs that tests on several workers compare
    against; a test that changes such a folder works on a copy of it."""
    import fcntl
    import os
    import shutil
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent          # the run's folder, above each worker's own
    root = base / "shared"
    root.mkdir(exist_ok=True)
    folder, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)            # released when the file is closed
        if not done.exists():
            if folder.exists():                     # left by a worker whose make failed
                shutil.rmtree(folder)
            folder.mkdir()
            make(folder)
            done.touch()
    return folder


def without_figures(patch):
    """``handreach experiment`` in this process writes its outputs without the figures (a
    ``pytest.MonkeyPatch``: ``figures.figure_files`` answers "no figure"); the tests that compare
    runs.csv and the tables need no figures, which are most of a plan's output time."""
    from handreach.experiment import figures
    patch.setattr(figures, "figure_files", lambda results, curves=None: {})
