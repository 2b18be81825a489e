"""The open-loop optimum of the gradient controller's loss, per pair, beside the learner's loss.

    python experiments/loss_optimum.py [--config TOML] [--set name=value ...] [--pairs fig3|random]
        [--n N] [--seed S] [--controller DIR] [--out DIR] [--label NAME]

For each start/target pair: IPOPT's optimum of exactly ``controller.loss_terms`` (the
settings of ``--set``, else those of the ``--controller`` folder's baseline.json, else the
config's [gradient], the defaults where it has none) over an action sequence through the config's
plant (``handreach.human.loss_optimum``),
started from zero and from the learner's own actions (the ``--controller`` folder's rollout on
the pair), the better kept; the learner's loss on the same pair; the gap learner / optimum;
and whether each is human-like by the movement rule, both measured as the project measures the
gradient controller (through the environment at the evaluation step, the trial ending on the
task's touch; for the optimum, its actions replayed, 0 after the horizon). The optimum is also
measured over its whole horizon ('horizon'). With --controller and no --config, the folder's
config.toml. --out writes table.md, pairs.csv and run.json there. A loss with each reach's own
time (gradient.fitts_slope > 0, as a folder trained with Fitts timing has it in its baseline.json)
is solved with each pair's hold from its own time (``Problem.hold_start``; pairs.csv's hold_from).
A config with [noise] on (and gradient.distance = 'squared') is solved for the loss's first-order
expectation under its motor noise (Harris & Wolpert's minimum endpoint variance;
``loss_optimum.expected_loss_terms``): pairs.csv's optimum_position_variance and
optimum_hold_speed_variance are the variance parts of its position and hold_speed terms.
There, --controller is refused (its loss is a noisy closed-loop rollout's, not this expectation).

``--optima DIR`` takes the optima from an earlier --out folder instead of solving them again
(an hour of IPOPT for 100 pairs): the same plant, loss settings (``LOSS_SETTINGS``, the
Fitts law's slope and intercept among them) and pairs, or a one-line refusal naming what
differs. Each learner of the same loss (another seed) then costs seconds.
Its optima were started from zero and from that run's learner, the better kept, so they are an
upper bound of the true optimum; a gap below 1 says the new learner found a better local one.
"""
import argparse
import csv
import json
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def machine() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        name = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        name = platform.processor() or platform.machine()
    return name


