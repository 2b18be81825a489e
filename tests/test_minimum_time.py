"""Minimum time: the fastest reach of the same arm under its torque and velocity limits."""
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from handreach.config import Config  # noqa: E402
from handreach.core import arm as arm_core  # noqa: E402
from handreach.core import task as task_core  # noqa: E402
from handreach.human import minimum_time  # noqa: E402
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
