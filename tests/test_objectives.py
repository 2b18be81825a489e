"""The objectives beside minimum time: time plus effort, and the arm through the actuator's lag."""
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from handreach.config import ActuatorParams, Config  # noqa: E402
from handreach.core import task as task_core  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.human import minimum_time  # noqa: E402
from handreach.human.trajectory import (Trajectory, resample, simulate_commands,  # noqa: E402
                                        simulate_torques)

CONFIG = Config()
P, HP = CONFIG.arm_params(), CONFIG.task_params()
TAU_MAX = np.array([P.tau_max1, P.tau_max2])
START, TARGET = (0.06, 0.06), (0.24, 0.24)
N = 30   # intervals: coarse, so that each solve takes about a second


def test_without_a_lag_the_core_step_replays_the_bare_arm():
    """``simulate_commands`` without a lag is the bare-arm RK4 the solvers were checked with, bit for bit."""
    rng = np.random.default_rng(3)
    commands = np.ascontiguousarray(rng.uniform(-1, 1, (50, 2)) * TAU_MAX)
    state0 = np.array([1.2, 2.0, 0.0, 0.0])
    states, applied = simulate_commands(state0, commands, 1e-3, HP._replace(velocity_limit=math.inf),
                                        ActuatorParams(time_constant=0.0), P)
    assert np.array_equal(states, simulate_torques(state0, commands, 1e-3, P))
    assert not applied.any()


def test_a_first_order_lag_from_zero_under_a_held_command():
    """The core's lag, replayed: from 0 under a held command c, tau(t) = c (1 - exp(-t / tau_m))."""
    commands = np.tile(TAU_MAX * [0.5, -0.25], (40, 1))
    _, applied = simulate_commands(np.array([1.2, 2.0, 0.0, 0.0]), commands, 0.005,
                                   HP._replace(velocity_limit=math.inf), ActuatorParams(time_constant=0.04), P)
    t = np.arange(41) * 0.005
    np.testing.assert_allclose(applied, np.outer(1 - np.exp(-t / 0.04), TAU_MAX * [0.5, -0.25]), atol=1e-12)


@pytest.fixture(scope="module")
def by_weight():
    """The 'touch' reach of one pair for effort weights 0, 1e-4, 0.01, 0.3 and 10."""
    return {w: minimum_time.solve(START, TARGET, P, HP, end="touch", intervals=N, effort=w)
            for w in (0.0, 1e-4, 0.01, 0.3, 10.0)}


def test_zero_effort_is_minimum_time_and_a_small_weight_stays_within_its_bound(by_weight):
    t0, e0 = by_weight[0.0].info["time_s"], by_weight[0.0].info["effort"]
    assert by_weight[0.0].model == "minimum_time" and by_weight[0.0].info["cost"] == t0
    # The minimum-time reach is feasible for any weight w, and nothing is faster:
    # T(0) <= T(w) and T(w) + w E(w) <= T(0) + w E(0), so T(0) <= T(w) <= T(0) + w E(0).
    w = 1e-4
    small = by_weight[w]
    assert small.ok and small.model == "time_effort"
    assert t0 - 1e-7 <= small.info["time_s"] <= t0 + w * e0 + 1e-7


def test_a_larger_weight_gives_a_longer_reach_with_less_effort(by_weight):
    weights = sorted(by_weight)
    for w in weights:
        assert by_weight[w].ok, by_weight[w].status
        traj = by_weight[w]
        assert traj.info["cost"] == pytest.approx(traj.info["time_s"] + w * traj.info["effort"], rel=1e-12)
    # Each optimum is feasible for the other weight: J1(x1) <= J1(x2) and J2(x2) <= J2(x1);
    # adding them, (w2 - w1)(E1 - E2) >= 0, so E1 >= E2, and then T1 - T2 <= w1 (E2 - E1) <= 0.
    for w1, w2 in zip(weights, weights[1:]):
        a, b = by_weight[w1].info, by_weight[w2].info
        assert a["time_s"] + w1 * a["effort"] <= b["time_s"] + w1 * b["effort"] + 1e-7
        assert b["time_s"] + w2 * b["effort"] <= a["time_s"] + w2 * a["effort"] + 1e-7
        assert a["effort"] >= b["effort"] - 1e-6 and a["time_s"] <= b["time_s"] + 1e-7
    # And by a clear margin across the range: the slow reach takes over three times as long.
    assert by_weight[10.0].info["time_s"] > 3 * by_weight[0.0].info["time_s"]


