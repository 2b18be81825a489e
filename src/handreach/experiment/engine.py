"""Running a plan: every run is one ``train`` + ``evaluate`` in its own folder,
on a local process pool (the default, no server) or as Ray tasks.

DIR/
  plan.toml          the plan as given;  plan.json: its fingerprint (a DIR holds one plan)
  runs/<condition>/seed<S>/                 an ordinary run folder (``handreach.learning.runs``) ...
      evaluations/trials-<T>.json, .csv     ... its evaluation at each point T (summary; the reaches)
      evaluations/checkpoint-<T>.npz        ... and its weights there
  runs.csv, summary.*, comparisons.*, figures/, report.html   (``experiment.report``)
  timings.csv        wall seconds per run (kept apart: runs.csv is the same on any engine)
  partial/           the same outputs of the runs finished so far (``--partial``)

A job trains its run to the first missing point, evaluates it there, and goes
on; everything it does is on disk, so a rerun of the plan (after Ctrl-C, a
killed worker or a killed driver) finishes the missing points only, and the
outputs are built from the files, each run and point exactly once. A killed
worker's job is started again (``MAX_ATTEMPTS``) and resumes from its checkpoint.
"""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import socket
import sys
import threading
import time
import tomllib
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from pathlib import Path

from ..analysis import metrics
from ..config import JSON_LIMIT, Config, read_limited
from ..errors import HandreachError
from ..runtime.files import FolderLock, atomic_write_bytes, atomic_write_text, check_writable
from ..learning.runs import CHECKPOINT_FILE, CONFIG_FILE, last_logged_trial, load_config, read_learning
from ..learning.training import TrainingInterrupted
from .plan import MAX_NAME_BYTES, Plan, evaluation_pairs

ENGINES = ("local", "ray")
MAX_ATTEMPTS = 3
EVALUATIONS = "evaluations"
PLAN_TEXT, PLAN_JSON = "plan.toml", "plan.json"
PARTIAL_DIR = "partial"   # ``--partial``'s outputs, apart from the plan's own


def point_file(run_dir: Path, trials: int) -> Path:
    return Path(run_dir) / EVALUATIONS / f"trials-{trials}.json"


# ---- one job (runs in a worker) ------------------------------------------------------------

def job_spec(plan: Plan, run, out: Path, pairs: list) -> dict:
    """Everything a worker needs, as plain data (a Ray worker on another machine sees only this);
    ``pairs``: the evaluation pairs as a list, one object shared by every job of the plan."""
    return dict(run_dir=str(out / run.folder), config=run.config.to_toml(), points=plan.points,
                pairs=pairs, dt=plan.eval_dt, learner=run.config.training.learner)


def run_job(spec: dict) -> dict:
    """Train the run to each evaluation point in turn and evaluate it there."""
    from ..analysis.evaluation import evaluate_learned, write_rows_csv
    from ..model.pairs import fig3_pairs
    from ..learning.policy import Policy
    import numpy as np

    run_dir = Path(spec["run_dir"])
    config = Config.from_dict(tomllib.loads(spec["config"]))
    pairs = np.array(spec["pairs"], dtype=float).reshape(-1, 4)
    fig3 = fig3_pairs()
    dt = spec["dt"] or config.task.eval_dt
    t0 = time.perf_counter()
    if config.training.learner != "paper":
        _run_other_learner(run_dir, config, spec["points"][-1], pairs, fig3, dt)
        return dict(run_dir=str(run_dir), seconds=time.perf_counter() - t0)
    for trials in spec["points"]:
        path = point_file(run_dir, trials)
        if path.is_file():
            continue
        _train_when_free(run_dir, config.replace("training", trials=trials))
        policy = Policy.load(run_dir)
        result = dict(trials=trials)
        path.parent.mkdir(exist_ok=True)
        # The weights at this point (the run goes on past it), for analyses of these very reaches.
        atomic_write_bytes(path.with_name(f"checkpoint-{trials}.npz"), (run_dir / CHECKPOINT_FILE).read_bytes())
        if len(pairs):
            # The per-reach rows too, so that a metric defined later can be computed without reaching again.
            result["pairs"], rows = evaluate_learned(policy, pairs, dt)
            write_rows_csv(path.with_suffix(".csv"), rows)
        result["fig3"], _ = evaluate_learned(policy, fig3, dt)
        atomic_write_text(path, json.dumps(result, indent=1) + "\n")   # last: it marks the point done
    return dict(run_dir=str(run_dir), seconds=time.perf_counter() - t0)


def _run_other_learner(run_dir: Path, config: Config, point: int, pairs, fig3, dt):
    """A learner other than the paper's (``training.learner``): its whole budget, in its own
    unit, then one evaluation, recorded at the plan's last point (``plan.trials``)."""
    from ..reachers import load_any
    path = point_file(run_dir, point)
    if path.is_file():
        return
    _train_when_free(run_dir, config)
    reacher = load_any(run_dir)
    result = dict(trials=point, learner=config.training.learner)
    path.parent.mkdir(exist_ok=True)
    if len(pairs):
        from ..analysis.evaluation import write_rows_csv
        result["pairs"], rows = reacher.evaluate_rows(pairs, dt)
        write_rows_csv(path.with_suffix(".csv"), rows)
    result["fig3"], _ = reacher.evaluate_rows(fig3, dt)
    atomic_write_text(path, json.dumps(result, indent=1) + "\n")   # last: it marks the point done


