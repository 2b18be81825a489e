"""handreach experiment PLAN.toml --out DIR [--engine local|ray] [--address ADDR] [--jobs N] [--reuse-runs OTHER]"""
from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("experiment", help="run a plan of settings x seeds; statistics, tables, figures, report",
                       description="Validate PLAN.toml, train and evaluate every run it names into "
                                   "DIR/runs/<condition>/seed<S> (finished runs are reused, interrupted ones "
                                   "resumed), then write DIR/runs.csv, summary.md, comparisons.md, figures and "
                                   "report.html. docs/experiments.md explains plans and clusters.")
    p.add_argument("plan", metavar="PLAN.toml", help="the plan (docs/experiments.md)")
    p.add_argument("--out", required=True, metavar="DIR", help="experiment folder (new, or the same plan's)")
    p.add_argument("--engine", default="local", choices=("local", "ray"),
                   help="local process pool (default) or Ray tasks")
    p.add_argument("--address", metavar="ADDR",
                   help="with --engine ray: a running cluster ('auto' or HOST:PORT); default: start a local Ray")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="runs at once (default 1)")
    p.add_argument("--reuse-runs", action="append", default=[], metavar="OTHER",
                   help="copy in the finished runs of the experiment folder OTHER that this plan would make "
                        "the same (the same config and seed, evaluation points, pairs and time step) instead "
                        "of training them again, e.g. a control shared by two plans; repeatable")
    p.add_argument("--dry-run", action="store_true", help="validate the plan and list its runs; run nothing")
    p.add_argument("--partial", action="store_true",
                   help="write the statistics and outputs of the runs finished so far (a plan under way, e.g. "
                        "while another process runs it); train nothing. The plan text in the outputs says PARTIAL")
    p.set_defaults(run=run)


def run(args) -> int:
    import sys

    from ..errors import HandreachError
    from ..experiment.engine import ExperimentInterrupted, check_run, echo_stderr, reusable_runs, run_plan, \
        short_summary, write_partial
    from ..experiment.plan import load_plan
    if args.jobs < 1:
        raise HandreachError(f"--jobs {args.jobs}: must be at least 1")
    plan = load_plan(args.plan)
    if args.dry_run:
        out, specs = check_run(plan, args.out, args.engine, args.jobs, args.address)   # all the run would check, no more
        reused = {folder: source for folder, source, _ in reusable_runs(plan, out, args.reuse_runs, specs[0]["pairs"])} \
            if args.reuse_runs else {}
        for r in plan.runs:
            if r.folder in reused:
                print(f"{r.folder}  reused from {reused[r.folder]}")
            elif r.config.training.learner == "paper":
                print(f"{r.folder}  trials {', '.join(f'{t:,}' for t in plan.points)}")
            else:   # its own budget, in its own unit, evaluated once at its end
                from ..rl.learner_folder import budget, budget_unit
                print(f"{r.folder}  {r.config.training.learner}: {budget(r.config):,} {budget_unit(r.config)}s")
        def count(n, word):
            return f"{n:,} {word}" + ("" if n == 1 else "s")
        print(f"{count(len(plan.runs), 'run')}; {count(len(plan.conditions), 'condition')} x "
              f"{count(len(plan.seeds), 'seed')}; control {plan.control}")
        return 0
    if args.partial:
        if args.reuse_runs:
            raise HandreachError("--reuse-runs copies runs in before a plan runs; --partial trains and copies "
                                 "nothing: give one or the other")
        write_partial(plan, args.out, echo=echo_stderr)
        return 0
    try:
        run_plan(plan, args.out, engine=args.engine, jobs=args.jobs, address=args.address,
                 echo=echo_stderr, live=sys.stderr.isatty(), reuse=args.reuse_runs)
    except ExperimentInterrupted as stop:
        echo_stderr(f"handreach experiment: {stop}")
        return stop.exit_code
    print(short_summary(plan, args.out))
    return 0
