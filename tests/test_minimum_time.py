"""Minimum time: the fastest reach of the same arm under its torque and velocity limits."""
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from handreach.config import ActuatorParams, Config  # noqa: E402
from handreach.core import arm as arm_core  # noqa: E402
from handreach.core import task as task_core  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.human import minimum_time, symbolic  # noqa: E402
from handreach.model.pairs import fig3_pairs  # noqa: E402
from handreach.learning.policy import Policy  # noqa: E402

CONFIG = Config()
P, HP = CONFIG.arm_params(), CONFIG.task_params()
TAU_MAX = np.array([P.tau_max1, P.tau_max2])


@pytest.fixture(scope="module")
def solved():
    """Both terminal conditions for three pairs of Fig. 3 (coarse grid)."""
    pairs = fig3_pairs()[[0, 2, 7]]
    return [(row, minimum_time.solve(row[:2], row[2:], P, HP, end="touch", intervals=30),
             minimum_time.solve(row[:2], row[2:], P, HP, end="rest", intervals=30)) for row in pairs]


def test_torques_stay_within_the_limits_and_the_end_meets_the_task(solved):
    for row, touch, rest in solved:
        for traj in (touch, rest):
            assert traj.ok, traj.status
            assert np.all(np.abs(traj.torques) <= TAU_MAX * (1 + 1e-9))
            assert traj.info["node_error"] < 1e-6                     # solver nodes == core re-simulation
            assert np.all(traj.states[:, :2] >= 0) and np.all(traj.states[:, :2] <= math.pi)
            # the velocity limit holds at the nodes; between them the re-simulation may pass it slightly
            assert traj.info["max_joint_speed"] <= HP.velocity_limit * 1.01
        # The core's own reward test accepts the end of the 'touch' reach ...
        assert task_core.trial_outcome(touch.states[-1], row[2], row[3], HP, P) == task_core.REACHED
        # ... and the 'rest' reach ends at the target at rest.
        assert np.hypot(*(rest.hand[-1] - row[2:])) < 1e-4
        assert np.max(np.abs(rest.states[-1, 2:])) < 1e-3


def test_bounds_from_physics(solved):
    for row, touch, rest in solved:
        # Touching slowly is a relaxation of stopping at the target.
        assert touch.duration <= rest.duration
        # No joint can beat its velocity limit over the distance it must turn.
        th0 = np.array(arm_core.joint_angles(row[0], row[1], P))
        th1 = np.array(arm_core.joint_angles(row[2], row[3], P))
        assert rest.duration >= np.max(np.abs(th1 - th0)) / HP.velocity_limit
        # Time-optimal control under torque and speed bounds is bang-bang or rides a state
        # bound: at (nearly) every node a torque is at its limit or a joint at its speed limit.
        # (A torque at a limit alone holds only where the speed limit never binds; which
        # optimum ipopt reaches differs between CPUs: 47 % of the nodes on one, over 50 % on another.)
        at_limit = np.any(np.abs(rest.torques[:-1]) >= TAU_MAX * 0.99, axis=1)
        at_speed_limit = np.any(np.abs(rest.states[:-1, 2:]) >= HP.velocity_limit * 0.98, axis=1)
        assert np.mean(at_limit | at_speed_limit) > 0.9


def test_minimum_time_is_no_longer_than_the_learned_reach(trained_run):
    policy = Policy.load(trained_run)
    compared = 0
    for row in fig3_pairs()[:6]:
        reach = policy.reach(row[:2], row[2:])
        if not reach.reached:
            continue
        traj = minimum_time.solve(row[:2], row[2:], P, HP, end="touch", intervals=30)
        assert traj.ok, traj.status
        assert traj.duration <= reach.duration
        compared += 1
    assert compared >= 3


def test_failures_are_reported_per_pair_not_raised():
    far = minimum_time.solve((0.9, 0.9), (0.1, 0.1), P, HP, intervals=20)
    assert far.status.startswith("infeasible") and far.t.size == 0
    stopped = minimum_time.solve((0.06, 0.06), (0.24, 0.24), P, HP, intervals=20, max_iter=3)
    assert stopped.status.startswith("no convergence") and stopped.t.size == 0
    # A task whose torques cannot stop the arm in the allowed time has no solution.
    weak = arm_core.make_arm_params(tau_max1=0.01, tau_max2=0.01)
    hopeless = minimum_time.solve((0.06, 0.06), (0.24, 0.24), weak, HP, end="rest", intervals=20,
                                  max_duration=0.3)
    assert hopeless.status.startswith("infeasible") and hopeless.t.size == 0


def _arm(ca):
    def f(xx, uu):
        a1, a2 = symbolic.accelerations(xx[1], xx[2], xx[3], uu[0], uu[1], P)
        return ca.vertcat(xx[2], xx[3], a1, a2)
    return f


def _assert_interval_is_the_core_step(ca, step, ap, n_applied, rng, substeps, draws):
    """The symbolic interval ``step`` equals ``substeps`` steps of the core's ``actuate``
    (without its clip) under the actuator ``ap``, to 1e-12, on random states and commands."""
    unclipped = HP._replace(velocity_limit=math.inf)
    for _ in range(draws):
        state = np.r_[rng.uniform(0.3, 2.8, 2), rng.uniform(-3, 3, 2)]
        applied = rng.uniform(-1, 1, n_applied) * np.resize(TAU_MAX, n_applied)
        command = rng.uniform(-1, 1, 2) * TAU_MAX
        interval = rng.uniform(1e-3, 2e-2)
        got = np.array(step(np.r_[state, applied], command, interval)).ravel()
        core_state, core_applied = state.copy(), np.r_[applied, np.zeros(task_core.N_APPLIED - n_applied)]
        for _ in range(substeps):
            task_core.actuate(core_state, command[0], command[1], interval / substeps, unclipped, ap, P,
                              core_applied, np.empty(4))
        np.testing.assert_allclose(got, np.r_[core_state, core_applied[:n_applied]], rtol=0, atol=1e-12)


