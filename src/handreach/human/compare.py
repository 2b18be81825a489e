"""The learned reach beside the models of human reaching, pair by pair
(``handreach compare``; definitions in docs/human-models.md).

For each start/target pair the learned policy reaches greedily at the
evaluation step. If it reached, its movement time T sets the duration of the
minimum-jerk and minimum-torque-change reaches, which go from rest at the start
to rest at the end point: the learned hand's final position (``end='reach'``,
default: where the learned movement stopped, having been rewarded) or the
target centre (``end='target'``). The minimum-time reaches need no T and are
solved for every pair: to the paper's reward condition ('touch') and to rest at
the target ('rest').

Each model gets a status, 'ok' or why not; a row carries a model's numbers
only when its status is 'ok' (else the cells are empty / null).

Metrics per curve: path-length ratio and speed peaks (``handreach.analysis.metrics``),
the largest perpendicular deviation from the start-end chord, peak speed and
its time as a fraction of the duration. Against the learned curve: speed RMSE
on normalised time (both over their own duration, 101 samples), speed RMSE on
absolute time (each curve 0 after its own end), and the hand-position RMSE on
normalised time. "Time over minimum time" = learned T / minimum time.

``compare_run`` does the whole comparison of a run (``handreach compare`` is a thin
wrapper over it) and returns its data; ``table`` turns that data into the table
that compare.md and the report both show; ``load_comparison`` reads compare.json
back for the report.
"""
from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path

import numpy as np

from ..analysis import metrics
from ..errors import HandreachError
from . import END_MODES, INTERVALS_RANGE, minimum_jerk, minimum_time, torque_change
from .trajectory import failed

COMPARE_DIR = "compare"            # default output folder, inside the run folder
CSV_FILE, JSON_FILE, MD_FILE, SUMMARY_FIGURE = "compare.csv", "compare.json", "compare.md", "summary.png"
NORMALISED_SAMPLES = 101

# Column prefixes of the models, in table order.
MODELS = (("mj", minimum_jerk.MODEL), ("mtc", torque_change.MODEL),
          ("mt", minimum_time.MODEL), ("mtr", minimum_time.MODEL + "_rest"))
MODEL_LABELS = dict(mj="minimum jerk", mtc="minimum torque change",
                    mt="minimum time (reward condition)", mtr="minimum time (to rest at target)")
CURVE_METRICS = ("duration_s", "path_length_ratio", "max_deviation_m", "n_peaks", "peak_speed", "peak_time_frac")
VERSUS_METRICS = ("speed_rmse_norm", "speed_rmse_abs", "path_rmse_m")
MODEL_EXTRAS = dict(mj=("torque_change_cost", "max_torque_ratio", "max_joint_speed"),
                    mtc=("torque_change_cost", "max_torque_ratio", "max_joint_speed", "end_error_m"),
                    mt=("end_error_m", "max_joint_speed", "time_over_min"),
                    mtr=("end_error_m", "max_joint_speed", "time_over_min"))


def columns() -> list:
    """The CSV columns, in order."""
    cols = ["index", "source", "hand_x", "hand_y", "target_x", "target_y", "outcome", "end_x", "end_y",
            "distance_m", "end_speed", *CURVE_METRICS]
    for prefix, _ in MODELS:
        cols.append(f"{prefix}_status")
        cols += [f"{prefix}_{m}" for m in CURVE_METRICS + VERSUS_METRICS + MODEL_EXTRAS[prefix]]
    return cols


# ---- metrics of one curve and of two curves -----------------------------------------------

def curve_metrics(t, hand, speed, dt) -> dict:
    """The shape numbers of one reach (see module doc)."""
    speed = np.asarray(speed, float)
    return dict(duration_s=float(t[-1]), path_length_ratio=metrics.path_length_ratio(np.asarray(hand, float)),
                max_deviation_m=metrics.max_deviation(hand), n_peaks=int(metrics.speed_peaks(speed, dt).size),
                peak_speed=float(np.max(speed)), peak_time_frac=metrics.time_to_peak_ratio(t, speed))