def _train_when_free(run_dir: Path, config: Config, patience_s: float = 120.0):
    """``learners.train`` of any learner (its evaluation is the job's), waiting while another
    process holds the run (a worker of a killed driver finishing its chunk): then it resumes
    where that one stopped."""
    from .. import learners
    from ..runtime.files import FolderBusy
    deadline = time.monotonic() + patience_s
    while True:
        try:
            return learners.train(run_dir, config, resume=(run_dir / CONFIG_FILE).exists(), n_eval=0,
                                  progress=False)
        except FolderBusy:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


WATCH_INTERVAL_S = 0.25   # how often a pool worker looks at its driver (a syscall and a shared int)
ORPHAN_GRACE_S = 5.0      # an orphaned worker's time to checkpoint before it exits regardless


def worker_init(driver_pid=None, stop=None):
    """Pool-worker initializer. An idle worker ignores Ctrl-C (the terminal sends it to
    the whole group; the driver decides), while ``train`` answers it with a checkpoint.

    With ``driver_pid`` a watchdog thread keeps the worker tied to its driver. Once the
    driver is gone (killed, however: the worker is reparented), the worker sends itself
    SIGTERM, again every ``WATCH_INTERVAL_S``: inside ``train`` that is a checkpoint and
    a stop, anywhere else (between jobs, waiting on the dead driver's queue, evaluating)
    the default action ends the process; after ``ORPHAN_GRACE_S`` it exits regardless
    (every write to a run folder is atomic, so the folder resumes whatever the moment).
    A single death signal is not enough: ``train`` turns it into a checkpoint and the
    worker would then wait forever on a queue it holds the write end of itself.
    ``stop`` (a shared int): the driver's request to pass a signal on to its running
    jobs, so that the driver needs no list of its pool's processes.
    On Linux the kernel's death signal (SIGTERM) also comes at once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes
        PR_SET_PDEATHSIG = 1
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except OSError:
            pass
    if driver_pid is not None:
        if os.getppid() != driver_pid:
            # The driver died while this worker was starting, before anything was armed.
            os.kill(os.getpid(), signal.SIGTERM)
        threading.Thread(target=_watch_driver, args=(driver_pid, stop), name="handreach-driver-watch",
                         daemon=True).start()


def _watch_driver(driver_pid: int, stop, interval: float = WATCH_INTERVAL_S, grace: float = ORPHAN_GRACE_S):
    """The watchdog of ``worker_init`` (it only reads the parent pid and ``stop``: the
    training it watches is untouched)."""
    passed_on = 0
    while os.getppid() == driver_pid:
        asked = stop.value if stop is not None else 0
        if asked and asked != passed_on:
            passed_on = asked
            os.kill(os.getpid(), asked)
        time.sleep(interval)
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(interval)
    os._exit(128 + signal.SIGTERM)


def _job_done(spec: dict) -> bool:
    return all(point_file(spec["run_dir"], t).is_file() for t in spec["points"])


# ---- the driver ------------------------------------------------------------------------------

class _Stop:
    """SIGINT/SIGTERM on the driver: stop handing out jobs, stop the running ones
    (they checkpoint), exit 130 / 143. A second signal is not needed."""

    def __init__(self):
        self.signum = None
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame):
        self.signum = signum

    def __exit__(self, *exc):
        for s, h in self._previous.items():
            signal.signal(s, h)
        return False


class ExperimentInterrupted(HandreachError):
    def __init__(self, signum, done, total):
        self.signum = signum
        super().__init__(f"interrupted by {signal.Signals(signum).name} with {done} of {total} runs complete; "
                         f"run the same command again to finish the rest")

    @property
    def exit_code(self):
        return 128 + self.signum


def check_folder(plan: Plan, out) -> Path:
    """Check DIR against the plan and every existing run folder against its config,
    before anything starts (``--dry-run`` does only this); returns DIR."""
    out = Path(out)
    check_out_path(out)
    if out.exists() and not out.is_dir():
        raise HandreachError(f"{out} is a file, not an experiment folder")
    # The run folders first: their error names the folder and the key that differs.
    for run in plan.runs:
        folder = out / run.folder
        if (folder / CONFIG_FILE).is_file():
            from ..learning.training import config_difference
            difference = config_difference(load_config(folder), run.config)
            if difference:
                raise HandreachError(f"{folder} was made with other settings: {difference}; "
                                     f"give another --out or the plan that made it")
    saved = out / PLAN_JSON
    if saved.is_file():
        try:
            other = json.loads(read_limited(saved, "plan record", JSON_LIMIT))
        except ValueError:   # HandreachError too: a device or an endless file is no plan record
            raise HandreachError(f"{saved}: unreadable; is {out} an experiment folder?") from None
        if other.get("fingerprint") != plan.fingerprint():
            raise HandreachError(f"{out} holds another plan (from {other.get('source')}: other runs, seeds, "
                                 f"evaluation points or pairs); give another --out or the same plan")
    elif out.is_dir() and any(p.name != ".lock" for p in out.iterdir()):
        raise HandreachError(f"{out} is not empty and holds no plan; choose an empty or new folder")
    return out


def check_out_path(out: Path):
    """A component of DIR longer than a folder name may be is refused with one line,
    not met as ``OSError: File name too long`` once runs are under way."""
    for part in Path(out).parts:
        if len(os.fsencode(part)) > MAX_NAME_BYTES:
            raise HandreachError(f"--out: the folder name {part[:40] + '...'!r} is {len(os.fsencode(part))} "
                                 f"bytes long, over the limit of {MAX_NAME_BYTES}; give a shorter --out")


def prepare(plan: Plan, out) -> tuple[Path, list]:
    """``check_folder``, then the job specs of every run; returns (DIR, job specs). All that
    the plan's run checks before it starts (``--dry-run`` too), so that no run is refused late."""
    out = check_folder(plan, out)
    check_writable(out)
    for run in plan.runs:   # a run folder made earlier (and since made read-only) is written too
        if (out / run.folder).is_dir():
            check_writable(out / run.folder)
    # The same pairs for every condition: drawn with the control's settings.
    control = next(r.config for r in plan.runs if r.condition == plan.control)
    pairs = evaluation_pairs(plan, control).tolist()
    return out, [job_spec(plan, run, out, pairs) for run in plan.runs]


