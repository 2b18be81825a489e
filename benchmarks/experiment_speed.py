"""Speed of the experiment engine, as ratios measured in one run on one machine.

1. ``--jobs 2`` against ``--jobs 1`` on the same 20-run plan (goal: <= 0.55 of the
   time on 2 cores);
2. the Ray engine against the local pool at the same parallelism (``--jobs 2``), on
   a Ray head started here (``ray start --head``) before the clock starts (goal:
   overhead <= 10 %).

Each plan runs into a fresh folder; the numba cache is warmed first, so every
engine pays the same per-worker start. Wall-clock seconds.

    python benchmarks/experiment_speed.py [--trials 20000] [--runs 20]
"""
from __future__ import annotations

import argparse
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PLAN = """
[plan]
seeds = {{first = 0, count = {seeds}}}
trials = {trials}

[factors]
"learner.actor_rule" = ["printed", "td"]

[evaluation]
n = 20
"""


def run_plan(plan: Path, out: Path, *extra, env=None) -> tuple[float, float]:
    """(wall seconds of the whole command, seconds of its runs phase as the engine reports it)."""
    t0 = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "handreach.cli", "experiment", str(plan), "--out", str(out),
                             *extra], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    wall = time.perf_counter() - t0
    if result.returncode != 0:
        sys.exit(f"experiment {' '.join(extra)} failed:\n{result.stderr[-3000:]}")
    runs = [line for line in result.stderr.splitlines() if line.startswith("runs ")]
    return wall, float(runs[-1].split()[1]) if runs else float("nan")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20000)
    parser.add_argument("--runs", type=int, default=20, help="runs in the plan (even: 2 conditions)")
    parser.add_argument("--no-ray", action="store_true")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="handreach-bench-"))
    plan = work / "plan.toml"
    plan.write_text(PLAN.format(seeds=args.runs // 2, trials=args.trials))
    warm = work / "warm.toml"
    warm.write_text(PLAN.format(seeds=1, trials=50))
    run_plan(warm, work / "warm")   # numba cache, imports: paid once, before any clock
    print(f"{args.runs}-run plan, {args.trials:,} trials a run, {os.cpu_count()} CPUs")
    (t1, r1) = run_plan(plan, work / "jobs1", "--jobs", "1")
    (t2, r2) = run_plan(plan, work / "jobs2", "--jobs", "2")
    print("wall seconds: whole command (runs phase: training and evaluation, without the one statistics step)")
    print(f"local --jobs 1: {t1:7.1f} s ({r1:.1f} s)")
    print(f"local --jobs 2: {t2:7.1f} s ({r2:.1f} s)   ratio {t2 / t1:.3f}, runs phase {r2 / r1:.3f} (goal <= 0.55)")
    same = (work / "jobs1" / "runs.csv").read_bytes() == (work / "jobs2" / "runs.csv").read_bytes()
    print(f"runs.csv identical: {same}")
    if not args.no_ray:
        ray = shutil.which("ray", path=os.path.dirname(sys.executable)) or "ray"
        token = work / "auth_token"
        token.write_text(secrets.token_hex(32))
        env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_TOKEN_PATH=str(token))
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        # --block: stopping this process stops this head alone (not every Ray on the machine).
        head = subprocess.Popen([ray, "start", "--head", "--block", "--port", str(port), "--num-cpus", "2",
                                 "--include-dashboard=false", "--disable-usage-stats", "--temp-dir", str(work / "ray-temp")],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for line in head.stdout:
            if "Ray runtime started" in line:
                break
        try:
            address = f"127.0.0.1:{port}"
            run_plan(warm, work / "ray-warm", "--engine", "ray", "--address", address, env=env)
            (tr, rr) = run_plan(plan, work / "ray", "--jobs", "2", "--engine", "ray", "--address", address, env=env)
        finally:
            head.terminate()
            head.wait(timeout=120)
        print(f"ray    --jobs 2: {tr:7.1f} s ({rr:.1f} s)   overhead {100 * (tr / t2 - 1):+.1f} %, runs phase "
              f"{100 * (rr / r2 - 1):+.1f} % against local --jobs 2 (goal <= 10 %)")
        same = (work / "ray" / "runs.csv").read_bytes() == (work / "jobs2" / "runs.csv").read_bytes()
        print(f"runs.csv identical to local: {same}")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