@pytest.mark.parametrize("end", ["touch", "rest"])
def test_the_lagged_reach_re_simulated_by_the_core_ends_where_the_solver_says(end):
    traj = minimum_time.solve(START, TARGET, P, HP, end=end, intervals=N, substeps=4, time_constant=0.04)
    assert traj.ok, traj.status
    assert traj.model == ("minimum_time" if end == "touch" else "minimum_time_rest") + "_lag"
    assert traj.info["node_error"] < 1e-6            # solver nodes (arm and applied torque) == the core's steps
    assert np.all(traj.torques[0] == 0.0)             # the applied torque starts at 0, as a trial does
    assert np.all(np.abs(traj.torques) <= TAU_MAX)
    if end == "touch":
        assert task_core.trial_outcome(traj.states[-1], TARGET[0], TARGET[1], HP, P) == task_core.REACHED
    else:
        assert np.hypot(*(traj.hand[-1] - TARGET)) < 1e-4
        assert np.max(np.abs(traj.states[-1, 2:])) < 1e-3 and np.max(np.abs(traj.torques[-1])) < 1e-3


def test_minimum_time_with_torque_bounds_only_is_bang_bang():
    """Pontryagin: the Hamiltonian is linear in the torque, so without effort and without the
    speed bound each torque sits at a bound, save for the one interval where it switches."""
    free = HP._replace(velocity_limit=math.inf)
    for end in ("touch", "rest"):
        traj = minimum_time.solve(START, TARGET, P, free, end=end, intervals=N)
        assert traj.ok, traj.status
        k = (len(traj.torques) - 1) // N
        ratio = traj.torques[:-1:k] / TAU_MAX                 # one row per interval
        for j in range(2):
            inside = np.flatnonzero(np.abs(ratio[:, j]) < 1 - 1e-3)
            assert len(inside) <= 2                           # at most two switches per joint
            for i in inside:                                  # each between the two bounds it switches
                assert 0 < i < N - 1 and ratio[i - 1, j] * ratio[i + 1, j] < 0
                assert abs(ratio[i - 1, j]) > 1 - 1e-3 and abs(ratio[i + 1, j]) > 1 - 1e-3
        assert len(np.flatnonzero(np.abs(ratio) < 1 - 1e-3)) <= 4


def test_bad_weights_and_lags_are_one_line_errors():
    with pytest.raises(HandreachError, match=r"effort = -1.*>= 0"):
        minimum_time.solve(START, TARGET, P, HP, effort=-1)
    with pytest.raises(HandreachError, match=r"time_constant = nan.*>= 0"):
        minimum_time.solve(START, TARGET, P, HP, time_constant=float("nan"))
    with pytest.raises(HandreachError, match="end = 'stop'; allowed: touch, rest"):
        minimum_time.solve(START, TARGET, P, HP, end="stop")


def test_resample_keeps_both_ends_at_the_nearest_dividing_step():
    t = np.linspace(0.0, 0.236, 237)
    hand = np.column_stack([t, 2 * t])
    traj = Trajectory("x", "ok", t=t, states=np.zeros((237, 4)), hand=hand,
                      hand_velocity=np.column_stack([np.ones(237), 2 * np.ones(237)]))
    ts, hs, speed = resample(traj, 0.01)
    assert len(ts) == 25 and ts[-1] == 0.236          # 0.236 / 0.01 rounds to 24 intervals of 9.83 ms
    np.testing.assert_allclose(hs, np.column_stack([ts, 2 * ts]), atol=1e-15)
    np.testing.assert_allclose(speed, math.sqrt(5), atol=1e-15)