REUSING = ".reusing-"   # a run folder being copied in by --reuse-runs; renamed into place when whole


def reusable_runs(plan: Plan, out: Path, sources, pairs: list) -> list:
    """The finished runs of other experiment folders (``--reuse-runs``) that this plan would make
    the same, as (run folder here, run folder there, the folder there), for the runs DIR does not
    have yet.

    The same means: the same config, seed included (compared whole, defaults and all), the same
    evaluation points, the same evaluation pairs and time step. Anything else is refused with
    one line before anything is copied: a run there made with other settings is simply not
    reused, but a folder whose evaluation differs holds no run that can be. ``pairs``: this plan's
    evaluation pairs as its job specs hold them (``prepare``)."""
    from .plan import load_plan
    found, taken = [], set()
    for source in map(Path, sources):
        if not (source / PLAN_TEXT).is_file() or not (source / PLAN_JSON).is_file():
            raise HandreachError(f"--reuse-runs {source}: not an experiment folder (no {PLAN_TEXT} and {PLAN_JSON})")
        try:
            other = load_plan(source / PLAN_TEXT)
        except HandreachError as e:
            raise HandreachError(f"--reuse-runs {source}: its plan cannot be read ({e})") from None
        check_folder(other, source)   # its plan.json and its run folders are what its plan.toml says
        if other.points != plan.points:
            raise HandreachError(f"--reuse-runs {source}: its evaluation points {other.points} are not this "
                                 f"plan's {plan.points}; only runs evaluated at the same points can be reused")
        theirs = evaluation_pairs(other, next(r.config for r in other.runs if r.condition == other.control))
        if theirs.tolist() != pairs:
            raise HandreachError(f"--reuse-runs {source}: its evaluation pairs are not this plan's "
                                 f"([evaluation] n, pairs or the control's geometry differ); nothing reused")
        by_config = {r.config.to_toml(): r for r in other.runs}
        for run in plan.runs:
            there = by_config.get(run.config.to_toml())
            if (there is None or run.folder in taken or (out / run.folder).exists()
                    or (plan.eval_dt or run.config.task.eval_dt) != (other.eval_dt or there.config.task.eval_dt)
                    or not _job_done(dict(run_dir=str(source / there.folder), points=other.points))):
                continue
            found.append((run.folder, source / there.folder, source))
            taken.add(run.folder)
    return found


def copy_runs(out: Path, runs: list, echo=print):
    """Copy each run of ``reusable_runs`` into DIR: to a hidden sibling first,
    renamed into place once whole, so that a copy cut short leaves no run folder that looks finished."""
    import shutil
    for folder, source, _ in runs:
        target = out / folder
        partial = target.with_name(REUSING + target.name)
        if partial.exists():
            shutil.rmtree(partial)             # a copy cut short by an earlier kill
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(source, partial, ignore=shutil.ignore_patterns(".lock"))
        os.rename(partial, target)
    if runs:
        echo(f"reused {len(runs)} finished run{'s' if len(runs) != 1 else ''} from "
             f"{', '.join(sorted({str(source) for _, _, source in runs}))}")


def check_run(plan: Plan, out, engine: str = "local", jobs: int = 1, address: str | None = None):
    """Everything ``run_plan`` checks before it writes (``--dry-run`` does only this);
    returns (DIR, job specs) as ``prepare`` does."""
    if engine not in ENGINES:
        raise HandreachError(f"--engine {engine!r} is not allowed; allowed: {', '.join(ENGINES)}")
    if jobs < 1:
        raise HandreachError(f"--jobs {jobs}: must be at least 1")
    if address is not None and engine != "ray":
        raise HandreachError("--address goes with --engine ray")
    if engine == "ray":
        _check_ray(address)     # before DIR exists: a cluster that cannot be reached leaves nothing behind
    return prepare(plan, out)


