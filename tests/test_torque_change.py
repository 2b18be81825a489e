"""Minimum torque change (Uno, Kawato & Suzuki 1989): the symbolic arm equals the
core's, and the solution obeys the dynamics and boundary conditions and beats
the arm following the minimum-jerk path on its own cost."""
import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from handreach.core import arm as arm_core  # noqa: E402
from handreach.core.arm import ARM_PARAMS as P  # noqa: E402
from handreach.human import minimum_jerk, symbolic, torque_change  # noqa: E402
from handreach.human.trajectory import torque_change_cost  # noqa: E402

PAIRS = [((0.06, 0.06), (0.24, 0.24), 0.6), ((0.24, 0.06), (0.06, 0.24), 0.5), ((0.06, 0.24), (0.24, 0.06), 0.9)]


def _random_states(n, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0, np.pi, (n, 2)), rng.uniform(-2 * np.pi, 2 * np.pi, (n, 2)),
                            rng.uniform(-10, 10, (n, 2))])


def test_symbolic_dynamics_equal_the_core_at_random_states():
    x = ca.SX.sym("x", 6)
    pv = P
    fn = ca.Function("acc", [x], [ca.vertcat(*symbolic.accelerations(x[1], x[2], x[3], x[4], x[5], pv))])
    # Other arms too: the transcription must follow every parameter, friction included.
    other = arm_core.make_arm_params(1.3, 0.7, 0.35, 0.25, 0.9, 0.05, 5.0, 3.0, -0.1, 0.02)
    fn_other = ca.Function("acc", [x], [ca.vertcat(*symbolic.accelerations(x[1], x[2], x[3], x[4], x[5],
                                                                           other))])
    for th1, th2, w1, w2, t1, t2 in _random_states(300):
        for f, p in ((fn, P), (fn_other, other)):
            expected = np.array(arm_core.accelerations(th2, w1, w2, t1, t2, p))
            got = np.array(f([th1, th2, w1, w2, t1, t2])).ravel()
            assert np.max(np.abs(got - expected)) <= 1e-12 * max(1.0, np.max(np.abs(expected)))


def test_symbolic_kinematics_equal_the_core_at_random_states():
    x = ca.SX.sym("x", 4)
    pv = P
    fn = ca.Function("kin", [x], [ca.vertcat(*symbolic.hand_position(x[0], x[1], pv),
                                             *symbolic.hand_velocity(x[0], x[1], x[2], x[3], pv))])
    for th1, th2, w1, w2, _, _ in _random_states(300, seed=4):
        expected = np.r_[arm_core.hand_position(th1, th2, P), arm_core.hand_velocity(th1, th2, w1, w2, P)]
        assert np.max(np.abs(np.array(fn([th1, th2, w1, w2])).ravel() - expected)) <= 1e-12


@pytest.mark.parametrize("start,end,duration", PAIRS)
def test_solution_obeys_dynamics_and_boundary_conditions(start, end, duration):
    traj = torque_change.solve(start, end, duration, P, intervals=30)
    assert traj.ok, traj.status
    info = traj.info
    assert info["return_status"] == "Solve_Succeeded"
    # traj is the core's own re-simulation under the solution's torques (step <= 1e-4 s):
    # its nodes agree with the solver's (the solver's dynamics are the core's) ...
    assert info["resim_dt"] <= 1e-4
    assert info["node_error"] < 1e-6
    # ... it starts at rest at the start and ends at rest at the end, torque zero at both ends.
    th_start = arm_core.joint_angles(*start, P)
    assert traj.states[0] == pytest.approx([*th_start, 0.0, 0.0], abs=1e-12)
    assert np.hypot(*(traj.hand[-1] - np.array(end))) < 1e-5          # m
    assert np.max(np.abs(traj.states[-1, 2:])) < 1e-4                   # rad/s
    assert traj.t[-1] == pytest.approx(duration, rel=1e-12)
    assert np.max(np.abs(traj.torques[[0, -1]])) < 1e-8                 # N m
    # The reported cost is the integral of the squared torque rate of these torques.
    assert torque_change_cost(traj.t, traj.torques) == pytest.approx(info["cost"], rel=1e-3)


@pytest.mark.parametrize("start,end,duration", PAIRS)
def test_cost_is_no_larger_than_the_arm_following_minimum_jerk(start, end, duration):
    mtc = torque_change.solve(start, end, duration, P, intervals=30)
    mj = minimum_jerk.minimum_jerk_reach(start, end, duration, P, samples=4001)
    assert mtc.ok and mj.ok
    assert mtc.info["cost"] <= mj.info["torque_change_cost"]
    # The minimum-jerk path itself has the same end points and duration.
    assert mj.hand[-1] == pytest.approx(mtc.hand[-1], abs=1e-5)


def test_free_end_torques_give_a_lower_cost_and_tend_to_zero_end_rates():
    """With tau free at the ends, optimality makes dtau/dt vanish there (Uno et al.'s
    boundary condition); piecewise-constant rates approach it as the grid refines."""
    start, end, duration = PAIRS[0]
    zero = torque_change.solve(start, end, duration, P, intervals=40)
    assert zero.ok
    ratios = []
    for n in (40, 80):
        free = torque_change.solve(start, end, duration, P, intervals=n, boundary_torque="free")
        assert free.ok
        assert free.info["cost"] <= zero.info["cost"]       # fewer constraints, lower minimum
        rate = np.gradient(free.torques, free.t, axis=0)
        ratios.append(np.max(np.abs(rate[[0, -1]])) / np.max(np.abs(rate)))
    assert ratios[0] < 0.1 and ratios[1] < 0.6 * ratios[0]


def test_failures_are_reported_per_pair_not_raised():
    out_of_reach = torque_change.solve((0.9, 0.9), (0.1, 0.1), 0.5, P, intervals=20)
    assert not out_of_reach.ok and out_of_reach.status.startswith("infeasible")
    assert out_of_reach.t.size == 0
    stopped = torque_change.solve((0.06, 0.06), (0.24, 0.24), 0.5, P, intervals=20, max_iter=1)
    assert stopped.status.startswith("no convergence")
    assert "Maximum_Iterations_Exceeded" in stopped.status and stopped.t.size == 0
