"""CPU seconds per gradient step: the eager rollout against gradient.compile's (torch.compile of
one step of policy and plant, ``gradient.controller.CompiledStep``), in the same run, in
alternating rounds, on one thread.

For each config (default: docs/results/gradient/gru-screen.toml, the GRU-64 screen, and
configs/gradient-torque-seen.toml, the MLP "64,64"), with its batch and horizon, no learning-curve
rows (their core reaches are the same either way) and no plateau stop:

- first step, in a fresh interpreter each: the trainer built (for compile: the compile of the
  step's forward and backward) and its first gradient step, CPU time (the process and its
  children, which are the C++ compiler's runs) and wall time; eager, then compiled with an empty
  inductor cache (TORCHINDUCTOR_CACHE_DIR a new temporary folder, as on a fresh machine), then
  compiled again on the cache that run filled (warm); each goes on to 3 steps, untimed, and the
  cold and warm compiled runs must end in the same bits (losses and a digest of the weights);
- steady state: ``--rounds`` rounds of ``--steps`` gradient steps of an eager trainer and a
  compiled one from the same seed (the compiled one built before the rounds, its compile not
  in them; it is in the first step above), CPU time per step by this process's clock; the
  ratio eager / compiled per round, their median;
- agreement: the two trainers step together over all the rounds' steps, so the largest
  relative difference of their training losses at the same step, and of their weights after.

    .venv/bin/python benchmarks/gradient_step.py [--config FILE ...] [--steps 10] [--rounds 3]
                                                 [--seed 0] [--no-first-step]
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402

from handreach.config import Config  # noqa: E402
from handreach.gradient import controller  # noqa: E402

from machine import cpu_name  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CONFIGS = (ROOT / "docs" / "results" / "gradient" / "gru-screen.toml",
                   ROOT / "configs" / "gradient-torque-seen.toml")

FIRST_STEP = """
import hashlib, json, resource, sys, time
def cpu():
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
w0, c0 = time.perf_counter(), cpu()
from handreach.config import Config
from handreach.gradient import controller
config = Config.from_dict(json.loads(sys.argv[1]))
w1, c1 = time.perf_counter(), cpu()
@controller.deterministic
def first():
    t = controller.new_trainer(config)
    w2, c2 = time.perf_counter(), cpu()
    controller.advance(t, 1)
    w3, c3 = time.perf_counter(), cpu()
    controller.advance(t, 3)   # not timed: the bits after two backward passes
    digest = hashlib.sha256(b"".join(v.detach().numpy().tobytes() for v in t.policy.state_dict().values()))
    return w2, c2, w3, c3, t.losses, digest.hexdigest()[:16]
w2, c2, w3, c3, losses, digest = first()
print(json.dumps(dict(import_cpu=c1 - c0, build_cpu=c2 - c1, step_cpu=c3 - c2, build_wall=w2 - w1,
                      step_wall=w3 - w2, loss=losses[0], losses=losses, digest=digest)))