def run_plan(plan: Plan, out, engine: str = "local", jobs: int = 1, address: str | None = None,
             echo=print, live: bool = False, reuse=()) -> list:
    """Run every missing job of the plan and write the outputs; returns the written paths.
    ``echo`` takes the lines of progress (``PlanProgress``; ``live``: one line rewritten in
    place on a terminal, stderr). ``reuse``: other experiment folders whose finished runs this
    plan would make the same are copied in first (``reusable_runs``)."""
    out, specs = check_run(plan, out, engine, jobs, address)
    reused = reusable_runs(plan, out, reuse, specs[0]["pairs"]) if reuse else []
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HandreachError(f"{out}: cannot create ({exc.strerror})") from None
    with FolderLock(out, "handreach experiment"):
        atomic_write_text(out / PLAN_TEXT, plan.text or json.dumps(plan.source))
        atomic_write_text(out / PLAN_JSON, json.dumps(dict(fingerprint=plan.fingerprint(), source=plan.source),
                                                      indent=1) + "\n")
        copy_runs(out, reused, echo)
        todo = [s for s in specs if not _job_done(s)]
        echo(f"{len(specs)} runs in the plan, {len(specs) - len(todo)} complete, {len(todo)} to do "
             f"({engine} engine, {jobs} at a time)")
        timings = {}
        t0 = time.perf_counter()
        if todo:
            runner = _run_local if engine == "local" else _run_ray
            progress = PlanProgress(specs, todo, echo, live)
            try:
                timings = runner(todo, jobs, address, progress, total=len(specs))
            finally:
                progress.close()
        t1 = time.perf_counter()
        _write_timings(out, timings)
        echo(f"statistics, tables, figures and report of {len(specs)} runs (bootstrap intervals: this takes a while)")
        written = collect_and_write(plan, out)
        echo(f"runs {t1 - t0:.1f} s, statistics and outputs {time.perf_counter() - t1:.1f} s")
        return written


def trials_on_disk(spec: dict) -> int:
    """The trials a run has learned as far as its folder says: its budget once its last
    evaluation is written, else the end of the last block in learning.csv (written with each
    checkpoint, so at most ``training.CHECKPOINT_SECONDS`` behind), short of the budget by
    one until then: a plan is at 100 % only when every run is complete."""
    budget = spec["points"][-1]
    if _job_done(spec):
        return budget
    return min(last_logged_trial(spec["run_dir"]), budget - 1)


def duration_text(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class PlanProgress:
    """What the driver shows while runs go: the share of the plan done (the runs under way read
    from their folders), the runs complete, and an estimate of the time left from the work this
    session has done per second of wall time (so from finished and running runs alike, their
    evaluations included). Off a terminal one line per tenth of the plan, each printed once (as
    ``train`` does): a bounded number whatever the plan's size; on a terminal (``live``) one line
    rewritten in place, every ``REFRESH_S``.

    A plan of the paper's learner alone counts trials. A plan with another learner (whose budget
    is in its own unit: gradient steps, environment steps) counts runs: a run of the paper's
    learner by the share of its trials learned, any other run as 0 until it is complete."""

    REFRESH_S = 1.0
    RUN = 1_000_000   # a run's worth of work where runs are counted (integer, like trials)

    def __init__(self, specs: list, todo: list, echo=print, live: bool = False, clock=time.perf_counter):
        self.echo, self.live, self.clock = echo, live, clock
        self.n_runs = len(specs)
        self.by_trials = all(s.get("learner", "paper") == "paper" for s in specs)
        self.total = sum(self._worth(s) for s in specs)
        todo_dirs = {s["run_dir"] for s in todo}
        self.complete = sum(self._worth(s) for s in specs if s["run_dir"] not in todo_dirs)
        self.n_complete = len(specs) - len(todo)
        self.learned = {s["run_dir"]: self._on_disk(s) for s in todo}   # runs not complete
        self.at_start = self.done()
        self.t0 = clock()
        self.printed_tenth = (10 * self.at_start) // self.total
        self.last_refresh = -math.inf
        self.shown = False

    def _worth(self, spec: dict) -> int:
        return spec["points"][-1] if self.by_trials else self.RUN

    def _on_disk(self, spec: dict) -> int:
        if self.by_trials:
            return trials_on_disk(spec)
        if spec.get("learner", "paper") == "paper":
            return self.RUN * trials_on_disk(spec) // spec["points"][-1]
        return 0   # counted when complete: its learning.csv is in its own unit

    def done(self) -> int:
        return self.complete + sum(self.learned.values())

    def finished(self, spec: dict):
        self.learned.pop(spec["run_dir"], None)
        self.complete += self._worth(spec)
        self.n_complete += 1

    def line(self) -> str:
        done, elapsed = self.done(), self.clock() - self.t0
        if self.by_trials:
            text = (f"{100 * done / self.total:3.0f} % of the trials ({done:,} of {self.total:,}), "
                    f"{self.n_complete}/{self.n_runs} runs complete, {duration_text(elapsed)} so far")
        else:
            text = (f"{100 * done / self.total:3.0f} % of the plan, "
                    f"{self.n_complete}/{self.n_runs} runs complete, {duration_text(elapsed)} so far")
        gained = done - self.at_start
        if gained > 0 and done < self.total:
            text += f", about {duration_text((self.total - done) * elapsed / gained)} left"
        return text

    def update(self, running=()):
        """Called every half second or so by the driver with the specs of the runs under way
        (after ``finished`` for those that have just finished)."""
        for spec in running:
            self.learned[spec["run_dir"]] = self._on_disk(spec)
        if self.live:
            now = self.clock()
            if now - self.last_refresh >= self.REFRESH_S:
                self.last_refresh = now
                sys.stderr.write("\r" + self.line() + "\x1b[K")
                sys.stderr.flush()
                self.shown = True
            return
        tenth = (10 * self.done()) // self.total
        if tenth > self.printed_tenth:
            self.printed_tenth = tenth
            self.echo(self.line())

    def say(self, text: str):
        """A message of its own (a worker died): on a terminal, on a line of its own."""
        self.close()
        self.echo(text)

    def close(self):
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.shown = False


def compile_kernels(config_text: str) -> None:
    """What a job compiles, compiled (or loaded from numba's cache) without a run, for that
    job's config (TOML text): for the paper's learner the learning loop and the evaluation's
    reach; for every other learner the environment's reset and step, single and vectorised
    (what its training and its reaching curve run)."""
    config = Config.from_dict(tomllib.loads(config_text))
    if config.training.learner == "paper":
        from ..analysis.evaluation import evaluate_learned
        from ..learning.policy import Policy
        from ..learning.training import compile_learning_loop
        from ..model.pairs import fig3_pairs
        fresh = compile_learning_loop(config)
        evaluate_learned(Policy(config, fresh.w_in, fresh.w_out), fig3_pairs()[:1], config.task.eval_dt)  # one reach
        return
    import numpy as np
    from ..model.pairs import fig3_pairs
    from ..rl.hand_reach import HandReachEnv
    from ..rl.vector import HandReachVectorEnv
    single, vector = HandReachEnv(config), HandReachVectorEnv(2, config)
    for env in (single, vector):
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))
    pair = fig3_pairs()[0]
    try:        # a given pair (the reaching curve's); where the geometry refuses it, its first use compiles it
        single.reset(options={"start": pair[:2], "target": pair[2:]})
    except HandreachError:
        pass
    single.close()
    vector.close()


