"""What a fresh machine compiles beyond the learning loop: two waits of a first session, each
in fresh interpreters with an empty ``NUMBA_CACHE_DIR`` of their own, in alternating rounds
across the source trees given (a before and an after share the load of the moment):

- the evaluation: compile the learning loop, then time (CPU s) the evaluation of one pair
  without motor noise (the evaluation's own compile: the rollout, the movement measures), then
  that of one pair with ``[noise] in_evaluation``: what it compiles beyond the quiet
  evaluation's kernels (nothing, when both share one specialisation);
- learner plan: ``handreach experiment`` of the test suite's plan of every learner (the paper's,
  PPO, the gradient learner; 2 seeds, 1,000 trials or a few steps each, ``--jobs 2``, figures
  drawn), wall s and CPU s of the driver and its workers: on an empty cache its workers compile
  the learning loop, the evaluation and the environment's reset and step.

    .venv/bin/python benchmarks/first_compiles.py [--rounds 1] [--tree DIR ...]

``--tree DIR`` (repeatable; default: this checkout) names folders holding ``src/handreach``
and ``tests/test_experiment.py`` (e.g. a fresh clone of a commit); the first is the baseline the others' medians are
compared with. About 1.5 min a round a tree.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path

from machine import cpu_name, timed

ROOT = Path(__file__).resolve().parents[1]

EVALUATIONS = """
import time
from handreach.analysis.evaluation import evaluate_learned
from handreach.config import Config
from handreach.learning.policy import Policy
from handreach.learning.training import compile_learning_loop
from handreach.model.pairs import fig3_pairs
config = Config()
fresh = compile_learning_loop(config)
t = time.process_time()
evaluate_learned(Policy(config, fresh.w_in, fresh.w_out), fig3_pairs()[:1], 0.01)
print(time.process_time() - t)
noisy = Policy(config.replace("noise", signal_dependent=0.3, in_evaluation=True), fresh.w_in, fresh.w_out)
t = time.process_time()
evaluate_learned(noisy, fig3_pairs()[:1], 0.01)
print(time.process_time() - t)
"""

LEARNER_PLAN = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from test_experiment import LEARNER_PLAN
from handreach.cli import main
if __name__ == "__main__":      # the pool's spawned workers import this module again
    folder = Path(sys.argv[2])
    (folder / "learners.toml").write_text(LEARNER_PLAN)
    sys.exit(main(["experiment", str(folder / "learners.toml"), "--out", str(folder / "out"), "--jobs", "2"]))
"""


def run(code: str, tree: Path, *args: str) -> tuple[float, float, str]:
    """(CPU s, wall s, stdout) of ``python code`` on ``tree``'s source with an empty numba
    cache (``machine.timed``: the pool's workers counted)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        script = Path(tmp) / "bench.py"         # a file, so that spawned workers can import __main__
        script.write_text(code)
        return timed([sys.executable, str(script), *[a.replace("TMP", tmp) for a in args]], env)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--tree", action="append", type=Path, help="a folder holding src/handreach (repeatable)")
    args = parser.parse_args()
    trees = [t.resolve() for t in args.tree] if args.tree else [ROOT]
    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}; "
          f"python {platform.python_version()}")
    seen = {tree: [] for tree in trees}
    for r in range(args.rounds):
        for tree in trees if r % 2 == 0 else trees[::-1]:
            _, _, out = run(EVALUATIONS, tree)
            quiet, noisy = map(float, out.split()[-2:])
            cpu, wall, _ = run(LEARNER_PLAN, tree, str(tree / "tests"), "TMP")
            seen[tree].append((quiet, noisy, wall, cpu))
            print(f"round {r + 1}  {tree}: first evaluation {quiet:.2f} CPU s; noisy evaluation after a quiet "
                  f"one {noisy:.2f} CPU s; learner plan on an empty cache {wall:.1f} s wall, {cpu:.1f} CPU s")
    print(f"load at the end {os.getloadavg()[0]:.1f}")
    if len(trees) > 1:      # the first tree is the baseline of the others
        first = [statistics.median(column) for column in zip(*seen[trees[0]])]
        for tree in trees[1:]:
            medians = [statistics.median(column) for column in zip(*seen[tree])]
            print(f"{tree} against {trees[0]} (medians): first evaluation {medians[0]:.2f} against {first[0]:.2f} "
                  f"CPU s; noisy evaluation {medians[1]:.2f} against {first[1]:.2f} CPU s; learner plan "
                  f"{medians[2] / first[2]:.3f}x wall, {medians[3] / first[3]:.3f}x CPU")


if __name__ == "__main__":
    main()