def speed_rmse_normalised(t_a, v_a, t_b, v_b, samples=NORMALISED_SAMPLES) -> float:
    """RMSE [m/s] of two speed curves each resampled onto s = t / own duration in [0, 1]."""
    s = np.linspace(0.0, 1.0, samples)
    a = np.interp(s * t_a[-1], t_a, v_a)
    b = np.interp(s * t_b[-1], t_b, v_b)
    return float(np.sqrt(np.mean((a - b) ** 2)))


def speed_rmse_absolute(t_a, v_a, t_b, v_b, dt) -> float:
    """RMSE [m/s] on absolute time over [0, the longer duration], step ``dt``; each
    curve is 0 after its own end (the movement is over)."""
    t = np.arange(0.0, max(t_a[-1], t_b[-1]) + 0.5 * dt, dt)
    a = np.interp(t, t_a, v_a, right=0.0)
    b = np.interp(t, t_b, v_b, right=0.0)
    return float(np.sqrt(np.mean((a - b) ** 2)))


def path_rmse_normalised(t_a, x_a, t_b, x_b, samples=NORMALISED_SAMPLES) -> float:
    """RMSE [m] of the hand-position difference at equal normalised times s in [0, 1]."""
    s = np.linspace(0.0, 1.0, samples)
    a = np.column_stack([np.interp(s * t_a[-1], t_a, x_a[:, i]) for i in range(2)])
    b = np.column_stack([np.interp(s * t_b[-1], t_b, x_b[:, i]) for i in range(2)])
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


# ---- one pair -------------------------------------------------------------------------------

def solve_models(reach, p, hp, end="reach", intervals=60, mtc_limits=False, mtc_kwargs=None,
                 mt_kwargs=None) -> dict:
    """The four model trajectories for one learned ``Reach`` ({prefix: Trajectory}).
    ``mtc_limits``: the minimum-torque-change reach also obeys the task's torque,
    velocity and joint limits (Uno et al. pose it without)."""
    if end not in END_MODES:
        raise ValueError(f"end = {end!r}; allowed: {', '.join(END_MODES)}")
    start, target = reach.start, reach.target
    models = {}
    if reach.reached:
        end_point = tuple(reach.hand[-1]) if end == "reach" else target
        models["mj"] = minimum_jerk.minimum_jerk_reach(start, end_point, reach.duration, p)
        models["mtc"] = _guarded(torque_change.MODEL, torque_change.solve, start, end_point, reach.duration, p,
                                 intervals=intervals, limits=mtc_limits, velocity_limit=hp.velocity_limit,
                                 **(mtc_kwargs or {}))
    else:
        reason = f"skipped: the learned reach did not reach ({reach.outcome}), so it gives no movement time"
        models["mj"] = failed(minimum_jerk.MODEL, reason)
        models["mtc"] = failed(torque_change.MODEL, reason)
    models["mt"] = _guarded(minimum_time.MODEL, minimum_time.solve, start, target, p, hp, end="touch",
                            intervals=intervals, **(mt_kwargs or {}))
    models["mtr"] = _guarded(minimum_time.MODEL + "_rest", minimum_time.solve, start, target, p, hp, end="rest",
                             intervals=intervals, **(mt_kwargs or {}))
    return models


def _guarded(model, fn, *args, **kwargs):
    """A solver error becomes that pair's status, not a crash."""
    try:
        return fn(*args, **kwargs)
    except HandreachError:
        raise   # the user's input, not the solver: a one-line error (HandreachError is a ValueError)
    except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        return failed(model, f"error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")