def _kernels(kind: str):
    """The compiled functions a job of ``kind`` ("paper" or "env": every other learner) calls
    from Python, each compiled with its callees."""
    if kind == "paper":
        from ..core import learner
        from ..core import metrics as metrics_kernels
        return learner.trials, metrics_kernels.reach_pairs
    from ..core import env_step
    return env_step.reset_arm, env_step.reset_arms, env_step.step_arms, env_step.place_arm


def kernels_cached(kind: str = "paper") -> bool:
    """Whether numba's cache holds what a job of ``kind`` compiles (``_kernels``: their index
    files; any doubt answers no)."""
    try:
        return all(os.path.exists(kernel._cache._cache_file._index_path) for kernel in _kernels(kind))
    except Exception:       # noqa: BLE001 - numba's private layout: a wrong answer only costs a compile
        return False


COMPILING = {"paper": "the learning loop and the evaluation", "env": "the environment's reset and step"}


def _compile_first(todo, jobs) -> list[tuple[str, str]]:
    """(kind, config) of the first job of each kind (``_kernels``) that two or more jobs share
    and numba's cache lacks: on a fresh machine or a changed source, two workers would
    otherwise each compile the same kernels at once (~20 s of a core each on an idle machine,
    all of it repeated in every worker). Each is compiled once before the runs start, the
    kinds side by side in different workers."""
    if jobs < 2 or len(todo) < 2:
        return []
    by_kind = {}
    for spec in todo:
        by_kind.setdefault("paper" if spec["learner"] == "paper" else "env", []).append(spec)
    return [(kind, specs[0]["config"]) for kind, specs in by_kind.items()
            if len(specs) >= 2 and not kernels_cached(kind)]


