"""handreach evaluate RUN [--pairs CSV] [--n N] [--dt 0.01] [--json OUT.json] [--quiet]"""
from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("evaluate", help="reach without exploration and measure the movements",
                       description="Evaluate the learned policy of RUN without exploration. Without --pairs, "
                                   "N pairs are drawn from the full start range with the config's evaluation seed.")
    p.add_argument("run_dir", metavar="RUN", help="run folder written by 'handreach train'")
    p.add_argument("--pairs", metavar="CSV", help="pairs file with columns hand_x,hand_y,target_x,target_y")
    p.add_argument("--n", type=int, metavar="N", help="random pairs (default: evaluation.n of the config)")
    p.add_argument("--dt", type=float, metavar="DT", help="integration step in s (default: task.eval_dt, 0.01)")
    p.add_argument("--json", metavar="OUT.json", help="summary JSON path (default: RUN/evaluation.json); "
                                                      "the per-reach CSV goes beside it as OUT.reaches.csv "
                                                      "(default: RUN/evaluation.reaches.csv). Neither may "
                                                      "replace a file that evaluate did not write")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr (the compile notice and the "
                                                        "count of reaches)")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..reachers import evaluate_run
    summary, _, json_path, csv_path = evaluate_run(args.run_dir, args.pairs, args.n, args.dt, args.json,
                                                    progress=not args.quiet)
    print(format_summary(summary))
    print(human_like_line(summary))
    print(f"-> {json_path} (summary), {csv_path} (one row per reach)")
    return 0


def format_summary(s: dict) -> str:
    def num(v, fmt):
        return "n/a" if v is None else format(v, fmt)
    def pct(v):
        return None if v is None else 100 * v

    def median(name):
        return s[name]["median"]
    plr = s["path_length_ratio"]
    return (f"{s['n']} reaches at dt {s['dt']} s: success {100 * s['success_rate']:.1f}%, "
            f"penalty {100 * s['penalty_rate']:.1f}%, timeout {100 * s['timeout_rate']:.1f}%\n"
            f"mean time {num(s['mean_time_s'], '.3f')} s, path-length ratio mean {num(plr['mean'], '.3f')} "
            f"median {num(plr['median'], '.3f')} p90 {num(plr['p90'], '.3f')}, "
            f"single speed peak {num(s['single_peak_fraction'] and 100 * s['single_peak_fraction'], '.1f')}%, "
            f"mean peak speed {num(s['peak_speed_mean'], '.3f')} m/s\n"
            f"straight {num(pct(s['straight_fraction']), '.1f')}%, "
            f"bell-shaped {num(pct(s['bell_shaped_fraction']), '.1f')}%; medians: "
            f"time to peak speed {num(median('time_to_peak_ratio'), '.2f')} T, "
            f"peak/mean speed {num(median('peak_to_mean_speed_ratio'), '.2f')}, "
            f"SPARC {num(median('sparc'), '.2f')}, LDLJ {num(median('ldlj'), '.2f')}, "
            f"endpoint error {num(median('endpoint_error_m'), '.3f')} m")


def human_like_line(s: dict) -> str:
    """The share of successful reaches that pass the human-like rule of docs/metrics.md (the movement
    rule, summary key ``human_like_fraction``), in words: the one wording of ``evaluate``,
    ``baseline`` and ``reproduce``."""
    fraction = s.get("human_like_fraction")
    rule = "human-like (the movement rule: straight, bell-shaped from onset to offset)"
    if fraction is None:
        return f"{rule} n/a (no successful reach)"
    return f"{rule} {100 * fraction:.1f}% of successful reaches"
