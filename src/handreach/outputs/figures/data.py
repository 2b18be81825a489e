"""The numbers behind every figure, computed apart from the drawing (no matplotlib here).

Every reach comes from ``Policy.reach`` (the compiled greedy rollout, the same
arm, sensor, coding and network as training, dt = task.eval_dt), every network
output from ``Policy.outputs``, every kinematic and dynamic quantity from
``handreach.core.arm``. Units: m, s, rad, N m.

A policy here is anything with ``.reach(start, target)`` and ``.config`` (the
paper's ``Policy`` or a baseline); only Fig. 6 needs ``.outputs`` (the value).
The arm and task parameters always come from the run's config.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...analysis import metrics
from ...core import arm as arm_core
from ...core import sensor as sensor_core
from ...core import task as task_core
from ...errors import HandreachError
from ...analysis.evaluation import random_pairs
from ...model.arm import arm_pose, elbow_position
from ...model.pairs import FIG3_POINTS, fig3_pairs
from ...learning.runs import LEARNING_COLUMNS, LEARNING_FILE, is_baseline, read_learning

SENSOR_SIZE = sensor_core.FIELD_SIZE   # m, the visual field is [0, SENSOR_SIZE]^2
FIG5_PAIR = ((0.06, 0.06), (0.24, 0.24))                    # paper: Fig. 3 (3) 2
FIG6_TARGET = (0.24, 0.24)
# Fig. 7: starts outside the visual field, each with a target inside; the first one reached is drawn.
FIG7_CANDIDATES = (((0.33, -0.06), (0.06, 0.24)), ((-0.06, 0.33), (0.24, 0.06)),
                   ((0.36, 0.15), (0.06, 0.15)), ((0.15, 0.36), (0.15, 0.06)),
                   ((-0.06, 0.06), (0.24, 0.24)))
ANIMATION_PAIRS = (((0.06, 0.06), (0.24, 0.24)), ((0.24, 0.06), (0.06, 0.24)), ((0.33, -0.06), (0.06, 0.24)))


def _arm(policy):
    return policy.config.arm_params()


def _task(policy):
    return policy.config.task_params()


def _pair(row):
    return (float(row[0]), float(row[1])), (float(row[2]), float(row[3]))



def fig3_data(policy) -> dict:
    """The 12 reaches of Fig. 3 (``pairs.fig3_pairs`` order: by start, then target) and their metrics."""
    reaches = [policy.reach(*_pair(row)) for row in fig3_pairs()]
    hp = _task(policy)
    return dict(points=FIG3_POINTS, reaches=reaches,
                metrics=[metrics.movement_metrics(r.t, r.hand, r.speed) for r in reaches],
                speed_limit=policy.config.reward_speed_limit, touch_size=hp.touch_size)


def fig4_data(policy) -> dict:
    """Joint angles, elbow and hand of the arm with its hand at each Fig. 3 point."""
    p = _arm(policy)
    angles, elbows, hands = [], [], []
    for x, y in FIG3_POINTS:
        th1, th2 = arm_core.joint_angles(x, y, p)
        angles.append((th1, th2))
        elbows.append(elbow_position(th1, p))
        hands.append(arm_core.hand_position(th1, th2, p))
    return dict(points=FIG3_POINTS, base=(float(p.base_x), float(p.base_y)),
                angles=np.array(angles), elbows=np.array(elbows), hands=np.array(hands))


def fig5_data(policy) -> dict:
    """Torques [N m] (held over [t_k, t_k+1)) and joint velocities [rad/s] of the Fig. 5 reach,
    with the joint-speed limit [rad/s] the simulation clips them to (the run's task.velocity_limit)."""
    reach = policy.reach(*FIG5_PAIR)
    p = _arm(policy)
    return dict(reach=reach, t=reach.t, torques=reach.torques, velocities=reach.states[:, 2:4],
                tau_max=(float(p.tau_max1), float(p.tau_max2)),
                velocity_limit=float(policy.config.task.velocity_limit))


def fig6_data(policy, target=FIG6_TARGET, step=0.01, arrow_step=0.03) -> dict:
    """Value V and hand motion vector over hand locations, joint velocities 0.

    Hand locations cover the full start range on a grid of ``step`` [m] (value)
    and ``arrow_step`` [m] (vectors); a location is skipped (NaN) when it is out of
    reach or its joint angles (inverse kinematics) leave [0, pi]. The motion vector
    is the hand acceleration [m/s^2] the torque output causes at rest:
    tau = motion_to_torque(m, 0, tau_max), ddtheta = arm accelerations at zero
    velocity, a = J(theta) ddtheta (at rest the J-dot term vanishes, and J times a
    joint rate is ``hand_velocity``). ``arrow_key`` [m/s^2]: a round length for
    the arrow-scale key (``arrow_key_length``).
    """
    hp = _task(policy)
    low, high = hp.start_low, hp.start_high
    xs = np.arange(low, high + step / 2, step)
    value = np.full((xs.size, xs.size), np.nan)          # [iy, ix]
    for iy, y in enumerate(xs):
        for ix, x in enumerate(xs):
            out = location_outputs(policy, x, y, target)
            if out is not None:
                value[iy, ix] = out["value"]
    qs = np.arange(low, high + arrow_step / 2, arrow_step)
    accel = np.full((qs.size, qs.size, 2), np.nan)       # [iy, ix, (ax, ay)]
    for iy, y in enumerate(qs):
        for ix, x in enumerate(qs):
            out = location_outputs(policy, x, y, target)
            if out is not None:
                accel[iy, ix] = out["hand_acceleration"]
    return dict(x=xs, y=xs, value=value, qx=qs, qy=qs, accel=accel, target=tuple(target),
                touch_size=hp.touch_size, sensor_size=SENSOR_SIZE, arrow_key=arrow_key_length(accel))


def arrow_key_length(vectors) -> float:
    """A round length (1, 2 or 5 times a power of ten) at most the largest of ``vectors``
    (NaN rows ignored), for an arrow-scale key; 1.0 if there is none."""
    norms = np.hypot(vectors[..., 0], vectors[..., 1])
    norms = norms[np.isfinite(norms) & (norms > 0)]
    if norms.size == 0:
        return 1.0
    top = float(norms.max())
    power = 10.0 ** math.floor(math.log10(top))
    return max(m * power for m in (1.0, 2.0, 5.0) if m * power <= top)


def location_outputs(policy, x, y, target):
    """Network outputs, torques and the hand acceleration with the hand at rest at (x, y); None if invalid."""
    p = _arm(policy)
    th1, th2 = arm_core.joint_angles(float(x), float(y), p)
    if math.isnan(th1) or not (0.0 <= th1 <= math.pi and 0.0 <= th2 <= math.pi):
        return None
    v, m1, m2 = policy.outputs((th1, th2, 0.0, 0.0), target)
    tau1 = task_core.motion_to_torque(m1, 0.0, p.tau_max1)
    tau2 = task_core.motion_to_torque(m2, 0.0, p.tau_max2)
    dd1, dd2 = arm_core.accelerations(th2, 0.0, 0.0, tau1, tau2, p)
    ax, ay = arm_core.hand_velocity(th1, th2, dd1, dd2, p)
    return dict(angles=(th1, th2), value=v, motion=(m1, m2), torques=(tau1, tau2),
                joint_accelerations=(dd1, dd2), hand_acceleration=(ax, ay))


def _inside_sensor(x, y):
    return 0.0 <= x <= SENSOR_SIZE and 0.0 <= y <= SENSOR_SIZE


def fig7_data(policy, candidates=FIG7_CANDIDATES) -> dict:
    """The first candidate reach from outside the visual field that is reached (else the first valid one)."""
    hp, p = _task(policy), _arm(policy)
    tried = []
    for start, target in candidates:
        if _inside_sensor(*start) or not task_core.valid_start(start[0], start[1], target[0], target[1], hp, p):
            continue
        reach = policy.reach(start, target)
        tried.append(reach)
        if reach.reached:
            break
    if not tried:
        raise HandreachError("fig7: none of the candidate starts outside the visual field is a valid start "
                             "for this run's arm and start range")
    chosen = next((r for r in tried if r.reached), tried[0])
    return dict(reach=chosen, reached=chosen.reached, tried=len(tried),
                metrics=metrics.movement_metrics(chosen.t, chosen.hand, chosen.speed),
                speed_limit=policy.config.reward_speed_limit, touch_size=hp.touch_size, arm=arm_pose(chosen.states[0], p))



def pick_fig8(rows: list) -> dict | None:
    """Among evaluation rows that reached with at least 2 speed peaks, the least
    straight one (largest path-length ratio; ties: most peaks); None if there is none.

    The path-length ratio ranks first because a hand that hovers near the speed
    limit can chatter from step to step, which adds peaks without any detour.
    """
    candidates = [r for r in rows if r["outcome"] == "reached" and r["n_peaks"] >= 2]
    if not candidates:
        return None
    return max(candidates, key=lambda r: (r["path_length_ratio"], r["n_peaks"]))


def fig8_data(policy, n_pairs=None, seed=None, rows=None) -> dict:
    """A reach that is not straight and has several speed peaks, searched among random pairs.

    Pairs: ``evaluate.random_pairs`` with ``n_pairs`` and ``seed`` (defaults:
    evaluation.n and evaluation.seed of the run's config), reached by the policy's
    ``evaluate_rows`` (the paper learner's in compiled code: the rows of reaching them one by
    one, tests/test_evaluate.py). ``rows``, the rows of an evaluation of exactly those pairs,
    saves reaching them again.
    """
    config = policy.config
    n_pairs = config.evaluation.n if n_pairs is None else int(n_pairs)
    seed = config.evaluation.seed if seed is None else int(seed)
    if rows is None:
        pairs = random_pairs(config, n_pairs, seed)
        rows = policy.evaluate_rows(pairs)[1]
    chosen = pick_fig8(rows)
    data = dict(n_pairs=len(rows), seed=seed, found=chosen is not None, reach=None, metrics=None, row=chosen,
                speed_limit=policy.config.reward_speed_limit, touch_size=_task(policy).touch_size)
    if chosen is not None:
        reach = policy.reach((chosen["hand_x"], chosen["hand_y"]), (chosen["target_x"], chosen["target_y"]))
        data.update(reach=reach, metrics=metrics.movement_metrics(reach.t, reach.hand, reach.speed),
                    peaks=metrics.speed_peaks(reach.speed, reach.dt),
                    smooth_speed=metrics.smooth_speed(reach.speed, reach.dt))
    return data


# A baseline's learning.csv (``handreach baseline``): success without exploration against environment steps.
BASELINE_LEARNING_COLUMNS = ("env_steps", "success", "penalty", "timeout", "mean_steps")
NO_CURVE = ("no learning curve: learning.csv has no rows (a model trained outside handreach "
            "and saved by handreach.rl.own_model.save_model_folder)")


def learning_data(run_dir) -> dict:
    """Columns of RUN/learning.csv as float arrays, and "kind": "paper" (the paper
    learner's log, one value per block of trials, LEARNING_COLUMNS) or "baseline" (a
    baseline's curve, one value per evaluation, BASELINE_LEARNING_COLUMNS). A baseline's
    log may have no rows (a model trained outside handreach, ``rl.own_model``): its arrays
    are then empty and ``NO_CURVE`` says why."""
    kind, columns = ("baseline", BASELINE_LEARNING_COLUMNS) if is_baseline(run_dir) else ("paper", LEARNING_COLUMNS)
    data = read_learning(run_dir, columns)
    if not len(data[columns[0]]) and kind == "baseline":
        return dict(data, kind=kind, missing=NO_CURVE)
    if not len(data[columns[0]]):
        raise HandreachError(f"{Path(run_dir) / LEARNING_FILE}: no rows (has the run done a block of trials?)")
    return dict(data, kind=kind)


def animation_data(policy, pairs=ANIMATION_PAIRS, frames_per_reach=40, hold=5) -> dict:
    """Frames of a few reaches: arm pose, hand, target and the 5 x 5 sensor image.

    Each reach is subsampled to at most ``frames_per_reach`` frames (its first and
    last state always in) and its last frame is held ``hold`` more times. Pairs
    whose start is not valid for this run are left out.
    """
    hp, p = _task(policy), _arm(policy)
    frames = []
    reaches = []
    for start, target in pairs:
        if not task_core.valid_start(start[0], start[1], target[0], target[1], hp, p):
            continue
        reach = policy.reach(start, target)
        reaches.append(reach)
        n = len(reach.t)
        picks = np.unique(np.linspace(0, n - 1, min(n, frames_per_reach)).round().astype(int))
        picks = np.concatenate([picks, np.full(hold, n - 1)])
        for k in picks:
            hand = (float(reach.hand[k, 0]), float(reach.hand[k, 1]))
            cells = np.empty(sensor_core.N_VISUAL)
            sensor_core.visual_cells(hand[0], hand[1], target[0], target[1], cells, 0)
            frames.append(dict(reach=len(reaches) - 1, t=float(reach.t[k]), arm=arm_pose(reach.states[k], p),
                               hand=hand, target=tuple(target),
                               visual=cells.reshape(sensor_core.N_CELLS, sensor_core.N_CELLS)))
    return dict(frames=frames, reaches=reaches, touch_size=hp.touch_size, sensor_size=SENSOR_SIZE,
                object_size=sensor_core.OBJECT_SIZE, cell=sensor_core.CELL_SIZE)