def pair_row(index, source, reach, models, end="reach") -> dict:
    """The CSV/JSON row of one pair (see ``columns``); None where there is no number.
    ``distance_m`` is from the start to the models' end point (``end``, as in ``solve_models``)."""
    row = dict.fromkeys(columns())
    row.update(index=index, source=source, hand_x=reach.start[0], hand_y=reach.start[1],
               target_x=reach.target[0], target_y=reach.target[1], outcome=reach.outcome)
    learned_t, learned_speed = reach.t, reach.speed
    if reach.reached:
        end_point = reach.hand[-1] if end == "reach" else reach.target
        row.update(end_x=float(reach.hand[-1, 0]), end_y=float(reach.hand[-1, 1]),
                   distance_m=float(np.hypot(*(np.asarray(end_point) - np.asarray(reach.start)))),
                   end_speed=float(learned_speed[-1]),
                   **curve_metrics(learned_t, reach.hand, learned_speed, reach.dt))
    for prefix, _ in MODELS:
        traj = models[prefix]
        row[f"{prefix}_status"] = traj.status
        if not traj.ok:
            continue
        for key, value in curve_metrics(traj.t, traj.hand, traj.speed, traj.dt).items():
            row[f"{prefix}_{key}"] = value
        info = traj.info
        if prefix in ("mj", "mtc"):
            row[f"{prefix}_torque_change_cost"] = info.get("torque_change_cost", info.get("cost"))
            row[f"{prefix}_max_torque_ratio"] = info.get("max_torque_ratio")
        if prefix != "mj":
            row[f"{prefix}_end_error_m"] = info.get("end_error_m")
        row[f"{prefix}_max_joint_speed"] = info.get("max_joint_speed")
        if reach.reached:
            row[f"{prefix}_speed_rmse_norm"] = speed_rmse_normalised(learned_t, learned_speed, traj.t, traj.speed)
            row[f"{prefix}_speed_rmse_abs"] = speed_rmse_absolute(learned_t, learned_speed, traj.t, traj.speed,
                                                                  reach.dt)
            row[f"{prefix}_path_rmse_m"] = path_rmse_normalised(learned_t, reach.hand, traj.t, traj.hand)
            if prefix in ("mt", "mtr"):
                row[f"{prefix}_time_over_min"] = reach.duration / traj.duration
    return row


def summarize(rows: list) -> dict:
    """Counts and means over the pairs: learned curve numbers over reached pairs; each
    model's numbers over the pairs where it is 'ok'."""
    reached = [r for r in rows if r["outcome"] == "reached"]
    summary = dict(n=len(rows), reached=len(reached),
                   learned={m: _mean([r[m] for r in reached]) for m in CURVE_METRICS})
    for prefix, name in MODELS:
        ok = [r for r in rows if r[f"{prefix}_status"] == "ok"]
        keys = CURVE_METRICS + VERSUS_METRICS + MODEL_EXTRAS[prefix]
        summary[prefix] = dict(model=name, ok=len(ok),
                               failures={r["index"]: r[f"{prefix}_status"] for r in rows
                                         if r[f"{prefix}_status"] != "ok"},
                               mean={k: _mean([r[f"{prefix}_{k}"] for r in ok]) for k in keys})
    return summary


def _mean(values):
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(values)) if values else None


# ---- the table ---------------------------------------------------------------------------------

TABLE_HEADER = ("#", "start → target", "outcome", "T [s]", "PLR", "dev [mm]", "peaks", "v_peak [m/s]",
                "RMSE_v MJ", "RMSE_v MTC", "RMSE_v MT", "path RMSE MJ [mm]", "path RMSE MTC [mm]", "PLR MTC",
                "max θ̇ MTC [rad/s]", "T_min [s]", "T / T_min", "T_min rest [s]")
TABLE_NOTE = ("PLR: path-length ratio; dev: largest perpendicular deviation from the start-end chord; "
              "peaks: speed peaks (docs/metrics.md); RMSE_v: speed-curve RMSE [m/s] against each model on "
              "normalised time; path RMSE: hand-position RMSE on normalised time; MJ / MTC: minimum jerk / "
              "minimum torque change over the learned T; max θ̇ MTC: its largest joint speed (the task clips at "
              "π = 3.14 rad/s; the model has no limits unless --mtc-limits); T_min: minimum time to the reward "
              "condition; T_min rest: to rest at the target. Definitions: docs/human-models.md.")


def _cell(v, digits=3):
    if v is None:
        return "—"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.{digits}f}"


def _mm(v):
    return None if v is None else 1000.0 * v