def test_the_objectives_table_counts_solved_pairs_and_reads_both_rules():
    """experiments/objectives.py's summary on hand-made rows: a failed solve is not measured."""
    import runpy
    from pathlib import Path
    script = runpy.run_path(str(Path(__file__).resolve().parents[1] / "experiments" / "objectives.py"),
                            run_name="not_main")
    bell = dict(n_peaks=1, movement_time_to_peak_ratio=0.5, movement_time_to_peak_accel_ratio=0.17,
                movement_peak_to_mean_speed_ratio=1.66, movement_bell_rmse=0.0, path_length_ratio=1.0,
                movement_time_s=0.4, T_s=0.45, human_like=1, human_like_t0=1)
    bang = dict(bell, movement_time_to_peak_accel_ratio=0.0, movement_peak_to_mean_speed_ratio=1.9,
                movement_bell_rmse=0.1, movement_time_s=0.2, T_s=0.2, human_like=0, human_like_t0=0)
    name = script["OBJECTIVES"][0][0]
    rows = [dict(objective=name, status="ok", **bell), dict(objective=name, status="ok", **bang),
            dict(objective=name, status="ok", **bang),
            dict(objective=name, status="no convergence (IPOPT: Maximum_Iterations_Exceeded)")]
    s = script["summarize"](rows)[0]
    assert (s["pairs"], s["solved"]) == (4, 3)
    assert s["human_like"] == s["human_like_t0"] == pytest.approx(1 / 3)
    assert s["movement_time_to_peak_accel_ratio"] == 0.0 and s["T_s"] == 0.2        # medians of the three
    assert s["pass: peak accel at 0.08-0.3"] == pytest.approx(1 / 3) and s["pass: single peak"] == 1.0
    assert all(t["solved"] == 0 for t in script["summarize"](rows)[1:])


def test_only_some_objectives_merge_into_the_table_keeping_the_other_lines():
    """experiments/objectives.py --only: the rows of the objectives not solved again stay as
    they were, character for character, and the new ones take their place in the order of
    OBJECTIVES."""
    import runpy
    from pathlib import Path
    script = runpy.run_path(str(Path(__file__).resolve().parents[1] / "experiments" / "objectives.py"),
                            run_name="not_main")
    objectives = script["OBJECTIVES"]
    first, second = objectives[0], objectives[1]
    row = dict(n_peaks=1, movement_time_to_peak_ratio=0.5, movement_time_to_peak_accel_ratio=0.17,
               movement_peak_to_mean_speed_ratio=1.66, movement_bell_rmse=0.0, path_length_ratio=1.0,
               movement_time_s=0.4, T_s=0.45, human_like=1, human_like_t0=1, status="ok")
    both = script["summarize"]([dict(row, objective=first[0]), dict(row, objective=second[0])],
                               objectives[:2])
    old = script["markdown"](both, "old header")
    # An old line with digits the new formatting would not make: kept as it is.
    old = old.replace("| " + first[1] + " | 1/1 |", "| " + first[1] + " | 7/9 |")
    header, kept = script["table_lines"](old)
    assert header == "old header" and set(kept[0]) == set(kept[1]) == {first[1], second[1]}
    again = script["summarize"]([dict(row, objective=second[0], human_like=0)], objectives[1:2])
    merged = script["markdown"](again, header + "\n\nnew note", kept)
    lines = merged.splitlines()
    assert lines[:3] == ["old header", "", "new note"]
    assert "| " + first[1] + " | 7/9 |" in merged                     # the line not solved again, unchanged
    assert "| " + second[1] + " | 1/1 | 0.0 % | 100.0 % |" in merged  # the line solved again, new
    assert merged.index(first[1]) < merged.index(second[1])
    assert sum(line.startswith("| " + second[1]) for line in lines) == 2   # once in each table
    with pytest.raises(HandreachError, match="--only 'nothing' matches no objective; names: time_touch"):
        script["select"]("nothing")
