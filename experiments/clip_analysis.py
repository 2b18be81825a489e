"""Do the flat-topped speed curves come from the joint-speed clip? Per run, the reaches
that touch the clip against those that never do, and short against long reaches.

For each run folder (an experiment's ``runs/<condition>/seed<S>`` or any
``handreach train`` folder) the learned policy reaches the 1,000 evaluation pairs
(``evaluation.random_pairs``, the evaluation seed) at the evaluation step; a reach
"touches the clip" when a joint speed reaches task.velocity_limit at any step.
``--checkpoint T`` takes the weights an experiment saved at T trials
(``evaluations/checkpoint-T.npz``) instead of the folder's last checkpoint.

    python experiments/clip_analysis.py RUN [RUN ...] [--checkpoint 1000000] [--n 1000]

Prints one row per run and a last row of the means over runs (the run is the unit).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from handreach.analysis import metrics
from handreach.analysis.evaluation import random_pairs
from handreach.learning.policy import Policy
from handreach.learning.runs import load_checkpoint, load_config


def load_policy(run_dir: Path, trials: int | None) -> Policy:
    config = load_config(run_dir)
    if trials is None:
        ckpt = load_checkpoint(run_dir, config)
        return Policy(config, ckpt.w_in, ckpt.w_out)
    with np.load(run_dir / "evaluations" / f"checkpoint-{trials}.npz", allow_pickle=False) as data:
        return Policy(config, data["w_in"], data["w_out"])


def analyse(policy: Policy, pairs) -> dict:
    limit = policy.config.task.velocity_limit
    rows = []
    for hx, hy, tx, ty in pairs:
        reach = policy.reach((hx, hy), (tx, ty))
        if not reach.reached:
            continue
        m = metrics.movement_metrics(reach.t, reach.hand, reach.speed, target=(tx, ty))
        touches = bool(np.max(np.abs(reach.states[:, 2:4])) >= limit - 1e-12)
        rows.append((touches, float(np.hypot(tx - hx, ty - hy)), m))
    touching = [m for t, _, m in rows if t]
    free = [m for t, _, m in rows if not t]
    distances = np.array([d for _, d, _ in rows])
    short = [m for _, d, m in rows if d <= np.percentile(distances, 100 / 3)]
    long_ = [m for _, d, m in rows if d >= np.percentile(distances, 200 / 3)]

    def fraction(ms, key):
        return float(np.mean([bool(m[key]) for m in ms])) if ms else float("nan")

    return dict(
        reached=len(rows) / len(pairs),
        touch_clip=len(touching) / len(rows) if rows else float("nan"),
        accel_peak_at_start=float(np.mean([m["time_to_peak_accel_ratio"] == 0.0 for _, _, m in rows])),
        time_to_peak_speed=float(np.median([m["time_to_peak_ratio"] for _, _, m in rows])),
        bell_touching=fraction(touching, "bell_shaped"), bell_free=fraction(free, "bell_shaped"),
        human_touching=fraction(touching, "human_like"), human_free=fraction(free, "human_like"),
        single_peak_touching=float(np.mean([m["n_peaks"] == 1 for m in touching])) if touching else float("nan"),
        single_peak_free=float(np.mean([m["n_peaks"] == 1 for m in free])) if free else float("nan"),
        bell_short=fraction(short, "bell_shaped"), bell_long=fraction(long_, "bell_shaped"),
        peak_time_short=float(np.median([m["time_to_peak_ratio"] for m in short])) if short else float("nan"),
        peak_time_long=float(np.median([m["time_to_peak_ratio"] for m in long_])) if long_ else float("nan"),
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--checkpoint", type=int, metavar="T")
    parser.add_argument("--n", type=int, default=1000)
    args = parser.parse_args()
    results = []
    for run in args.runs:
        policy = load_policy(run, args.checkpoint)
        pairs = random_pairs(policy.config, args.n, policy.config.evaluation.seed)
        results.append((run, analyse(policy, pairs)))
    keys = list(results[0][1])
    print("| run | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for run, r in results:
        print(f"| {run.parent.name}/{run.name} | " + " | ".join(f"{r[k]:.3f}" for k in keys) + " |")
    print("| mean over runs | " + " | ".join(f"{np.nanmean([r[k] for _, r in results]):.3f}" for k in keys) + " |")
    if len(results) >= 5:
        paired(results)


PAIRS = (("bell_touching", "bell_free"), ("human_touching", "human_free"),
         ("single_peak_touching", "single_peak_free"), ("bell_short", "bell_long"),
         ("peak_time_short", "peak_time_long"))


def paired(results):
    """Within-run differences, the run as the unit: mean, 95 % BCa bootstrap CI, Wilcoxon signed-rank p."""
    from scipy import stats
    print()
    print("| difference (per run) | mean | 95 % CI | Wilcoxon p |")
    print("|---|---|---|---|")
    for a, b in PAIRS:
        d = np.array([r[a] - r[b] for _, r in results])
        d = d[np.isfinite(d)]
        ci = stats.bootstrap((d,), np.mean, confidence_level=0.95, method="BCa", random_state=1).confidence_interval
        print(f"| {a} - {b} | {d.mean():+.4f} | [{ci.low:+.4f}, {ci.high:+.4f}] | {stats.wilcoxon(d).pvalue:.3g} |")


if __name__ == "__main__":
    main()
