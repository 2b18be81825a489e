"""handreach experiment: plans validated whole, runs reused only when their config
matches, interruptions (Ctrl-C, a killed worker, a killed driver) finish the missing
runs only, and the local and Ray engines give the same runs.csv, bit for bit."""
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from handreach.cli import main
from handreach.experiment.plan import load_plan, plan_from_dict
from helpers import fails, shared_folder, without_figures

CMD = [sys.executable, "-m", "handreach.cli", "experiment"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")
# A plan's figures (one PNG per metric, about 30, and the learning curves) are most of the time
# of its outputs: ~45 s of CPU, more than its 8 small runs. One plan here draws them, the plan
# of every learner (test_a_plan_takes_the_learner_as_a_factor_... checks its figures;
# test_experiment_outputs.py draws every figure of an experiment's outputs and checks them). The
# undisturbed plan and the tests of reuse, interruptions, --partial and the Ray engine compare
# runs.csv, the runs' folders and the tables, so their commands write the same outputs without
# the figures: `handreach experiment` with figures.figure_files answering "no figure"
# (CMD_NO_FIGURES in a subprocess, without_figures in this process). Everything else of the
# command is the real one.
NO_FIGURES = "from handreach.experiment import figures; figures.figure_files = lambda results, curves=None: {}"
CMD_NO_FIGURES = [sys.executable, "-c", NO_FIGURES + "; import sys; from handreach.cli import main; sys.exit(main())",
                  "experiment"]
# Under pytest-xdist (scripts/test.sh) this file's long tests are not all queued for one worker
# (tests/conftest.py groups a file's unmarked tests together): the Ray tests go together (one
# head for them all), each test that runs a plan of its own goes alone (the runs they compare
# with are made once for all workers: shared_folder).
RAY_GROUP = pytest.mark.xdist_group("test_experiment.py-ray")


def ALONE(test):
    return pytest.mark.xdist_group(f"test_experiment.py-{test.__name__}")(test)

PLAN = """
[plan]
seeds = {seeds}
trials = {trials}
evaluate_at = [{first}]

[base]
training.log_block = 500

[factors]
"learner.actor_rule" = ["printed", "td"]
"learner.zeta" = [1.0, 2.0]

[evaluation]
n = 4
"""


def _plan(tmp_path, seeds="[0, 1]", trials=1500, first=500, name="plan.toml"):
    path = tmp_path / name
    path.write_text(PLAN.format(seeds=seeds, trials=trials, first=first))
    return path




# ---- plans -------------------------------------------------------------------------------

def test_a_grid_plan_expands_to_conditions_and_runs(tmp_path):
    plan = load_plan(_plan(tmp_path, seeds="[0, 1, 2]"))
    assert list(plan.conditions) == ["learner.actor_rule=printed,learner.zeta=1.0",
                                     "learner.actor_rule=printed,learner.zeta=2.0",
                                     "learner.actor_rule=td,learner.zeta=1.0",
                                     "learner.actor_rule=td,learner.zeta=2.0"]
    assert plan.control == "learner.actor_rule=printed,learner.zeta=1.0"
    assert plan.points == [500, 1500]
    assert len(plan.runs) == 12
    run = plan.runs[-1]
    assert (run.seed, run.config.learner.actor_rule, run.config.learner.zeta) == (2, "td", 2.0)
    assert (run.config.training.trials, run.config.training.log_block) == (1500, 500)
    assert run.folder == "runs/learner.actor_rule=td,learner.zeta=2.0/seed2"


def test_named_conditions(tmp_path):
    plan = plan_from_dict({"plan": {"seeds": {"first": 3, "count": 2}, "trials": 100, "control": "paper"},
                           "conditions": {"paper": {}, "fast": {"learner": {"learning_rate": 1.0}}}})
    assert plan.seeds == [3, 4]
    assert [(r.condition, r.seed, r.config.learner.learning_rate) for r in plan.runs] == [
        ("paper", 3, 0.5), ("paper", 4, 0.5), ("fast", 3, 1.0), ("fast", 4, 1.0)]


@pytest.mark.parametrize("text, words", [
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"learner.speed"=[1]', ["learner.speed", "allowed"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"learner.zeta"=[1, -3]', ["learner.zeta", "out of range"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"learner.zeta"=[]', ["learner.zeta", "no levels"]),
    ('[plan]\nseeds=[0]\ntrials=10\ncontrol="x"\n[factors]\n"learner.zeta"=[1]', ["control", "not a condition"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"learner.zeta"=[1, 1]', ["learner.zeta", "twice"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[conditions.a]\n[conditions.b]\n"learner.zeta"=1.0', ["same settings"]),
    ('[plan]\nseeds=[0, "a"]\ntrials=10\n[factors]\n"learner.zeta"=[1]', ["plan.seeds", "whole number"]),
    ('[plan]\nseeds=[0.5]\ntrials=10\n[factors]\n"learner.zeta"=[1]', ["plan.seeds", "whole number"]),
    ('[plan]\nseeds=[0]\ntrials=0\n[factors]\n"learner.zeta"=[1]', ["plan.trials"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"training.seed"=[1, 2]', ["training.seed", "seeds"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"training.trials"=[5, 10]', ["training.trials"]),
    ('[plan]\nseeds=[0]\ntrials=10\nevaluate_at=[20]\n[factors]\n"learner.zeta"=[1]', ["evaluate_at", "beyond"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"learner.zeta"=[1]\n[evaluation]\nn=-1', ["evaluation.n"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factor]\n"learner.zeta"=[1]', ["unknown key factor"]),
    ('[plan]\nseeds=[0]\ntrials=10', ["nothing to compare"]),
    ('[plan\nseeds=[0]', ["not valid TOML"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[factors]\n"learner.zeta.x"=[1.0, 2.0]', ["learner.zeta.x", "section.key"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[conditions.a]\n"learner.zeta.x"=1.0', ["learner.zeta.x", "section.key"]),
    ('[plan]\nseeds=[0]\ntrials=10\n[conditions.a]\nlearner.zeta.x=1.0', ["learner.zeta.x", "section.key"]),
    ('[plan]\nseeds={count=1000000000}\ntrials=10\n[factors]\n"learner.zeta"=[1]',
     ["plan.seeds.count", "1,000,000,000", "limit of 100,000 runs"]),
    ('[plan]\nseeds={count=60000}\ntrials=10\n[factors]\n"learner.zeta"=[1, 2]',
     ["2 conditions x 60,000 seeds", "limit of 100,000 runs"]),
])
def test_bad_plans_are_refused_before_anything_starts(tmp_path, capsys, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    fails(capsys, ["experiment", str(path), "--out", str(tmp_path / "out")], *words)
    assert not (tmp_path / "out").exists()


# 13 single-level factors (their defaults): one grid condition, named after all its levels, 351 bytes long.
THIRTEEN = "\n".join(f'"{key}" = [{value}]' for key, value in [
    ("learner.clip_value_signal", "true"), ("curriculum.radius_growth", 1.05), ("curriculum.radius_start", 0.1),
    ("curriculum.target_pull", 0.25), ("actuator.time_constant", 0.0), ("noise.signal_dependent", 0.0),
    ("learner.learning_rate", 0.5), ("learner.amplitude_max", 1.0), ("learner.amplitude_min", 0.05),
    ("curriculum.radius_max", 0.36), ("critic.adaptive_slope", "true"), ("curriculum.threshold", 0.8),
    ("stopping.ramp_trials", 0)])


@pytest.mark.parametrize("table, words", [
    ('[conditions."a\\u0000b"]', ["condition name", "control character"]),
    ('[conditions."a\\nb"]', ["condition name", "control character"]),
    ("[conditions." + "a" * 300 + "]", ["condition name", "300 bytes", "limit of 255"]),
    ("[factors]\n" + THIRTEEN, ["condition name", "351 bytes", "limit of 255", "fewer factors"]),
])
@pytest.mark.parametrize("dry_run", [True, False], ids=["dry-run", "run"])
def test_a_condition_name_that_cannot_be_a_folder_is_refused_before_anything_is_written(
        tmp_path, capsys, table, words, dry_run):
    path = tmp_path / "bad.toml"
    path.write_text("[plan]\nseeds = [0]\ntrials = 10\n" + table + "\n")
    fails(capsys, ["experiment", str(path), "--out", str(tmp_path / "out")] + ["--dry-run"] * dry_run, *words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("dry_run", [True, False], ids=["dry-run", "run"])
def test_an_out_folder_name_over_255_bytes_is_refused(tmp_path, capsys, dry_run):
    fails(capsys, ["experiment", str(_plan(tmp_path)), "--out", str(tmp_path / ("d" * 256))] + ["--dry-run"] * dry_run,
          "256 bytes", "limit of 255")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.toml"]


def test_a_plan_of_many_seeds_validates_each_condition_once(monkeypatch, tmp_path):
    """10,000 seeds: the config checks (a compiled geometry pass each) run per condition, not per
    run, so a --dry-run of a large plan takes about as long as a small one."""
    from handreach.config import Config
    from handreach.experiment.engine import prepare
    calls = []
    real = Config._check_geometry
    monkeypatch.setattr(Config, "_check_geometry", lambda self, source: calls.append(source) or real(self, source))
    plan = plan_from_dict({"plan": {"seeds": {"first": 0, "count": 10_000}, "trials": 100},
                           "factors": {"learner.zeta": [1.0, 2.0]}})
    assert len(plan.runs) == 20_000 and len(calls) <= 1 + 2 * 3    # [base], then each condition and its seeds' range
    run = plan.runs[-1]
    assert (run.seed, run.config.training.seed, run.config.training.trials, run.config.learner.zeta) == (9999, 9999, 100, 2.0)
    assert run.config == Config().replace("learner", zeta=2.0).replace("training", seed=9999, trials=100)
    _, specs = prepare(plan, tmp_path / "out")
    assert specs[0]["pairs"] is specs[-1]["pairs"]       # one list of the pairs, not one per run


@pytest.fixture
def no_figures(monkeypatch):
    without_figures(monkeypatch)


def test_a_folder_holding_another_plan_is_refused(tmp_path, capsys, no_figures):
    out = str(tmp_path / "out")
    assert main(["experiment", str(_plan(tmp_path, seeds="[0]", trials=200, first=100)), "--out", out]) == 0
    capsys.readouterr()
    fails(capsys, ["experiment", str(_plan(tmp_path, seeds="[0, 1]", trials=200, first=100, name="b.toml")),
                    "--out", out], "holds another plan")


def test_a_run_folder_made_with_other_settings_is_named_with_its_key(tmp_path, capsys):
    """sweep --vary learner.zeta=1, then the same with --set task.dt=0.01, reported the old runs."""
    out = str(tmp_path / "sw")
    argv = ["sweep", "--out", out, "--vary", "learner.zeta=1", "--seeds", "0", "--trials", "100", "--n-eval", "2"]
    assert main(argv) == 0
    capsys.readouterr()
    fails(capsys, argv + ["--set", "task.dt=0.01"], "seed0", "task.dt", "0.02 vs 0.01")


# ---- reuse and interruptions -------------------------------------------------------------

def _runs_csv(out):
    return (out / "runs.csv").read_bytes()


def _run_undisturbed(tmp):
    with pytest.MonkeyPatch.context() as patch:
        without_figures(patch)
        assert main(["experiment", str(_plan(tmp)), "--out", str(tmp / "out"), "--jobs", "2"]) == 0


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    """The plan run without a disturbance, once for all workers (the reference of the local,
    interrupted and Ray runs), its outputs without the figures (without_figures); read only: a test
    that reruns it works on a copy."""
    return shared_folder(tmp_path_factory, "undisturbed", _run_undisturbed) / "out"


@ALONE
def test_outputs_and_reuse(undisturbed, tmp_path, capsys, no_figures):
    """The plan's outputs (their figures: the plan of every learner, the one plan here that draws
    them, test_a_plan_takes_the_learner_as_a_factor_...); a rerun reuses every run and writes the
    same runs.csv."""
    shutil.copytree(undisturbed.parent, tmp_path / "copy")        # the same files, their times kept
    undisturbed = tmp_path / "copy" / "out"
    rows = (undisturbed / "runs.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header[:5] == ["condition", "learner.actor_rule", "learner.zeta", "seed", "trials"]
    for column in ("success_rate", "time_to_peak_ratio_median", "fig3_success_rate", "final_block_success"):
        assert column in header
    assert len(rows) == 1 + 8 * 2           # 8 runs, each at 500 and 1500 trials
    for name in ("summary.csv", "summary.md", "comparisons.md", "report.html", "plan.toml"):
        assert (undisturbed / name).is_file(), name
    stamps = {p: p.stat().st_mtime_ns for p in undisturbed.glob("runs/*/*/checkpoint.npz")}
    assert len(stamps) == 8
    before = _runs_csv(undisturbed)
    assert main(["experiment", str(undisturbed.parent / "plan.toml"), "--out", str(undisturbed)]) == 0
    assert "8 complete, 0 to do" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps      # reused, not retrained
    assert _runs_csv(undisturbed) == before


def _holder_pid(out, timeout=120):
    """The pid of a worker in the middle of a run (from the run folder's lock)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        for lock in out.glob("runs/*/*/.lock"):
            try:
                match = re.search(r"pid (\d+)", lock.read_text())
            except OSError:
                continue
            if match and (lock.parent / "checkpoint.npz").exists():
                return int(match.group(1)), lock.parent
        time.sleep(0.01)
    raise AssertionError("no run got under way")


@ALONE
def test_a_worker_killed_mid_run_is_resumed_and_counted_once(tmp_path, undisturbed):
    out = tmp_path / "out"
    proc = subprocess.Popen(CMD_NO_FIGURES + [str(_plan(tmp_path)), "--out", str(out), "--jobs", "2"], env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    pid, _ = _holder_pid(out)
    os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "a worker died" in err
    assert _runs_csv(out) == _runs_csv(undisturbed)


@ALONE
def test_on_an_empty_cache_one_worker_compiles_before_the_others_start(tmp_path, undisturbed, capsys, monkeypatch,
                                                                       no_figures):
    """A fresh machine's first plan (numba's cache empty: kernels_cached answering no) compiles
    the kernels once, in one worker, says so, and then runs the same runs."""
    from handreach.experiment import engine
    assert engine.kernels_cached()              # the undisturbed plan's workers wrote the cache
    _, specs = engine.check_run(load_plan(_plan(tmp_path)), tmp_path / "unused")
    monkeypatch.setattr(engine, "kernels_cached", lambda kind: False)
    assert engine._compile_first(specs, 2) == [("paper", specs[0]["config"])]
    assert engine._compile_first(specs, 1) == []            # one worker: nothing to share
    assert engine._compile_first(specs[:1], 2) == []        # one run: nothing to share
    out = tmp_path / "out"
    assert main(["experiment", str(_plan(tmp_path)), "--out", str(out), "--jobs", "2"]) == 0
    assert capsys.readouterr().err.count("compiling the learning loop and the evaluation once, in one worker") == 1
    assert _runs_csv(out) == _runs_csv(undisturbed)


def _marked(tmp_path):
    """An environment whose processes (the driver, its pool workers, their resource tracker:
    all inherit it) can be found again in /proc, and the finder."""
    mark = f"{tmp_path.name}-{os.getpid()}-{time.monotonic_ns()}"
    needle = f"HANDREACH_TEST_MARK={mark}".encode()

    def alive():
        found = []
        for entry in os.listdir("/proc"):
            try:
                with open(f"/proc/{entry}/environ", "rb") as f:     # empty for a zombie: not counted
                    if needle in f.read().split(b"\0"):
                        with open(f"/proc/{entry}/cmdline", "rb") as c:
                            found.append((int(entry), c.read().replace(b"\0", b" ").decode(errors="replace")))
            except (OSError, ValueError):
                continue
        return found
    return dict(ENV, HANDREACH_TEST_MARK=mark), alive


def _pool_workers(driver_pid):
    """The pids of the driver's spawned pool workers (not its resource tracker)."""
    pids = []
    for task in os.listdir(f"/proc/{driver_pid}/task"):
        try:
            children = open(f"/proc/{driver_pid}/task/{task}/children").read().split()
        except OSError:
            continue
        for child in children:
            try:
                if b"spawn_main" in open(f"/proc/{child}/cmdline", "rb").read():
                    pids.append(int(child))
            except OSError:
                pass
    return pids


def _wait_for(condition, what, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


def _training(out, n):
    """``n`` runs are in their learning loop now: locked by a worker, with a row in learning.csv
    (past the compile, where a signal is answered with a checkpoint and a stop)."""
    busy = []
    for lock in out.glob("runs/*/*/.lock"):
        try:
            holder = lock.read_text()
            rows = (lock.parent / "learning.csv").read_text().count("\n")
        except OSError:
            continue
        if "pid" in holder and rows >= 2:
            busy.append(lock.parent)
    return len(busy) >= n


def _none_left_after(alive, seconds=10.0):
    """No process of the plan is left ``seconds`` after its driver died."""
    deadline = time.time() + seconds
    while alive() and time.time() < deadline:
        time.sleep(0.05)
    assert alive() == [], alive()


def _kill_the_driver_at(moment, argv, env, alive):
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = Path(argv[argv.index("--out") + 1])
    try:
        moment(proc, out)
        proc.kill()
        proc.wait()
        _none_left_after(alive)
    finally:
        proc.kill()
        proc.wait()
        for pid, _ in alive():          # whatever a failure left (marked, so started by this test)
            os.kill(pid, signal.SIGKILL)


def _at_start_up(proc, out):
    """A pool worker exists and no run has begun: the worker is still importing."""
    _wait_for(lambda: _pool_workers(proc.pid), "a pool worker")
    assert not list(out.glob("runs/*/*/config.toml"))


def _while_both_train(proc, out):
    _wait_for(lambda: _training(out, 2), "two runs training")


def _while_one_trains(proc, out):
    _wait_for(lambda: _training(out, 1), "a run training")


@ALONE
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the plan's processes in /proc")
@pytest.mark.parametrize("moment", [_at_start_up, _while_both_train], ids=["start-up", "training"])
def test_no_process_of_the_plan_outlives_a_killed_driver(tmp_path, moment):
    """SIGKILL of the driver of ``--jobs 2``: within 10 s its workers (and their resource tracker) are
    gone, whether they were starting or training; a worker that checkpointed on the death signal
    used to return to the dead driver's queue and wait there forever."""
    env, alive = _marked(tmp_path)
    # Long runs (the kill comes long before their end), each block on disk at once.
    plan = _plan(tmp_path, trials=200_000, first=100_000)
    plan.write_text(plan.read_text().replace("log_block = 500", "log_block = 500\ntraining.checkpoint_every = 500"))
    argv = CMD + [str(plan), "--out", str(tmp_path / "out"), "--jobs", "2"]
    _kill_the_driver_at(moment, argv, env, alive)


def _evaluating(proc, out):
    """A run's weights at a point are saved and its evaluation there is not written yet."""
    def now():
        return [p for p in out.glob("runs/*/*/evaluations/checkpoint-*.npz")
                if not p.with_name(p.name.replace("checkpoint-", "trials-").replace(".npz", ".json")).exists()]
    _wait_for(now, "an evaluation under way")


def _one_idle(proc, out):
    """All runs but one are complete: one of the two workers has nothing to do."""
    _wait_for(lambda: len(list(out.glob("runs/*/*/evaluations/trials-3000.json"))) == 3, "three runs complete")


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the plan's processes in /proc")
def test_no_process_of_the_plan_outlives_its_driver_killed_at_twenty_moments(tmp_path):
    """The same at 20 moments: starting, training, evaluating, one worker idle, each at a
    random delay after the state is seen; the last folder is then finished by a rerun."""
    import random
    rng = random.Random(20261217)
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN.format(seeds="[0]", trials=3000, first=1000)
                    .replace("log_block = 500", "log_block = 500\ntraining.checkpoint_every = 500")
                    .replace("n = 4", "n = 300"))               # evaluations long enough to be seen
    moments = [_at_start_up, _while_one_trains, _evaluating, _one_idle] * 5
    for i, moment in enumerate(moments):
        env, alive = _marked(tmp_path)
        argv = CMD + [str(plan), "--out", str(tmp_path / f"out{i}"), "--jobs", "2"]
        delay = 0.0 if moment is _at_start_up else rng.uniform(0.0, 0.3)

        def at(proc, out, moment=moment, delay=delay):
            moment(proc, out)
            time.sleep(delay)
        _kill_the_driver_at(at, argv, env, alive)
    rerun = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert len((tmp_path / f"out{len(moments) - 1}" / "runs.csv").read_text().splitlines()) == 1 + 4 * 2


@ALONE
def test_a_killed_driver_is_finished_by_a_rerun(tmp_path, undisturbed):
    out = tmp_path / "out"
    argv = CMD_NO_FIGURES + [str(_plan(tmp_path)), "--out", str(out), "--jobs", "2"]
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: list(out.glob("runs/*/*/evaluations/trials-500.json")), "a first evaluation")
    proc.kill()
    proc.wait()
    rerun = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert _runs_csv(out) == _runs_csv(undisturbed)


@ALONE
def test_ctrl_c_stops_the_plan_promptly_and_a_rerun_finishes_it(tmp_path, undisturbed):
    out = tmp_path / "out"
    argv = CMD_NO_FIGURES + [str(_plan(tmp_path)), "--out", str(out), "--jobs", "2"]
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _holder_pid(out)
    t0 = time.time()
    os.killpg(proc.pid, signal.SIGINT)      # as a terminal's Ctrl-C: the driver and its workers
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert time.time() - t0 < 30
    assert "run the same command again" in err
    assert len(list(out.glob("runs/*/*/evaluations/trials-1500.json"))) < 8
    rerun = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert _runs_csv(out) == _runs_csv(undisturbed)


# ---- Ray ---------------------------------------------------------------------------------

def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A real Ray head on this machine (ray start --head), stopped afterwards."""
    pytest.importorskip("ray")
    ray_bin = shutil.which("ray", path=os.path.dirname(sys.executable)) or shutil.which("ray")
    import secrets
    temp = tmp_path_factory.mktemp("ray")
    port = _free_port()
    token = temp / "auth_token"     # Ray >= 2.5x wants token authentication: a token of our own
    token.write_text(secrets.token_hex(32))
    env = dict(ENV, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_TOKEN_PATH=str(token))
    # --block keeps `ray start` in the foreground; stopping it stops this head alone (`ray stop`
    # would stop every Ray process on the machine, a user's own cluster too).
    head = subprocess.Popen([ray_bin, "start", "--head", "--block", "--port", str(port), "--num-cpus", "2",
                             "--include-dashboard=false", "--disable-usage-stats", "--temp-dir", str(temp)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen = []
    for line in head.stdout:
        seen.append(line)
        if "Ray runtime started" in line:
            break
    assert head.poll() is None, "".join(seen)
    yield f"127.0.0.1:{port}", env
    head.send_signal(signal.SIGTERM)
    try:
        head.wait(timeout=120)
    except subprocess.TimeoutExpired:
        head.kill()


@RAY_GROUP
def test_the_ray_engine_gives_the_local_runs_csv_bit_for_bit_and_retries_a_killed_worker(tmp_path, undisturbed,
                                                                                       ray_cluster):
    """The plan on a real Ray head, one of its workers killed in the middle of a run: Ray retries
    the run, which resumes from its checkpoint; runs.csv is the local plan's byte for byte (the
    other runs ran undisturbed on Ray, so one plan tests both)."""
    out = tmp_path / "out"
    address, env = ray_cluster
    proc = subprocess.Popen(CMD_NO_FIGURES + [str(_plan(tmp_path)), "--out", str(out), "--jobs", "2", "--engine", "ray",
                                   "--address", address], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    pid, _ = _holder_pid(out)
    os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    assert _runs_csv(out) == _runs_csv(undisturbed)


@RAY_GROUP
def test_a_ray_head_passes_the_address_check(ray_cluster):
    from handreach.experiment.engine import _check_ray
    address, env = ray_cluster
    _check_ray(address)


def test_a_closed_ray_address_is_refused_at_once(tmp_path, capsys):
    pytest.importorskip("ray")
    port = _free_port()        # bound and closed again: nothing listens there
    fails(capsys, ["experiment", str(_plan(tmp_path)), "--out", str(tmp_path / "o"), "--engine", "ray",
                   "--address", f"127.0.0.1:{port}"], f"--address 127.0.0.1:{port}", "cannot connect", "ray start")
    assert not (tmp_path / "o").exists()


def test_a_silent_ray_address_is_refused_after_a_bounded_wait_or_at_sigterm(tmp_path):
    """A port that accepts connections and never answers (not a Ray head): refused after
    RAY_CONNECT_TIMEOUT_S, naming it; a SIGTERM during that wait ends the command at once."""
    pytest.importorskip("ray")
    import socket
    from handreach.experiment.engine import RAY_CONNECT_TIMEOUT_S
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(4)
        address = "127.0.0.1:%d" % listener.getsockname()[1]
        argv = CMD + [str(_plan(tmp_path)), "--out", str(tmp_path / "o"), "--engine", "ray", "--address", address]
        result = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=120)
        assert result.returncode == 2, result.stderr
        assert result.stderr.strip() == (f"handreach experiment: error: --address {address}: no answer within "
                                         f"{RAY_CONNECT_TIMEOUT_S:g} s; is a Ray head running there "
                                         f"(ray start --head --port PORT)?")
        listener.accept()[0].close()
        proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        conn, _ = listener.accept()          # the command is now waiting for an answer
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=RAY_CONNECT_TIMEOUT_S)     # before the wait would have ended by itself
        conn.close()
        assert proc.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM)
    assert not (tmp_path / "o").exists()


def test_address_without_ray_engine_is_refused(tmp_path, capsys):
    fails(capsys, ["experiment", str(_plan(tmp_path)), "--out", str(tmp_path / "o"), "--address", "auto"],
           "--address", "--engine ray")
    assert not (tmp_path / "o").exists()


@ALONE
def test_partial_outputs_of_a_plan_under_way(tmp_path, undisturbed, capsys, no_figures):
    """--partial summarises the runs evaluated at every point so far, says so, and trains nothing."""
    out = tmp_path / "out"
    shutil.copytree(undisturbed, out)
    for path in (out / "runs" / "learner.actor_rule=td,learner.zeta=2.0" / "seed1" / "evaluations").glob("trials-1500*"):
        path.unlink()                                   # one run not finished yet
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/checkpoint.npz")}
    assert main(["experiment", str(undisturbed.parent / "plan.toml"), "--out", str(out), "--partial"]) == 0
    rows = (out / "partial" / "runs.csv").read_text().splitlines()
    assert len(rows) == 1 + 7 * 2                        # 7 complete runs at two points
    assert "PARTIAL: 7 of 8 runs" in (out / "partial" / "report.md").read_text()
    assert (out / "runs.csv").read_bytes() == (undisturbed / "runs.csv").read_bytes()   # the plan's own, untouched
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


@ALONE
def test_partial_without_a_finished_control_is_refused(tmp_path, undisturbed, capsys):
    out = tmp_path / "out"
    shutil.copytree(undisturbed, out)
    for path in out.glob("runs/learner.actor_rule=printed,learner.zeta=1.0/*/evaluations/trials-*"):
        path.unlink()
    fails(capsys, ["experiment", str(undisturbed.parent / "plan.toml"), "--out", str(out), "--partial"],
          "no run of the control")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the death signal is Linux's prctl")
def test_a_worker_whose_driver_died_before_it_started_ends_itself():
    """worker_init with a driver pid that is not its parent (the driver died during the worker's
    start-up, so the death signal came too late): the worker ends itself with SIGTERM; with its
    real parent as the driver it carries on."""
    code = ("import os, sys; from handreach.experiment.engine import worker_init; "
            "worker_init(int(sys.argv[1])); print('alive')")
    orphan = subprocess.run([sys.executable, "-c", code, "1"], capture_output=True, text=True, timeout=60)
    assert orphan.returncode == -signal.SIGTERM and orphan.stdout == ""
    child = subprocess.run([sys.executable, "-c", code, str(os.getpid())], capture_output=True, text=True,
                           timeout=60)
    assert child.returncode == 0 and child.stdout == "alive\n"


# ---- progress ----------------------------------------------------------------------------

def _progress_specs(tmp_path, n_runs, trials):
    specs = []
    for i in range(n_runs):
        run_dir = tmp_path / f"run{i}"
        run_dir.mkdir()
        specs.append(dict(run_dir=str(run_dir), points=[trials]))
    return specs


def _learned(spec, trial_end):
    """A run folder's learning.csv with blocks up to ``trial_end`` (as train writes it)."""
    rows = "".join(f"{t},100,0.5\n" for t in range(100, trial_end + 1, 100))
    (Path(spec["run_dir"]) / "learning.csv").write_text("trial_end,trials,success\n" + rows)


def _finish(spec):
    from handreach.experiment.engine import point_file
    path = point_file(spec["run_dir"], spec["points"][-1])
    path.parent.mkdir()
    path.write_text("{}")


def test_progress_off_a_terminal_is_a_line_per_tenth_with_the_time_left(tmp_path):
    """Two runs of 1,000 trials: the runs under way are read from their learning.csv; each tenth
    of the plan's trials is printed once; the time left is the trials still to learn at this
    session's rate (trials learned / wall time)."""
    from handreach.experiment.engine import PlanProgress
    specs = _progress_specs(tmp_path, 2, 1000)
    _learned(specs[1], 200)                      # resumed: 200 trials from an earlier session
    now, lines = [100.0], []
    progress = PlanProgress(specs, specs, lines.append, clock=lambda: now[0])
    assert progress.done() == 200 and lines == []
    now[0] = 110.0
    _learned(specs[0], 300)
    progress.update(specs)                       # 500 of 2,000: a quarter, tenth 2
    assert lines == [" 25 % of the trials (500 of 2,000), 0/2 runs complete, 10 s so far, about 50 s left"]
    progress.update(specs)                       # nothing new: nothing printed
    now[0] = 130.0
    _learned(specs[0], 1000)
    _finish(specs[0])
    progress.finished(specs[0])
    progress.update([specs[1]])                  # 1,200 of 2,000 in 30 s since 200
    assert lines[1:] == [" 60 % of the trials (1,200 of 2,000), 1/2 runs complete, 30 s so far, about 24 s left"]
    _learned(specs[1], 1000)
    _finish(specs[1])
    progress.finished(specs[1])
    progress.update()
    assert lines[2:] == ["100 % of the trials (2,000 of 2,000), 2/2 runs complete, 30 s so far"]


def test_progress_off_a_terminal_is_bounded_whatever_the_plan_size(tmp_path):
    from handreach.experiment.engine import PlanProgress
    specs = _progress_specs(tmp_path, 500, 100)
    lines = []
    progress = PlanProgress(specs, specs, lines.append)
    for spec in specs:
        _learned(spec, 100)
        _finish(spec)
        progress.finished(spec)
        progress.update()
    assert len(lines) == 10
    assert [line.split(" %")[0].strip() for line in lines] == [str(p) for p in range(10, 101, 10)]
    assert lines[-1].startswith("100 % of the trials (50,000 of 50,000), 500/500 runs complete")


def test_progress_of_a_plan_with_another_learner_counts_runs(tmp_path):
    """A gradient run's learning.csv counts environment steps, not trials: a plan with another
    learner counts runs, the paper's run by its share of trials, the other when complete."""
    from handreach.experiment.engine import PlanProgress
    specs = _progress_specs(tmp_path, 2, 1000)
    specs[1]["learner"] = "gradient"
    (Path(specs[1]["run_dir"]) / "learning.csv").write_text("env_steps,success\n6912000,0.98\n")
    now, lines = [0.0], []
    progress = PlanProgress(specs, specs, lines.append, clock=lambda: now[0])
    assert progress.done() == 0                  # the gradient run's 6,912,000 steps are not trials
    now[0] = 10.0
    _learned(specs[0], 500)
    progress.update(specs)                       # half the paper run: a quarter of the plan
    assert lines == [" 25 % of the plan, 0/2 runs complete, 10 s so far, about 30 s left"]
    _finish(specs[1])
    progress.finished(specs[1])
    progress.update([specs[0]])
    assert lines[1:] == [" 75 % of the plan, 1/2 runs complete, 10 s so far, about 3 s left"]


def test_progress_on_a_terminal_rewrites_one_line(tmp_path, capsys):
    from handreach.experiment.engine import PlanProgress
    specs = _progress_specs(tmp_path, 1, 1000)
    now = [0.0]
    progress = PlanProgress(specs, specs, print, live=True, clock=lambda: now[0])
    for t in (100, 200, 300):
        now[0] += 0.5                            # refreshed once a second, not at every call
        _learned(specs[0], t)
        progress.update(specs)
    progress.close()
    err = capsys.readouterr().err
    assert err == ("\r 10 % of the trials (100 of 1,000), 0/1 runs complete, 0 s so far, about 4 s left\x1b[K"
                   "\r 30 % of the trials (300 of 1,000), 0/1 runs complete, 2 s so far, about 4 s left\x1b[K\n")


# ---- every learner in one plan ------------------------------------------------------------

LEARNER_PLAN = """
[plan]
seeds = [0, 1]
trials = 1000
control = "training.learner=paper"

[base]
training.log_block = 500
gradient.steps = 2
gradient.batch = 4
gradient.hidden = "8"
gradient.horizon = 0.1
gradient.hold = 0.05
gradient.curve_rows = 1
gradient.curve_pairs = 2
ppo.steps = 128
ppo.n_envs = 2
ppo.n_steps = 64
ppo.batch_size = 64
ppo.n_epochs = 1
ppo.curve_pairs = 2

[factors]
"training.learner" = ["paper", "ppo", "gradient"]

[evaluation]
n = 4
"""


def _run_learner_plan(tmp):
    path = tmp / "learners.toml"
    path.write_text(LEARNER_PLAN)
    assert main(["experiment", str(path), "--out", str(tmp / "out"), "--jobs", "2"]) == 0


@pytest.fixture(scope="module")
def learner_plan(tmp_path_factory):
    """The plan of every learner, run once for all workers (read only): the real command, its
    figures drawn."""
    pytest.importorskip("stable_baselines3")
    tmp = shared_folder(tmp_path_factory, "learner_plan", _run_learner_plan)
    return tmp / "learners.toml", tmp / "out"


@ALONE
def test_a_plan_takes_the_learner_as_a_factor_and_each_run_is_that_learners_folder(learner_plan):
    import csv
    import json
    _, out = learner_plan
    rows = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    assert [(r["condition"], r["seed"]) for r in rows] == [
        (f"training.learner={name}", str(seed)) for name in ("paper", "ppo", "gradient") for seed in (0, 1)]
    assert all(r["trials"] == "1000" and r["success_rate"] != "" for r in rows)
    # a gradient run says where it stopped (its 2-step budget here); the other learners have no such value (nan)
    assert [(r["gradient_steps_trained"], r["stopped_on_plateau"]) for r in rows] == [("nan", "nan")] * 4 + [("2.0", "0.0")] * 2
    for name, algo_file in (("ppo", "baseline.json"), ("gradient", "baseline.json"), ("paper", "train.json")):
        folder = out / "runs" / f"training.learner={name}" / "seed0"
        assert (folder / algo_file).is_file()
        if name != "paper":
            assert json.loads((folder / "baseline.json").read_text())["learner"] == name
    assert (out / "report.html").is_file()
    # the plan's figures, drawn by the real command (the one plan in this file that draws them)
    assert (out / "figures" / "learning_curves.png").is_file() and list((out / "figures").glob("metric_*.png"))


def test_on_an_empty_cache_the_environment_is_compiled_once_beside_the_learning_loop(tmp_path, monkeypatch):
    """A plan of several learners on a fresh machine: one worker compiles the paper learner's
    kernels and another the environment's, which every other learner's runs step (the suite's
    first learner plan does so for real on a fresh checkout)."""
    from handreach.core import env_step
    from handreach.experiment import engine
    path = tmp_path / "learners.toml"
    path.write_text(LEARNER_PLAN)
    _, specs = engine.check_run(load_plan(path), tmp_path / "unused")
    first_ppo = next(s for s in specs if s["learner"] == "ppo")
    monkeypatch.setattr(engine, "kernels_cached", lambda kind: False)
    assert engine._compile_first(specs, 2) == [("paper", specs[0]["config"]), ("env", first_ppo["config"])]
    monkeypatch.setattr(engine, "kernels_cached", lambda kind: kind == "paper")
    assert engine._compile_first(specs, 2) == [("env", first_ppo["config"])]
    assert engine._kernels("env") == (env_step.reset_arm, env_step.reset_arms, env_step.step_arms, env_step.place_arm)
    engine.compile_kernels(first_ppo["config"])
    assert all(kernel.signatures for kernel in engine._kernels("env"))


@RAY_GROUP
def test_a_learner_plan_runs_on_ray_to_the_local_runs_bit_for_bit(tmp_path, learner_plan, ray_cluster):
    """Every learner on Ray, one seed each (the local plan's seed 0; the seeds run alike): each
    run's row of runs.csv is the local plan's byte for byte."""
    _, local = learner_plan
    address, env = ray_cluster
    path = tmp_path / "learners.toml"
    path.write_text(LEARNER_PLAN.replace("seeds = [0, 1]", "seeds = [0]"))
    out = tmp_path / "ray"
    result = subprocess.run(CMD_NO_FIGURES + [str(path), "--out", str(out), "--jobs", "2", "--engine", "ray",
                                   "--address", address], env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    import csv
    header, *local_rows = _runs_csv(local).decode().splitlines()
    seed = header.split(",").index("seed")
    seed0 = [row for row in local_rows if next(csv.reader([row]))[seed] == "0"]
    assert len(seed0) == 3 and _runs_csv(out).decode().splitlines() == [header, *seed0]


def test_a_learner_plan_with_evaluation_points_is_refused(tmp_path):
    text = LEARNER_PLAN.replace("trials = 1000", "trials = 1000\nevaluate_at = [500]")
    path = tmp_path / "p.toml"
    path.write_text(text)
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match="a learner other than the paper's is evaluated once"):
        load_plan(path)


def test_a_gradient_runs_stop_is_read_from_its_baseline_json_or_refused_in_one_line(tmp_path):
    import json
    from handreach.config import Config
    from handreach.errors import HandreachError
    from handreach.experiment.engine import gradient_stop
    gradient = Config().replace("training", learner="gradient")
    assert gradient_stop(tmp_path, Config()) == {}                       # the paper's learner: none
    with pytest.raises(HandreachError, match=r"baseline.json: cannot read baseline"):
        gradient_stop(tmp_path, gradient)
    (tmp_path / "baseline.json").write_text(json.dumps({"stopped_at": 3200, "reason": "plateau"}))
    assert gradient_stop(tmp_path, gradient) == dict(gradient_steps_trained=3200, stopped_on_plateau=1.0)
    (tmp_path / "baseline.json").write_text(json.dumps({"stopped_at": 4000}))
    with pytest.raises(HandreachError, match=r"baseline.json: no readable stop of the gradient run \(KeyError"):
        gradient_stop(tmp_path, gradient)


def test_a_dry_run_lists_the_runs_and_counts_in_words(tmp_path, capsys):
    plan = Path(__file__).resolve().parents[1] / "experiments" / "gru_goal1_converged.toml"
    assert main(["experiment", str(plan), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "runs/fixed_time/seed20  gradient: 4,000 gradient steps"
    assert lines[-1] == "10 runs; 1 condition x 10 seeds; control fixed_time"
    assert not (tmp_path / "out").exists()
