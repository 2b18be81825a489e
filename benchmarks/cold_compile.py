"""Cold compile: `handreach train --trials 200 --n-eval 0 --quiet` with an empty numba
cache against the speed reference (the minimal numba loop) compiled with an empty
cache, in the same run, in alternating rounds.

Each measurement is a fresh interpreter with its own empty ``NUMBA_CACHE_DIR``; its
CPU time (user + system, from the child's resource usage) is the headline, wall
time is printed beside it (on the shared machine it also counts the other jobs).
Each side is also run a second time on the cache it just filled (a warm start):

- handreach: the whole command (imports, the config's checks, the run folder, the
  200 trials, the files), cold and warm; its compile = cold - warm;
- reference: import of the minimal loop and ``train(200, ...)`` (the learning loop
  and its callees, what the reference needs to learn), cold and warm; its
  compile = cold - warm.

The ratio is handreach's compile over the reference's (median of the rounds);
the ratio of the cold totals is printed too. ``--tree DIR`` (repeatable) adds other
source trees (folders holding ``src/handreach``, e.g. ``git archive COMMIT src |
tar -x -C DIR``), measured in the same rounds, so that a before and an after share
the load of the moment.

    .venv/bin/python benchmarks/cold_compile.py [--rounds 3] [--trials 200] [--reference PATH] [--tree DIR ...]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path

from machine import DEFAULT_REFERENCE, cpu_name, timed

ROOT = Path(__file__).resolve().parents[1]

REFERENCE_CODE = """
import sys
sys.path.insert(0, sys.argv[1])
import minimal_loop
minimal_loop.train(int(sys.argv[2]), 1, 1.0, 1.0, 0.5, 500, 0.02, 1.0, 0, 1.05)
"""

ONE_THREAD = {v: "1" for v in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def handreach_pair(tree: Path, trials: int, tmp: Path) -> dict:
    """Cold then warm `handreach train` of ``tree`` on a fresh cache."""
    cache = Path(tempfile.mkdtemp(dir=tmp, prefix="cache-"))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tree / "src"), **ONE_THREAD)
    result = {}
    for kind in ("cold", "warm"):
        out = Path(tempfile.mkdtemp(dir=tmp, prefix="run-")) / "run"
        cmd = [sys.executable, "-m", "handreach", "train", "--out", str(out), "--trials", str(trials),
               "--n-eval", "0", "--quiet"]
        result[kind] = timed(cmd, env, tmp)[:2]
    result["files"] = sum(1 for p in cache.rglob("*.nbc"))
    return result


def reference_pair(path: Path, trials: int, tmp: Path) -> dict:
    cache = Path(tempfile.mkdtemp(dir=tmp, prefix="cache-"))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), **ONE_THREAD)
    env.pop("PYTHONPATH", None)
    cmd = [sys.executable, "-c", REFERENCE_CODE, str(path.parent), str(trials)]
    result = {kind: timed(cmd, env, tmp)[:2] for kind in ("cold", "warm")}
    result["files"] = sum(1 for p in cache.rglob("*.nbc"))
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    parser.add_argument("--trials", type=int, default=200, help="trials of each run (default 200)")
    parser.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE, help="path of the minimal numba loop")
    parser.add_argument("--tree", type=Path, action="append", default=[],
                        help="another source tree (holds src/handreach) to measure in the same rounds")
    args = parser.parse_args(argv)
    if not args.reference.is_file():
        sys.exit(f"speed reference not found at {args.reference} (pass --reference PATH)")
    trees = [ROOT] + [t.resolve() for t in args.tree]
    import numba
    import numpy
    print(f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs; python {platform.python_version()}, "
          f"numpy {numpy.__version__}, numba {numba.__version__}; load average {os.getloadavg()[0]:.1f}")
    print(f"reference: {args.reference.resolve()}")
    names = [str(t) for t in trees]
    rows = {name: [] for name in names + ["reference"]}
    with tempfile.TemporaryDirectory(prefix="cold-compile-") as tmp:
        for r in range(args.rounds):
            jobs = [("reference", None)] + [(str(t), t) for t in trees]
            if r % 2:
                jobs.reverse()
            for name, tree in jobs:
                if tree is None:
                    rows[name].append(reference_pair(args.reference.resolve(), args.trials, Path(tmp)))
                else:
                    rows[name].append(handreach_pair(tree, args.trials, Path(tmp)))
                m = rows[name][-1]
                print(f"round {r} {name if tree is None else Path(name).name:>12}: cold {m['cold'][0]:6.2f} s CPU "
                      f"({m['cold'][1]:6.2f} s wall), warm {m['warm'][0]:5.2f} s CPU ({m['warm'][1]:5.2f} s wall), "
                      f"{m['files']} cached specialisations", flush=True)
    ref = rows["reference"]
    print()
    print("CPU seconds, median of rounds (compile = cold - warm); ratio of the medians over the reference's")
    print(f"{'':>34}{'cold':>8}{'warm':>8}{'compile':>9}{'cold ratio':>12}{'compile ratio':>15}")

    def med(ms, key):
        return statistics.median(m[key][0] for m in ms)

    def med_compile(ms):
        return statistics.median(m["cold"][0] - m["warm"][0] for m in ms)

    rc, rw, rcomp = med(ref, "cold"), med(ref, "warm"), med_compile(ref)
    print(f"{'reference (minimal loop)':>34}{rc:8.2f}{rw:8.2f}{rcomp:9.2f}")
    for name in names:
        ms = rows[name]
        c, w, comp = med(ms, "cold"), med(ms, "warm"), med_compile(ms)
        per_round = [(m["cold"][0] - m["warm"][0]) / (q["cold"][0] - q["warm"][0]) for m, q in zip(ms, ref)]
        label = name if len(name) <= 34 else "..." + name[-31:]
        print(f"{label:>34}{c:8.2f}{w:8.2f}{comp:9.2f}{c / rc:11.2f}x{comp / rcomp:14.2f}x"
              f"   (per round {', '.join(f'{x:.2f}' for x in per_round)})")
    print(f"goal: compile ratio <= 3x; load average at the end {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
