"""The minimum-torque-change reach (Uno, Kawato & Suzuki 1989) measured by both human-like rules.

For the 12 Fig. 3 pairs and each duration, the reach of ``handreach.human.torque_change``
(zero torque at both ends, no limits) is re-simulated by the core, sampled at the evaluation
step (0.01 s, linear interpolation of the fine re-simulation) and measured with
``metrics.movement_metrics``: which pairs pass ``human_like`` (the movement rule) and
``human_like_t0`` (the earlier t = 0 rule), and which criteria the others fail.

    python experiments/torque_change_rule.py [--durations 0.4,0.5]
"""
from __future__ import annotations

import argparse

import numpy as np

from handreach.analysis import metrics
from handreach.config import Config
from handreach.human import torque_change
from handreach.model.pairs import fig3_pairs


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--durations", default="0.4,0.5")
    args = parser.parse_args()
    config = Config()
    p, dt = config.arm_params(), config.task.eval_dt
    print("| duration | start -> end | human-like | t0 rule | time to peak speed | time to peak accel | peak/mean "
          "| bell rmse | path ratio | movement rule fails |")
    print("|---" * 10 + "|")
    for duration in (float(d) for d in args.durations.split(",")):
        passed = [0, 0, 0]
        for hx, hy, tx, ty in fig3_pairs():
            traj = torque_change.solve((hx, hy), (tx, ty), duration, p)
            if not traj.ok:
                print(f"| {duration:.1f} s | ({hx}, {hy}) -> ({tx}, {ty}) | {traj.status} |")
                continue
            t = np.arange(int(round(duration / dt)) + 1) * dt
            hand = np.column_stack([np.interp(t, traj.t, traj.hand[:, i]) for i in range(2)])
            m = metrics.movement_metrics(t, hand, np.interp(t, traj.t, traj.speed), target=(tx, ty))
            fails = [name for name, ok in metrics.human_like_criteria(m).items() if not ok]
            passed = [passed[0] + 1, passed[1] + m["human_like"], passed[2] + m["human_like_t0"]]
            print(f"| {duration:.1f} s | ({hx}, {hy}) -> ({tx}, {ty}) | {'yes' if m['human_like'] else 'no'} | "
                  f"{'yes' if m['human_like_t0'] else 'no'} | {m['movement_time_to_peak_ratio']:.3f} | "
                  f"{m['movement_time_to_peak_accel_ratio']:.3f} | {m['movement_peak_to_mean_speed_ratio']:.3f} | "
                  f"{m['movement_bell_rmse']:.3f} | {m['path_length_ratio']:.3f} | {', '.join(fails) or '-'} |")
        print(f"| {duration:.1f} s | all {passed[0]} solved | {passed[1]} | {passed[2]} | | | | | | |")


if __name__ == "__main__":
    main()