def fmt(x, digits=4):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return ""
    return f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def main(argv=None) -> int:
    from handreach.errors import HandreachError
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", metavar="TOML", help="config file (default: the controller folder's, else the paper's)")
    p.add_argument("--set", "--settings", dest="assignments", action="append", default=[], nargs="+",
                   metavar="NAME=VALUE", help="a trainer setting (controller.Settings) of the loss")
    p.add_argument("--pairs", choices=("fig3", "random"), default="fig3")
    p.add_argument("--n", type=int, help="pairs (fig3: the first N of 12; random: default 100)")
    p.add_argument("--seed", type=int, help="random pairs' seed (default: evaluation.seed)")
    p.add_argument("--controller", metavar="DIR", help="a trained gradient controller's folder (the learner)")
    p.add_argument("--out", metavar="DIR", help="write table.md, pairs.csv, run.json here")
    p.add_argument("--label", default="", help="the loss's name in the table")
    p.add_argument("--tol", type=float, default=1e-8, help="IPOPT's tolerance")
    p.add_argument("--optima", metavar="DIR", help="reuse the optima of an earlier --out folder (same plant, "
                   "loss and pairs) instead of solving them")
    args = p.parse_args(argv)
    try:
        from handreach.analysis.evaluation import random_pairs, reach_row
        from handreach.config import Config
        from handreach.gradient import controller
        from handreach.human import loss_optimum as lo
        from handreach.learning.runs import load_config
        from handreach.model.pairs import fig3_pairs
        from handreach.rl.baseline_folder import load_reacher, reach_pairs
        assignments = [a for group in args.assignments for a in group]
        if args.config:
            config = Config.load(args.config)
        elif args.controller:
            config = load_config(args.controller)
        else:
            config = Config()
        policy = learner_settings = None
        if args.controller:
            policy, learner_settings = lo.load_controller(args.controller, config)
        base = learner_settings or config.gradient   # a config's own loss (controller.Settings() without one)
        settings = controller.check_settings(controller.settings_from(assignments, **{
            k: v for k, v in base.__dict__.items() if not any(a.split("=")[0].strip() == k for a in assignments)}))
        problem = lo.Problem.of(config, settings)
        if args.pairs == "fig3":
            pairs = fig3_pairs()[:args.n or 12]
        else:
            pairs = random_pairs(config, args.n or 100, config.evaluation.seed if args.seed is None else args.seed)
        t_start = time.perf_counter()
        cpu_start = time.process_time()
        rows = []
        optima = []
        reused = read_optima(args.optima, config, settings, pairs) if args.optima else None
        for i, pair in enumerate(pairs):
            learner = learner_actions = None
            if policy is not None:
                learner, learner_actions = lo.torch_loss_terms(problem, pair, policy=policy)
            if reused is not None:
                # the earlier run's columns in their order, its learner's (if any) replaced by this one's
                row = {k: v for k, v in reused[i].items()
                       if learner is not None or not (k.startswith("learner_") or k == "gap")}
                if learner is not None:
                    row.update(learner_loss=learner["loss"], gap=learner["loss"] / row["optimum_loss"],
                               **{f"learner_{k}": learner[k] for k in lo.TERMS if k in learner})
                rows.append(row)
                continue
            best = lo.solve_pair(problem, pair, learner_actions, tol=args.tol)
            optima.append(best)
            others = {start: loss for start, _, loss in best.others}
            row = dict(index=i, hand_x=pair[0], hand_y=pair[1], target_x=pair[2], target_y=pair[3],
                       distance_m=float(np.hypot(*(pair[2:] - pair[:2]))),
                       **(dict(hold_from=problem.hold_start(pair)) if problem.own_time else {}),
                       optimum_loss=best.loss, optimum_from=best.start, status=best.status,
                       iterations=best.iterations, solve_s=best.solve_s, resim_error=best.resim_error,
                       from_zero_loss=best.loss if best.start == "zero" else others.get("zero"),
                       from_learner_loss=best.loss if best.start == "learner" else others.get("learner"),
                       learner_loss=None if learner is None else learner["loss"],
                       gap=None if learner is None else learner["loss"] / best.loss,
                       **{f"optimum_{k}": v for k, v in best.terms.items()},
                       **({} if learner is None else {f"learner_{k}": learner[k] for k in best.terms}))
            rows.append(row)
            print(f"pair {i}: optimum {best.loss:.5f} ({best.start}, {best.status}, {best.iterations} it, "
                  f"{best.solve_s:.1f} s, resim {best.resim_error:.1e})"
                  + ("" if learner is None else f"; learner {learner['loss']:.5f}, gap {row['gap']:.3f}"),
                  file=sys.stderr, flush=True)
        measured = (None if reused is not None else
                    lo.measure(problem, pairs, np.stack([o.actions for o in optima], axis=1)))
        learner_rows = None
        if args.controller:
            reacher = load_reacher(args.controller)
            learner_rows = [reach_row(i, r) for i, r in enumerate(
                reach_pairs(reacher.predict, config, pairs, config.task.eval_dt))]
        for i, row in enumerate(rows):
            for kind in ("trial", "horizon") if measured is not None else ():
                m = measured[i][kind]
                row.update({f"optimum_{kind}_human_like": lo.human_like(m), f"optimum_{kind}_outcome": m["outcome"],
                            f"optimum_{kind}_T": m["time_s"], f"optimum_{kind}_Tm": m["movement_time_s"],
                            f"optimum_{kind}_peak_time": m["movement_time_to_peak_ratio"],
                            f"optimum_{kind}_accel_time": m["movement_time_to_peak_accel_ratio"],
                            f"optimum_{kind}_bell_rmse": m["movement_bell_rmse"],
                            f"optimum_{kind}_path": m["path_length_ratio"]})
            if learner_rows:
                m = learner_rows[i]
                row.update(learner_human_like=lo.human_like(m), learner_outcome=m["outcome"],
                           learner_T=m["time_s"], learner_Tm=m["movement_time_s"],
                           learner_peak_time=m["movement_time_to_peak_ratio"],
                           learner_accel_time=m["movement_time_to_peak_accel_ratio"],
                           learner_bell_rmse=m["movement_bell_rmse"], learner_path=m["path_length_ratio"])
        wall, cpu = time.perf_counter() - t_start, time.process_time() - cpu_start
    except HandreachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    command = "python experiments/loss_optimum.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    text = table(rows, args, settings, problem, command, wall, cpu)
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "table.md").write_text(text, encoding="utf-8")
        with open(out / "pairs.csv", "w", newline="", encoding="utf-8") as fh:
            keys = list(dict.fromkeys(k for r in rows for k in r))
            w = csv.DictWriter(fh, keys)
            w.writeheader()
            w.writerows(rows)
        (out / "run.json").write_text(json.dumps(dict(
            command=command, wall_s=wall, cpu_s=cpu, machine=machine(), python=platform.python_version(),
            settings=settings.__dict__, dt=problem.dt, n_steps=problem.n_steps, pairs=args.pairs, n=len(rows),
            controller=args.controller, config=args.config, plant=plant_of(config), optima=args.optima),
            indent=1, default=str), encoding="utf-8")
    return 0