def _run_local(todo, jobs, address, progress, total) -> dict:
    attempts = {s["run_dir"]: 0 for s in todo}
    timings = {}
    pending = list(todo)
    context = get_context("spawn")   # a fresh interpreter per worker: no state shared with numba
    first_compile = _compile_first(todo, jobs)
    with _Stop() as stop:
        while pending:
            # The signal the workers are to pass on to their jobs (0: none), read by their watchdogs.
            pass_on = context.Value("i", 0, lock=False)
            pool = ProcessPoolExecutor(max_workers=min(jobs, len(pending)), mp_context=context,
                                       initializer=worker_init, initargs=(os.getpid(), pass_on))
            futures = {}
            try:
                if first_compile:
                    # One worker compiles each kind, then every worker loads the cache they wrote.
                    what = [COMPILING[kind] for kind, _ in first_compile]
                    where = "in one worker" + (f" and {what[1]} in another" if len(what) > 1 else "")
                    progress.say(f"compiling {what[0]} once, {where} (numba caches them; about 20 s on an idle "
                                 f"core), then the runs")
                    compiling = [pool.submit(compile_kernels, config) for _, config in first_compile]
                    first_compile = []
                    while not all(c.done() for c in compiling) and stop.signum is None:
                        wait(compiling, timeout=0.5)
                    if stop.signum is None:
                        for c in compiling:
                            c.result()          # BrokenProcessPool if a worker died: a new pool below
                queue = list(pending)
                while (queue or futures) and stop.signum is None:
                    while queue and len(futures) < jobs:
                        spec = queue.pop(0)
                        attempts[spec["run_dir"]] += 1
                        futures[pool.submit(run_job, spec)] = spec
                    finished, _ = wait(list(futures), timeout=0.5, return_when=FIRST_COMPLETED)
                    for future in finished:
                        spec = futures.pop(future)
                        try:
                            result = future.result()   # BrokenProcessPool if a worker died
                        except TrainingInterrupted:
                            if stop.signum is not None:
                                continue           # our own Ctrl-C reached the worker too
                            raise HandreachError(f"{spec['run_dir']}: its worker was stopped by a signal; "
                                                 f"run the plan again to resume it") from None
                        timings[spec["run_dir"]] = result["seconds"]
                        pending.remove(spec)
                        progress.finished(spec)
                    progress.update(futures.values())
            except BrokenProcessPool:
                # A worker died (SIGKILL, out of memory): its job and the ones beside it are
                # resumable from their folders; start a new pool for everything not done.
                for spec in futures.values():
                    if attempts[spec["run_dir"]] >= MAX_ATTEMPTS:
                        raise HandreachError(f"{spec['run_dir']}: its worker died {MAX_ATTEMPTS} times; "
                                             f"see that run folder") from None
                progress.say(f"a worker died; restarting {len(pending)} unfinished run(s) from their checkpoints")
                continue
            finally:
                if stop.signum is not None:
                    # Each running ``train`` saves a checkpoint and stops (an idle worker ignores SIGINT).
                    pass_on.value = signal.SIGTERM if stop.signum == signal.SIGTERM else signal.SIGINT
                pool.shutdown(wait=True, cancel_futures=True)
            if stop.signum is not None:
                raise ExperimentInterrupted(stop.signum, total - len(pending), total)
    return timings


RAY_CONNECT_TIMEOUT_S = 5.0
# An HTTP/2 client's connection preface and an empty SETTINGS frame: a Ray head's GCS port is a
# gRPC server, which must answer with a SETTINGS frame of its own (RFC 9113, section 3.4).
_HTTP2_HELLO = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


def _check_ray(address, timeout: float = RAY_CONNECT_TIMEOUT_S):
    """Ray installed, and a HOST:PORT address answering as a gRPC server within ``timeout``:
    ``ray.init`` itself retries a missing head for a minute and answers no signal meanwhile.
    ``auto`` and ``ray://`` addresses are left to Ray's own lookup, as is a head with TLS
    (``RAY_USE_TLS``), which does not speak plain HTTP/2."""
    try:
        import ray  # noqa: F401
    except ImportError:
        raise HandreachError("--engine ray needs Ray: pip install 'handreach[ray]'") from None
    if address is None or address == "auto":
        return
    scheme, sep, rest = address.rpartition("://")
    host, colon, port = rest.rpartition(":")
    if (sep and scheme != "ray") or not colon or not port.isdigit() or not 1 <= int(port) <= 65535 \
            or (sep and not host.strip("[]")):
        # Ray's own parse of a malformed address ends in a Traceback, after DIR is written.
        raise HandreachError(f"--address {address!r}: not a Ray address; allowed: auto, HOST:PORT or "
                             f"ray://HOST:PORT (PORT 1..65535)")
    if sep:
        return   # Ray Client's server: left to Ray's own lookup
    host = host.strip("[]") or "127.0.0.1"
    hint = "is a Ray head running there (ray start --head --port PORT)?"
    try:
        with socket.create_connection((host, int(port)), timeout=timeout) as conn:
            if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
                return
            conn.sendall(_HTTP2_HELLO)
            reply = b""
            while len(reply) < 9:
                part = conn.recv(9 - len(reply))
                if not part:
                    break
                reply += part
    except TimeoutError:
        raise HandreachError(f"--address {address}: no answer within {timeout:g} s; {hint}") from None
    except OSError as exc:
        raise HandreachError(f"--address {address}: cannot connect ({exc.strerror or exc}); {hint}") from None
    if len(reply) < 9 or reply[3] != 4:
        raise HandreachError(f"--address {address}: what answers there is not a Ray head (not a gRPC server); {hint}")


