"""handreach evaluate RUN [--pairs CSV] [--n N] [--dt 0.01] [--json OUT]"""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import HandreachError


def add_parser(sub):
    p = sub.add_parser("evaluate", help="reach without exploration and measure the movements",
                       description="Evaluate the learned policy of RUN without exploration. Without --pairs, "
                                   "N pairs are drawn from the full start range with the config's evaluation seed.")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train'")
    p.add_argument("--pairs", metavar="CSV", help="pairs file with columns hand_x,hand_y,target_x,target_y")
    p.add_argument("--n", type=int, metavar="N", help="random pairs (default: evaluation.n of the config)")
    p.add_argument("--dt", type=float, metavar="DT", help="integration step in s (default: task.eval_dt, 0.01)")
    p.add_argument("--json", metavar="OUT", help="summary JSON path (default: RUN/evaluation.json); "
                                                 "the per-reach CSV goes beside it")
    p.set_defaults(run=run)


def run(args) -> int:
    summary, json_path, csv_path = evaluate_run(args.run_dir, args.pairs, args.n, args.dt, args.json)
    print(format_summary(summary))
    print(f"-> {json_path}, {csv_path}")
    return 0


def evaluate_run(run_dir, pairs_path=None, n=None, dt=None, json_out=None):
    from ..evaluate import evaluate_policy, random_pairs, read_pairs, write_rows_csv
    from ..files import atomic_write_text
    from ..policy import Policy
    policy = Policy.load(run_dir)
    config = policy.config
    if n is not None and n < 1:
        raise HandreachError(f"--n {n}: must be at least 1")
    if dt is not None and not (0.0001 <= dt <= 0.1):
        raise HandreachError(f"--dt {dt}: allowed 0.0001..0.1 s")
    dt = config.task.eval_dt if dt is None else dt
    if pairs_path:
        pairs = read_pairs(pairs_path, config)
    else:
        pairs = random_pairs(config, n or config.evaluation.n, config.evaluation.seed)
    json_path = Path(json_out) if json_out else Path(run_dir) / "evaluation.json"
    if not json_path.parent.is_dir():
        raise HandreachError(f"--json {json_path}: folder {json_path.parent} does not exist")
    csv_path = json_path.with_suffix(".csv")
    summary, rows = evaluate_policy(policy.reach, pairs, dt)
    summary["pairs"] = str(pairs_path) if pairs_path else f"random (seed {config.evaluation.seed})"
    write_rows_csv(csv_path, rows)
    atomic_write_text(json_path, json.dumps(summary, indent=2) + "\n")
    return summary, json_path, csv_path


def format_summary(s: dict) -> str:
    def num(v, fmt):
        return "n/a" if v is None else format(v, fmt)
    plr = s["path_length_ratio"]
    return (f"{s['n']} reaches at dt {s['dt']} s: success {100 * s['success_rate']:.1f}%, "
            f"penalty {100 * s['penalty_rate']:.1f}%, timeout {100 * s['timeout_rate']:.1f}%\n"
            f"mean time {num(s['mean_time_s'], '.3f')} s, path-length ratio mean {num(plr['mean'], '.3f')} "
            f"median {num(plr['median'], '.3f')} p90 {num(plr['p90'], '.3f')}, "
            f"single speed peak {num(s['single_peak_fraction'] and 100 * s['single_peak_fraction'], '.1f')}%, "
            f"mean peak speed {num(s['peak_speed_mean'], '.3f')} m/s")