def test_the_lagged_interval_is_the_core_actuator_step():
    """The solver's plant through the first-order lag is the core's ``actuate``, step for step."""
    ca = symbolic.casadi()
    x, u, h = ca.SX.sym("x", 6), ca.SX.sym("u", 2), ca.SX.sym("h")
    f, rng = _arm(ca), np.random.default_rng(7)
    for substeps in (1, 3):
        for time_constant in (0.02, 0.04):
            step = ca.Function("step", [x, u, h], [symbolic.lagged_interval(f, x, u, h, substeps, time_constant)])
            _assert_interval_is_the_core_step(ca, step, ActuatorParams(time_constant=time_constant), 2, rng,
                                              substeps, 20)


def test_the_cascade_interval_is_the_core_second_order_actuator_step():
    """The solver's plant through activation and force is the core's ``actuate`` (without its
    clip), step for step: distinct, equal and close constants, and no force lag (tm = 0)."""
    ca = symbolic.casadi()
    x, u, h = ca.SX.sym("x", 8), ca.SX.sym("u", 2), ca.SX.sym("h")
    f, rng = _arm(ca), np.random.default_rng(11)
    for substeps in (1, 3):
        for ta, tm in ((0.03, 0.04), (0.05, 0.02), (0.04, 0.04), (0.04, 0.04 * (1 + 1e-9)), (0.03, 0.0)):
            step = ca.Function("step", [x, u, h], [symbolic.cascade_interval(f, x, u, h, substeps, ta, tm)])
            _assert_interval_is_the_core_step(ca, step, ActuatorParams(time_constant=tm, activation_time_constant=ta),
                                              4, rng, substeps, 10)

def test_a_vanishing_stage_of_the_cascade_is_the_first_order_lag():
    """Either stage of the cascade at a vanishing time constant leaves the first-order lag of the
    other: tm -> 0 gives the lag in ta, ta -> 0 the lag in tm (the torque and the arm alike)."""
    ca = symbolic.casadi()
    x, u, h = ca.SX.sym("x", 8), ca.SX.sym("u", 2), ca.SX.sym("h")
    f = _arm(ca)
    x6 = ca.SX.sym("x6", 6)
    rng = np.random.default_rng(5)
    for ta, tm, first_order in ((0.04, 1e-12, 0.04), (0.04, 0.0, 0.04), (1e-12, 0.04, 0.04)):
        cascade = ca.Function("c", [x, u, h], [symbolic.cascade_interval(f, x, u, h, 2, ta, tm)])
        lagged = ca.Function("l", [x6, u, h], [symbolic.lagged_interval(f, x6, u, h, 2, first_order)])
        for _ in range(10):
            state = np.r_[rng.uniform(0.3, 2.8, 2), rng.uniform(-3, 3, 2)]
            torque = rng.uniform(-1, 1, 2) * TAU_MAX
            command = rng.uniform(-1, 1, 2) * TAU_MAX
            interval = rng.uniform(1e-3, 2e-2)
            # The stage that vanishes holds what drives the other: the activation is the torque
            # when the force lag vanishes, and the command already when the activation lag does.
            activation = torque if tm < ta else command
            got = np.array(cascade(np.r_[state, torque, activation], command, interval)).ravel()[:6]
            want = np.array(lagged(np.r_[state, torque], command, interval)).ravel()
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("end", ["touch", "rest"])
def test_the_reach_through_the_second_order_actuator_ends_where_the_solver_says(end):
    ta, tm = 0.03, 0.04
    row = fig3_pairs()[0]
    traj = minimum_time.solve(row[:2], row[2:], P, HP, end=end, intervals=30, substeps=4,
                              time_constant=tm, activation_time_constant=ta)
    assert traj.ok, traj.status
    assert traj.model == ("minimum_time" if end == "touch" else "minimum_time_rest") + "_lag2"
    assert traj.info["node_error"] < 1e-6          # solver nodes (arm, torque, activation) == the core's steps
    assert np.all(np.abs(traj.torques) <= TAU_MAX)
    # From rest under a held command |c| <= tau_max the torque starts with zero slope:
    # tau'' = (a' - tau') / tm <= c / (ta tm), so |tau(s)| <= tau_max s^2 / (2 ta tm).
    s = traj.t[1]
    assert np.all(traj.torques[0] == 0.0)
    assert np.all(np.abs(traj.torques[1]) <= TAU_MAX * s * s / (2 * ta * tm) * (1 + 1e-9))
    if end == "touch":
        assert task_core.trial_outcome(traj.states[-1], row[2], row[3], HP, P) == task_core.REACHED
    else:
        assert np.hypot(*(traj.hand[-1] - row[2:])) < 1e-4
        assert np.max(np.abs(traj.states[-1, 2:])) < 1e-3 and np.max(np.abs(traj.torques[-1])) < 1e-3


def test_bad_activation_time_constants_are_one_line_errors():
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(HandreachError, match=r"^activation_time_constant = .* s; allowed: a finite number >= 0"):
            minimum_time.solve((0.06, 0.06), (0.24, 0.24), P, HP, activation_time_constant=bad)