# The loss settings an optimum depends on (controller.loss_terms, Problem.of); the others
# (steps, lr, policy, ...) shape only the learner.
LOSS_SETTINGS = ("horizon", "dt", "hold", "position", "hold_position", "distance", "effort", "torque_change",
                 "joint_limit", "hand_jerk", "hold_speed", "fitts_slope", "fitts_intercept")
# The config sections the plant and the trial's end depend on.
PLANT_SECTIONS = ("arm", "task", "actuator", "noise", "stopping")


def plant_of(config) -> dict:
    return {name: config.to_dict()[name] for name in PLANT_SECTIONS}


def _cell(text: str):
    if text in ("True", "False"):
        return text == "True"
    if text == "":
        return None
    try:
        return float(text) if any(c in text for c in ".eE") or text.lower() in ("nan", "inf", "-inf") else int(text)
    except ValueError:
        return text


def read_optima(folder, config, settings, pairs) -> list:
    """The rows of ``folder``/pairs.csv (the optimum's columns, and its learner's), after checking that ``folder`` solved
    the same loss through the same plant on the same pairs (HandreachError naming what differs)."""
    from handreach.errors import HandreachError
    from handreach.learning.runs import load_config
    folder = Path(folder)
    try:
        run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        with open(folder / "pairs.csv", newline="", encoding="utf-8") as fh:
            rows = [{k: _cell(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    except (OSError, ValueError) as exc:
        raise HandreachError(f"--optima {folder}: not a loss_optimum --out folder ({exc})") from None
    defaults = type(settings)()
    for name in LOSS_SETTINGS:
        theirs = run.get("settings", {}).get(name, getattr(defaults, name))
        if str(theirs) != str(getattr(settings, name)):
            raise HandreachError(f"--optima {folder}: its loss has {name} = {theirs}, this one "
                                 f"{getattr(settings, name)}; the optima must be of the same loss")
    plant = run.get("plant")
    if plant is None and run.get("controller") and (Path(run["controller"]) / "config.toml").is_file():
        plant = plant_of(load_config(run["controller"]))   # a folder from before run.json recorded its plant
    if plant is None:
        raise HandreachError(f"--optima {folder}: its run.json records no plant and its controller folder "
                             f"{run.get('controller')} is not here to read it from")
    ours = plant_of(config)
    for section in PLANT_SECTIONS:
        if plant.get(section) != ours[section]:
            diff = sorted(k for k in ours[section] if plant.get(section, {}).get(k) != ours[section][k])
            raise HandreachError(f"--optima {folder}: its plant differs in [{section}] {', '.join(diff)}")
    theirs = np.array([[r["hand_x"], r["hand_y"], r["target_x"], r["target_y"]] for r in rows], float)
    if theirs.shape != np.shape(pairs) or not np.allclose(theirs, pairs, rtol=0, atol=1e-12):
        raise HandreachError(f"--optima {folder}: its {len(rows)} pairs are not these {len(pairs)} "
                             f"(use its --pairs, --n and --seed: {run.get('pairs')}, {run.get('n')})")
    return rows


def table(rows, args, settings, problem, command, wall, cpu) -> str:
    from handreach.human import loss_optimum as lo
    has_learner = rows and rows[0].get("learner_loss") is not None
    own_time = rows and rows[0].get("hold_from") is not None
    head = ["pair", "D [m]", *(["hold from"] if own_time else []), "optimum loss", "from", "IPOPT", "resim err",
            "opt. human-like (trial)", "opt. human-like (horizon)", "opt. peak t / T_m", "opt. bell rmse"]
    if has_learner:
        head += ["learner loss", "gap", "learner human-like", "learner peak t / T_m", "learner bell rmse"]
    lines = [f"# {args.label or 'loss'}: the open-loop optimum of the gradient loss", "",
             "```", command, "```", "",
             f"Plant: {args.config or args.controller or 'the paper'}; settings: " + ", ".join(
                 f"{k} {v:g}" for k, v in settings.__dict__.items() if k in (
                     "horizon", "hold", "position", "hold_position", "effort", "torque_change", "joint_limit",
                     "hand_jerk", "hold_speed") + (("fitts_slope", "fitts_intercept") if problem.own_time else ()))
             + (" (each pair's hold from its own time T = fitts_intercept + fitts_slope log2(1 + D / W), "
                "step 'hold from')" if problem.own_time else "")
             + f"; dt {problem.dt:g} s, {problem.n_steps} steps. "
             f"Learner: {args.controller or 'none'}. Pairs: {args.pairs}, {len(rows)}. "
             f"Wall {wall:.0f} s, CPU {cpu:.0f} s, {machine()}."
             + (f" Optima: those of {args.optima} (not solved again; its run.json gives their solve time)."
                if args.optima else ""), "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["index"], fmt(r["distance_m"], 3), *([r["hold_from"]] if own_time else []),
                 fmt(r["optimum_loss"], 5), r["optimum_from"],
                 r["status"].replace("Solve_Succeeded", "ok").replace("Solved_To_Acceptable_Level", "acceptable"),
                 fmt(r["resim_error"], 2), "yes" if r["optimum_trial_human_like"] else
                 f"no ({r['optimum_trial_outcome']})" if r["optimum_trial_outcome"] != "reached" else "no",
                 "yes" if r["optimum_horizon_human_like"] else "no", fmt(r["optimum_trial_peak_time"], 3),
                 fmt(r["optimum_trial_bell_rmse"], 3)]
        if has_learner:
            cells += [fmt(r["learner_loss"], 5), fmt(r["gap"], 4),
                      "yes" if r["learner_human_like"] else
                      f"no ({r['learner_outcome']})" if r["learner_outcome"] != "reached" else "no",
                      fmt(r["learner_peak_time"], 3), fmt(r["learner_bell_rmse"], 3)]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    n = len(rows)
    opt_trial = sum(r["optimum_trial_human_like"] for r in rows)
    opt_horizon = sum(r["optimum_horizon_human_like"] for r in rows)
    lines += ["", f"Optimum human-like: {opt_trial}/{n} ({100 * opt_trial / n:.0f} %) under the trial end, "
              f"{opt_horizon}/{n} ({100 * opt_horizon / n:.0f} %) over the whole horizon; "
              f"median optimum loss {np.median([r['optimum_loss'] for r in rows]):.5f}; IPOPT converged on "
              f"{sum(r['status'] in lo.CONVERGED for r in rows)}/{n}; "
              f"largest re-simulation error {max(r['resim_error'] for r in rows):.1e}."]
    if has_learner:
        gaps = np.array([r["gap"] for r in rows])
        learner_hl = sum(r["learner_human_like"] for r in rows)
        lines += [f"Learner: median gap {np.median(gaps):.3f} (range {gaps.min():.3f}-{gaps.max():.3f}); "
                  f"human-like {learner_hl}/{n} ({100 * learner_hl / n:.0f} %); median learner loss "
                  f"{np.median([r['learner_loss'] for r in rows]):.5f}."]
        near = np.median(gaps) <= 1.1
        if near and opt_trial <= learner_hl:
            verdict = "the learner is near the optimum and the optimum is no more human-like: the objective"
        elif opt_trial > learner_hl:
            verdict = (f"the optimum is more human-like than the learner ({opt_trial} against {learner_hl} of {n}) "
                       f"and the learner is {'near' if near else 'far from'} it (median gap "
                       f"{np.median(gaps):.3f}): the learner")
        else:
            verdict = "the learner is far from the optimum, which is no more human-like: neither settles it"
        lines += [f"Reading: {verdict}."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