"""


def bench_config(path: Path, seed: int) -> Config:
    config = Config.load(path).replace(training={"seed": seed, "learner": "gradient"})
    return config.replace(gradient={"curve_rows": 0, "plateau_steps": 0})


def first_step(config: Config, compile_: bool, cache_dir: str | None) -> dict:
    """A fresh interpreter's trainer build and first gradient step (CPU with its children, wall)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    if cache_dir is not None:
        env["TORCHINDUCTOR_CACHE_DIR"] = cache_dir
    data = config.replace(gradient={"compile": compile_}).to_dict()
    out = subprocess.run([sys.executable, "-c", FIRST_STEP, json.dumps(data)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@controller.deterministic
def steady(config: Config, steps: int, rounds: int):
    """Per round (eager CPU s/step, compiled CPU s/step), the losses of both, the weights of both."""
    eager = controller.new_trainer(config.replace(gradient={"compile": False}))
    compiled = controller.new_trainer(config.replace(gradient={"compile": True}))
    rows = []
    for r in range(rounds):
        until = (r + 1) * steps
        c0 = time.process_time()
        controller.advance(eager, until)
        c1 = time.process_time()
        controller.advance(compiled, until)
        c2 = time.process_time()
        rows.append(((c1 - c0) / steps, (c2 - c1) / steps))
    return rows, eager, compiled


def max_relative(a, b) -> float:
    return max(abs(x - y) / max(abs(x), 1e-300) for x, y in zip(a, b))


def weights_relative(a, b) -> float:
    sa, sb = a.policy.state_dict(), b.policy.state_dict()
    return max(float((sa[k] - sb[k]).abs().max() / sa[k].abs().max()) for k in sa)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, action="append", help="a config (repeatable; default: the GRU "
                        "screen's and configs/gradient-torque-seen.toml)")
    parser.add_argument("--steps", type=int, default=10, help="gradient steps per round of each (default 10)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="training.seed of both trainers (default 0)")
    parser.add_argument("--no-first-step", action="store_true", help="skip the fresh-interpreter first steps "
                        "(the compile from an empty cache takes a minute or more of CPU per config)")
    args = parser.parse_args(argv)
    configs = [p.resolve() for p in args.config] if args.config else list(DEFAULT_CONFIGS)

    print(f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs; python {platform.python_version()}, "
          f"torch {torch.__version__}; one thread; load average at the start {os.getloadavg()[0]:.1f}")
    for path in configs:
        config = bench_config(path, args.seed)
        s = config.gradient
        what = f"GRU {s.gru_size}" if s.policy == "gru" else f"MLP {s.hidden}"
        n_steps = controller.task_core.step_count(s.horizon, s.dt or config.task.eval_dt)
        print()
        print(f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: {what}, batch {s.batch}, "
              f"{n_steps} rollout steps of {s.dt or config.task.eval_dt} s, {config.n_inputs} inputs")

        if not args.no_first_step:
            runs = [("eager", first_step(config, False, None))]
            with tempfile.TemporaryDirectory() as empty:
                runs.append(("compiled, empty inductor cache", first_step(config, True, empty)))
                runs.append(("compiled, warm cache", first_step(config, True, empty)))
            print("  first step in a fresh interpreter (CPU incl. the C++ compiler's; wall in brackets):")
            for name, r in runs:
                print(f"    {name:<31} build {r['build_cpu']:7.1f} s ({r['build_wall']:6.1f}), first step "
                      f"{r['step_cpu']:5.2f} s ({r['step_wall']:5.2f}); together {r['build_cpu'] + r['step_cpu']:7.1f}"
                      f" s CPU; import {r['import_cpu']:.1f} s; loss {r['loss']:.15g}")
            cold, warm = runs[1][1], runs[2][1]
            same = cold["losses"] == warm["losses"] and cold["digest"] == warm["digest"]
            print(f"    compiled from an empty cache and from the warm one, 3 steps: "
                  f"{'the same bits' if same else 'DIFFERENT BITS'} (weights sha256 {cold['digest']}, "
                  f"{warm['digest']}); eager's first loss against compiled's: "
                  f"{abs(runs[0][1]['loss'] - cold['loss']) / abs(runs[0][1]['loss']):.1e} relative")

        rows, eager, compiled = steady(config, args.steps, args.rounds)
        print(f"  steady state, {args.steps} steps per round and rollout, CPU s per gradient step:")
        print(f"    {'round':>5}{'eager':>9}{'compiled':>10}{'ratio':>8}")
        for r, (e, c) in enumerate(rows):
            print(f"    {r:>5}{e:>9.3f}{c:>10.3f}{e / c:>7.2f}x")
        ratios = sorted(e / c for e, c in rows)
        e_all, c_all = sum(e for e, _ in rows), sum(c for _, c in rows)
        print(f"    eager / compiled: median of rounds {statistics.median(ratios):.2f}x (range {ratios[0]:.2f}-"
              f"{ratios[-1]:.2f}), over all rounds {e_all / c_all:.2f}x; fastest against fastest "
              f"{min(e for e, _ in rows) / min(c for _, c in rows):.2f}x")
        print(f"    agreement over {len(eager.losses)} steps: max relative loss difference "
              f"{max_relative(eager.losses, compiled.losses):.2e}; weights after, max relative difference "
              f"{weights_relative(eager, compiled):.2e}")
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