def table(rows: list, summary: dict) -> tuple[list, list, list]:
    """The comparison as a table of strings: (header, one row per pair then the means,
    the lines naming each model without a result). ``rows`` and ``summary`` as
    ``pair_row`` / ``summarize`` make them, or as read back from compare.json."""
    body = []
    for r in rows:
        body.append([
            str(r["index"]), f"({r['hand_x']:.2f}, {r['hand_y']:.2f}) → ({r['target_x']:.2f}, {r['target_y']:.2f})",
            r["outcome"], _cell(r["duration_s"], 2), _cell(r["path_length_ratio"]),
            _cell(_mm(r["max_deviation_m"]), 1), _cell(r["n_peaks"]), _cell(r["peak_speed"]),
            _cell(r["mj_speed_rmse_norm"]), _cell(r["mtc_speed_rmse_norm"]), _cell(r["mt_speed_rmse_norm"]),
            _cell(_mm(r["mj_path_rmse_m"]), 1), _cell(_mm(r["mtc_path_rmse_m"]), 1),
            _cell(r["mtc_path_length_ratio"]), _cell(r["mtc_max_joint_speed"], 2), _cell(r["mt_duration_s"]),
            _cell(r["mt_time_over_min"], 2), _cell(r["mtr_duration_s"])])
    learned = summary["learned"]
    mean = {prefix: summary[prefix]["mean"] for prefix, _ in MODELS}
    body.append([
        "mean", "", f"{summary['reached']}/{summary['n']} reached", _cell(learned["duration_s"], 2),
        _cell(learned["path_length_ratio"]), _cell(_mm(learned["max_deviation_m"]), 1),
        _cell(learned["n_peaks"], 2), _cell(learned["peak_speed"]),
        _cell(mean["mj"]["speed_rmse_norm"]), _cell(mean["mtc"]["speed_rmse_norm"]),
        _cell(mean["mt"]["speed_rmse_norm"]), _cell(_mm(mean["mj"]["path_rmse_m"]), 1),
        _cell(_mm(mean["mtc"]["path_rmse_m"]), 1), _cell(mean["mtc"]["path_length_ratio"]),
        _cell(mean["mtc"]["max_joint_speed"], 2), _cell(mean["mt"]["duration_s"]),
        _cell(mean["mt"]["time_over_min"], 2), _cell(mean["mtr"]["duration_s"])])
    failures = [f"pair {i}, {MODEL_LABELS[prefix]}: {status}"
                for prefix, _ in MODELS for i, status in summary[prefix]["failures"].items()]
    return list(TABLE_HEADER), body, failures


def markdown(rows: list, summary: dict, header: str = "") -> str:
    """compare.md: the ``table``, its note and the models without a result."""
    head, body, failures = table(rows, summary)
    lines = [header] if header else []
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    lines += ["", TABLE_NOTE]
    if failures:
        lines += ["", "Models without a result:"] + [f"- {line}" for line in failures]
    return "\n".join(lines) + "\n"


# ---- the whole comparison of a run ------------------------------------------------------------