def _run_ray(todo, jobs, address, progress, total) -> dict:
    import ray
    started_here = not ray.is_initialized()
    if started_here:
        kwargs = dict(address=address, include_dashboard=False, log_to_driver=False,
                      configure_logging=False)
        if address is None:
            kwargs["num_cpus"] = jobs
        try:
            ray.init(**kwargs)
        except Exception as exc:   # Ray's errors have no common base; any is one line here
            raise HandreachError(f"--address {address}: cannot join a Ray cluster ({type(exc).__name__}: "
                                 f"{exc})".splitlines()[0]) from None
    # A worker killed mid-run is a system failure: Ray runs the task again, and it resumes.
    remote_job = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1, retry_exceptions=False)(run_job)
    timings = {}
    refs = {}
    queue = list(todo)
    try:
        with _Stop() as stop:
            while (queue or refs) and stop.signum is None:
                while queue and len(refs) < jobs:
                    spec = queue.pop(0)
                    refs[remote_job.remote(spec)] = spec
                ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
                for ref in ready:
                    spec = refs.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        cause = exc.cause if isinstance(getattr(exc, "cause", None), HandreachError) else None
                        raise (cause or HandreachError(f"{spec['run_dir']}: {str(exc).splitlines()[0]}")) from None
                    except ray.exceptions.RayError as exc:
                        raise HandreachError(f"{spec['run_dir']}: Ray gave up on it "
                                             f"({type(exc).__name__})") from None
                    timings[spec["run_dir"]] = result["seconds"]
                    progress.finished(spec)
                progress.update(refs.values())
            if stop.signum is not None:
                for ref in refs:
                    ray.cancel(ref)   # KeyboardInterrupt in the task: train checkpoints and stops
                raise ExperimentInterrupted(stop.signum, total - len(queue) - len(refs), total)
    finally:
        if started_here:
            ray.shutdown()
    return timings


def _write_timings(out: Path, timings: dict):
    path = out / "timings.csv"
    rows = {}
    if path.is_file():
        with open(path, encoding="utf-8") as f:
            rows = {r["run_dir"]: r["seconds"] for r in csv.DictReader(f)}
    rows.update({k: repr(v) for k, v in timings.items()})
    atomic_write_text(path, "run_dir,seconds\n" + "".join(f"{k},{v}\n" for k, v in sorted(rows.items())))


# ---- outputs -------------------------------------------------------------------------------

# One number per run and point for each: rates over all reaches, and for the
# per-reach metrics of the successful reaches their median over the pairs
# (docs/metrics.md). The 12 Fig. 3 pairs add their own few.
RATE_METRICS = ("success_rate", "penalty_rate", "timeout_rate", "mean_time_s", "single_peak_fraction",
                "straight_fraction", "bell_shaped_fraction", "human_like_fraction", "human_like_t0_fraction",
                "ended_at_rest_fraction")
MEDIAN_METRICS = ("path_length_ratio", "time_to_peak_accel_ratio", "time_to_peak_ratio",
                  "peak_to_mean_speed_ratio", "accel_decel_time_ratio", "speed_skewness", "speed_kurtosis",
                  "ldlj", "sparc", "initial_direction_error_deg", "endpoint_error_m", "peak_speed",
                  # on the movement (5 % onset to 5 % offset), the measures the human-like rule reads
                  "movement_time_s", "movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio",
                  "movement_peak_to_mean_speed_ratio", "movement_bell_rmse")
FIG3_RATES, FIG3_MEDIANS = ("success_rate", "bell_shaped_fraction"), ("path_length_ratio",)


def summary_metrics(summary: dict, rates=RATE_METRICS, medians=MEDIAN_METRICS, prefix: str = "") -> dict:
    """The metrics of one evaluation summary that runs.csv carries (absent ones are skipped)."""
    row = {}
    for key in rates:
        if key in summary:
            row[prefix + key] = _number(summary[key])
    for key in medians:
        value = summary.get(key)
        if isinstance(value, dict) and "median" in value:
            row[f"{prefix}{key}_median"] = _number(value["median"])
    return row


def _read_result(path: Path) -> dict:
    """One evaluation point's result JSON, refused in one line if damaged."""
    try:
        result = json.loads(read_limited(path, "result", JSON_LIMIT))
    except HandreachError:
        raise
    except ValueError as exc:
        raise HandreachError(f"{path}: not valid JSON ({exc}); delete it to evaluate that point again") from None
    if not isinstance(result, dict) or "fig3" not in result:
        raise HandreachError(f"{path}: not an evaluation point's result (no fig3); delete it to evaluate "
                             f"that point again")
    return result


def _with_late_flags(summary: dict, rows_csv: Path) -> dict:
    """The summary with the fraction of every ``metrics.FLAG_NAMES`` class (``metrics.with_flag_fractions``:
    a class defined after the run was evaluated is computed from its per-reach rows)."""
    reached = None
    if any(f"{flag}_fraction" not in summary for flag in metrics.FLAG_NAMES) and rows_csv.is_file():
        with open(rows_csv, encoding="utf-8") as f:
            reached = [r for r in csv.DictReader(f) if r["outcome"] == "reached"]
    return metrics.with_flag_fractions(summary, reached)


def _number(value) -> float:
    return math.nan if value is None else float(value)


def gradient_stop(folder: Path, config: Config) -> dict:
    """A gradient run's stop, from its baseline.json: ``gradient_steps_trained`` (the steps it
    took) and ``stopped_on_plateau`` (1 where the plateau rule ended it, 0 at its budget), so
    that a summary says over seeds whether the runs were trained to a plateau. Other learners:
    none. (Its CPU time is not here: runs.csv holds what a rerun repeats bit for bit.)"""
    if config.training.learner != "gradient":
        return {}
    from ..learning.runs import BASELINE_FILE
    try:
        record = json.loads(read_limited(folder / BASELINE_FILE, "baseline", JSON_LIMIT))
        steps, reason = int(record["stopped_at"]), record["reason"]
    except (ValueError, KeyError, TypeError) as exc:   # read_limited names an unreadable file itself
        raise HandreachError(f"{folder / BASELINE_FILE}: no readable stop of the gradient run "
                             f"({type(exc).__name__}: {exc})") from None
    return dict(gradient_steps_trained=steps, stopped_on_plateau=1.0 if reason == "plateau" else 0.0)


