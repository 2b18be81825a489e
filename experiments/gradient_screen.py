"""The gradient-trained controller's screen: seeds x plants, each trained, then evaluated
by 'handreach evaluate' on 1,000 random pairs, one after the other; prints a markdown table.

    python experiments/gradient_screen.py [--seeds 0 1 2] [--steps N] [--runs runs] [--set name=value ...]

Plants: the paper's (the default Config) and configs/human-like.toml's (40 ms actuator lag,
no joint-speed clip). Run folders: RUNS/PREFIX-<plant>-<seed> (an existing one is reused,
not retrained). The table: per seed, success, human-like by the movement rule and by the
t = 0 rule, and the medians over reached reaches of the movement metrics.
"""
import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLANTS = {"paper": None, "human-like": "configs/human-like.toml"}
MEDIANS = [("time_to_peak_ratio", "t peak speed / T"), ("time_to_peak_accel_ratio", "t peak accel / T"),
           ("peak_to_mean_speed_ratio", "peak/mean"), ("bell_rmse", "shape RMSE"),
           ("path_length_ratio", "path ratio"), ("movement_time_to_peak_ratio", "t peak speed / T_m (movement)"),
           ("movement_bell_rmse", "shape RMSE (movement)"), ("time_s", "T [s]")]


def timed(cmd) -> float:
    print("$ " + " ".join(cmd), file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=None, help="gradient steps (default: the trainer's)")
    p.add_argument("--n", type=int, default=1000, help="evaluation pairs")
    p.add_argument("--runs", default="runs")
    p.add_argument("--prefix", default="gradient", help="run folders are RUNS/PREFIX-<plant>-<seed>")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = p.parse_args(argv)
    py = sys.executable
    rows = []
    # Seed by seed, both plants each: a screen cut short still compares the plants.
    for seed in args.seeds:
        for plant, config in PLANTS.items():
            out = Path(args.runs) / f"{args.prefix}-{plant}-{seed}"
            train_s = eval_s = None
            if not (out / "baseline.json").is_file():
                cmd = [py, "experiments/gradient_controller.py", "--seed", str(seed), "--out", str(out),
                       "--n-eval", "0", "--quiet"]
                cmd += ["--steps", str(args.steps)] if args.steps else []
                cmd += ["--config", config] if config else []
                for s in args.set:
                    cmd += ["--set", s]
                train_s = timed(cmd)
            eval_s = timed([py, "-m", "handreach", "evaluate", str(out), "--n", str(args.n), "--quiet"])
            s = json.loads((ROOT / out / "evaluation.json").read_text())
            record = json.loads((ROOT / out / "baseline.json").read_text())
            rows.append((plant, seed, s, record, train_s, eval_s))
    rows.sort(key=lambda r: (list(PLANTS).index(r[0]), r[1]))
    head = ["plant", "seed", "success", "human-like", "human-like (t0)"] + [name for _, name in MEDIANS] + \
        ["train s (CPU s)", "evaluate s"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for plant, seed, s, record, train_s, eval_s in rows:
        def pct(key, s=s):
            v = s.get(key)
            return "n/a" if v is None else f"{100 * v:.1f}%"
        med = [s[k]["median"] for k, _ in MEDIANS]
        cells = [plant, str(seed), pct("success_rate"), pct("human_like_fraction"), pct("human_like_t0_fraction")]
        cells += ["n/a" if m is None else f"{m:.3f}" for m in med]
        cpu = record.get("train_cpu_seconds")
        cells += [f"{record['train_seconds']:.0f}" + ("" if cpu is None else f" ({cpu:.0f})"), f"{eval_s:.0f}"]
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
