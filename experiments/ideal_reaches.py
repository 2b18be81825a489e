"""How much the paper's end of a trial caps human-likeness, measured on ideal reaches.

Straight minimum-jerk reaches (Flash & Hogan 1985) over the same 1,000 evaluation
pairs as every run (random, evaluation seed 12345), of fixed durations, sampled at
the evaluation step (0.01 s), are cut where a trial would end:

- "paper": the first sample touching the target (|dx|, |dy| < task.touch_size)
  below task.speed_limit (0.17 m/s), as the reward is given;
- "at rest": the first touching sample below stopping.speed (0.05 m/s);
- "whole": not cut (the bell to its end).

and the fraction that passes the human-like rule (``metrics.classify``, docs/metrics.md:
``human_like``, measured on the movement from its 5 % onset to its 5 % offset, and the
earlier ``human_like_t0``, from t = 0 to the end) is printed per duration and cut, with the
medians of the measures each rule reads.

    python experiments/ideal_reaches.py [--durations 0.3,0.5,0.8]
"""
from __future__ import annotations

import argparse

import numpy as np

from handreach.analysis import metrics
from handreach.config import Config
from handreach.analysis.evaluation import random_pairs
from handreach.human.minimum_jerk import hand_trajectory

CUTS = ("paper", "at rest", "whole")


def cut_index(hand, speed, target, touch, speed_limit):
    """Index of the first sample where the reach would end, or None."""
    touching = (np.abs(hand[:, 0] - target[0]) < touch) & (np.abs(hand[:, 1] - target[1]) < touch)
    ends = np.flatnonzero(touching & (speed < speed_limit))
    return int(ends[0]) if ends.size else None


def measure(config: Config, pairs, duration: float, dt: float) -> dict:
    t_full = np.arange(0.0, duration + 0.5 * dt, dt)
    limits = {"paper": config.task.speed_limit, "at rest": config.stopping.speed}
    counts = {cut: [] for cut in CUTS}
    for hx, hy, tx, ty in pairs:
        pos, vel, _ = hand_trajectory((hx, hy), (tx, ty), duration, t_full)
        speed = np.hypot(vel[:, 0], vel[:, 1])
        for cut in CUTS:
            end = len(t_full) - 1 if cut == "whole" else cut_index(pos, speed, (tx, ty), config.task.touch_size,
                                                                  limits[cut])
            if end is None or end < 2:
                counts[cut].append(None)
                continue
            counts[cut].append(metrics.movement_metrics(t_full[:end + 1], pos[:end + 1], speed[:end + 1],
                                                        target=(tx, ty)))
    return counts


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--durations", default="0.3,0.5,0.8")
    parser.add_argument("--n", type=int, default=1000)
    args = parser.parse_args()
    config = Config()
    pairs = random_pairs(config, args.n, config.evaluation.seed)
    dt = config.task.eval_dt
    print("| duration | cut | human-like | human-like (t0 rule) | time to peak speed | time to peak accel | peak/mean "
          "| bell rmse | t0: time to peak speed | t0: time to peak accel | t0: peak/mean |")
    print("|---" * 11 + "|")
    for duration in (float(d) for d in args.durations.split(",")):
        counts = measure(config, pairs, duration, dt)
        for cut in CUTS:
            ms = [m for m in counts[cut] if m is not None]

            def share(flag):
                return f"{100 * sum(m[flag] for m in ms) / len(pairs):.1f} %"

            def median(key):   # of the finite values, as the summaries (a reach cut before its peak has no bell rmse)
                values = np.array([m[key] for m in ms], dtype=float)
                values = values[np.isfinite(values)]
                return f"{float(np.median(values)) if values.size else float('nan'):.3f}"
            print(f"| {duration:.1f} s | {cut} | {share('human_like')} | {share('human_like_t0')} | "
                  + " | ".join(median(f"movement_{key}") for key in ("time_to_peak_ratio", "time_to_peak_accel_ratio",
                                                                      "peak_to_mean_speed_ratio", "bell_rmse"))
                  + " | " + " | ".join(median(key) for key in ("time_to_peak_ratio", "time_to_peak_accel_ratio",
                                                               "peak_to_mean_speed_ratio")) + " |")


if __name__ == "__main__":
    main()