def compare_run(run_dir, pairs_path=None, fig3=True, out=None, end="reach", intervals=60, mtc_limits=False,
                figures=True, progress=True, policy=None):
    """Reach the pairs (the 12 of Fig. 3 and/or those of ``pairs_path``) with the run's
    policy, solve the models for each and write compare.csv, compare.json, compare.md
    (and, with ``figures``, one figure per pair and summary.png) into ``out``
    (default RUN/compare). Returns (summary, rows, output folder): the data the
    report shows."""
    from ..analysis.evaluation import read_pairs
    from ..runtime.files import atomic_write_text
    from ..model.pairs import fig3_pairs
    from ..reachers import load_any
    from .symbolic import casadi

    casadi()   # fail early, with the install hint, if the solvers cannot run
    if not INTERVALS_RANGE[0] <= intervals <= INTERVALS_RANGE[1]:
        raise HandreachError(f"--intervals {intervals}: allowed {INTERVALS_RANGE[0]}..{INTERVALS_RANGE[1]}")
    if end not in END_MODES:
        raise HandreachError(f"--end {end}: allowed {', '.join(END_MODES)}")
    policy = policy or load_any(run_dir)
    config = policy.config
    pairs, sources = [], []
    if fig3:
        pairs += list(fig3_pairs())
        sources += ["fig3"] * len(pairs)
    if pairs_path:
        extra = read_pairs(pairs_path, config)
        pairs += list(extra)
        sources += ["pairs"] * len(extra)
    if not pairs:
        raise HandreachError("--no-fig3 without --pairs: no pairs to compare")
    out = Path(out) if out else Path(run_dir) / COMPARE_DIR
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HandreachError(f"--out {out}: cannot create folder ({exc.strerror})") from None

    p, hp, dt = config.arm_params(), config.task_params(), config.task.eval_dt
    rows, reaches, all_models = [], [], []
    t0 = time.perf_counter()
    for index, ((hx, hy, tx, ty), source) in enumerate(zip(pairs, sources)):
        reach = policy.reach((hx, hy), (tx, ty), dt=dt)
        models = solve_models(reach, p, hp, end=end, intervals=intervals, mtc_limits=mtc_limits)
        rows.append(pair_row(index, source, reach, models, end=end))
        reaches.append(reach)
        all_models.append(models)
        if progress:
            print(f"pair {index}: ({hx:.3f}, {hy:.3f}) -> ({tx:.3f}, {ty:.3f}) {reach.outcome}; "
                  + ", ".join(f"{k} {m.status if m.ok else 'NOT OK'}" for k, m in models.items()), flush=True)
        if figures:
            from . import figures as figs
            figs.pair_figure(out / f"pair_{index:02d}.png", reach, models, hp.speed_limit, hp.touch_size,
                             title=f"pair {index}: ({hx:.2f}, {hy:.2f}) → ({tx:.2f}, {ty:.2f}), {reach.outcome}")
    summary = summarize(rows)
    summary.update(run=str(run_dir), dt=dt, end=end, intervals=intervals, mtc_limits=mtc_limits,
                   pairs_file=None if pairs_path is None else str(pairs_path), wall_s=time.perf_counter() - t0)
    if figures:
        from . import figures as figs
        figs.summary_figure(out / SUMMARY_FIGURE, reaches, all_models, rows, hp.touch_size)
    details = [{k: _clean(m.info) for k, m in models.items()} for models in all_models]
    summary, rows = _clean(summary), _clean(rows)
    atomic_write_text(out / CSV_FILE, _csv(rows, columns()))
    atomic_write_text(out / JSON_FILE, json.dumps(dict(summary=summary, rows=rows, solver=details), indent=2) + "\n")
    atomic_write_text(out / MD_FILE, markdown(rows, summary, describe(summary) + "\n"))
    return summary, rows, out


def describe(summary: dict) -> str:
    """One sentence on how the comparison was made (its settings, from the summary)."""
    return (f"Learned reach vs models of human reaching: run `{summary['run']}`, dt {summary['dt']} s, minimum jerk "
            f"and minimum torque change end at "
            f"{'the learned end point' if summary['end'] == 'reach' else 'the target'}"
            f"{', minimum torque change within the arm limits' if summary['mtc_limits'] else ''}, "
            f"{summary['intervals']} solver intervals.")


def load_comparison(folder) -> dict | None:
    """{"summary", "rows"} of the compare.json in ``folder``; None if there is none.
    A file that is not a comparison is a one-line error naming it."""
    path = Path(folder) / JSON_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        summary, rows = data["summary"], data["rows"]
        table(rows, summary)   # proves every field the report shows is there
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise HandreachError(f"{path}: not a readable comparison ({type(exc).__name__}: {exc}); "
                             f"run 'handreach compare' again or remove it") from None
    return dict(summary=summary, rows=rows)


def _csv(rows, cols) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(cols)
    for r in rows:
        writer.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    return buffer.getvalue()


def _clean(value):
    """JSON-ready: NaN and infinity to null, numpy scalars to Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