def collect(plan: Plan, out: Path, partial: bool = False) -> tuple[list, dict]:
    """The rows of runs.csv and the learning curves, from the files of the plan's runs;
    ``partial``: only the runs evaluated at every point so far (a plan under way)."""
    runs, curves = [], {}
    for run in plan.runs:
        folder = out / run.folder
        if partial and not all(point_file(folder, t).is_file() for t in plan.points):
            continue
        curve = read_learning(folder)
        if run.config.training.learner == "paper":   # the others' curves count environment or gradient steps
            curves[(run.condition, run.seed)] = curve
        stop = gradient_stop(folder, run.config)
        for trials in plan.points:
            path = point_file(folder, trials)
            result = _read_result(path)
            row = dict(condition=run.condition, **plan.conditions[run.condition] if plan.factors else {},
                       seed=run.seed, trials=trials)
            if "pairs" in result:
                row.update(summary_metrics(_with_late_flags(result["pairs"], path.with_suffix(".csv"))))
            row.update(summary_metrics(result["fig3"], FIG3_RATES, FIG3_MEDIANS, prefix="fig3_"))
            row.update(stop)
            ends = curve.get("trial_end")
            if ends is not None and len(ends):
                at = [i for i, e in enumerate(ends) if e <= trials]
                row["final_block_success"] = float(curve["success"][at[-1]]) if at else math.nan
            runs.append(row)
    return runs, curves


def collect_and_write(plan: Plan, out: Path, partial: bool = False) -> list:
    """The outputs into DIR; ``partial``: of the runs finished so far, into DIR/partial."""
    from .report import write_outputs
    runs, curves = collect(plan, out, partial)
    text, target = plan.text, out
    if partial:
        if not any(r["condition"] == plan.control for r in runs):
            raise HandreachError(f"{out}: no run of the control ({plan.control}) is complete yet: nothing to compare")
        done = len({(r["condition"], r["seed"]) for r in runs})
        text = f"# PARTIAL: {done} of {len(plan.runs)} runs complete when these outputs were written\n" + text
        target = out / PARTIAL_DIR
        target.mkdir(exist_ok=True)
    return write_outputs(target, runs, curves, plan.factors, plan.conditions, plan.control, text)


def write_partial(plan: Plan, out, echo=print) -> list:
    """The statistics and outputs of the runs a plan has finished so far, into DIR/partial;
    trains nothing and takes no lock, so the plan may be running meanwhile."""
    out = check_folder(plan, out)
    if not (out / PLAN_JSON).is_file():
        raise HandreachError(f"{out} holds no plan yet; run it first")
    written = collect_and_write(plan, out, partial=True)
    rows = (out / PARTIAL_DIR / "runs.csv").read_text(encoding="utf-8").splitlines()[1:]
    echo(f"outputs of the runs complete so far ({len(rows)} rows of runs.csv) -> {out / PARTIAL_DIR}")
    return written


SUMMARY_CONDITIONS = 10   # conditions named in the closing summary; summary.md has them all


def short_summary(plan: Plan, out) -> str:
    """What a finished plan ends with on the terminal: each condition's success and human-like
    fractions at the last evaluation point (means over seeds, from summary.csv), at most
    ``SUMMARY_CONDITIONS`` of them, and where the outputs are."""
    from .report import REPORT_HTML
    from .figures import FIGURE_DIR
    from .tables import COMPARISONS_MD, RUNS_CSV, SUMMARY_CSV, SUMMARY_MD
    out = Path(out)
    with open(out / SUMMARY_CSV, encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if int(float(r["trials"])) == plan.trials]

    def percent(row, metric):
        value = float(row.get(f"{metric}.mean") or "nan")
        return "-" if math.isnan(value) else f"{100 * value:.0f} %"

    lines = [f"At {plan.trials:,} trials (means over seeds; confidence intervals in {SUMMARY_MD}):"]
    for row in rows[:SUMMARY_CONDITIONS]:
        name = row["condition"] + (" (control)" if row["condition"] == plan.control else "")
        lines.append(f"  {name}: success {percent(row, 'success_rate')}, "
                     f"human-like {percent(row, 'human_like_fraction')}, {row['n_seeds']} seed(s)")
    if len(rows) > SUMMARY_CONDITIONS:
        lines.append(f"  ... and {len(rows) - SUMMARY_CONDITIONS} more conditions in {SUMMARY_MD}")
    lines.append(f"Outputs in {out}: {REPORT_HTML} (the report), {SUMMARY_MD}, {COMPARISONS_MD}, {RUNS_CSV}, "
                 f"{FIGURE_DIR}/")
    return "\n".join(lines)


def echo_stderr(text):
    print(text, file=sys.stderr, flush=True)
