"""One joint-limit rule (core.task.within_joint_limits) for penalties, starts and targets.

The paper penalises a joint that leaves 0 <= theta_i <= pi; the closed range is
inside, and NaN (out of reach) is not.
"""
import math

import numpy as np
import pytest

from handreach.config import Config
from handreach.core import task

CFG = Config()
HP, P = CFG.task_params(), CFG.arm_params()


@pytest.mark.parametrize("th1, th2, inside", [
    (0.0, 0.0, True), (math.pi, math.pi, True), (1.0, 2.0, True),
    (-1e-12, 1.0, False), (1.0, math.pi + 1e-12, False), (math.nextafter(math.pi, 4.0), 1.0, False),
    (math.nan, 1.0, False), (1.0, math.nan, False),
])
def test_the_closed_range_is_inside(th1, th2, inside):
    assert task.within_joint_limits(th1, th2) is inside


@pytest.mark.parametrize("th1, th2, penalised", [
    (math.pi, 1.0, False), (0.0, 1.0, False), (1.0, 0.0, False),
    (math.nextafter(0.0, -1.0), 1.0, True), (1.0, 3.2, True),
])
def test_the_penalty_follows_the_same_rule(th1, th2, penalised):
    state = np.array([th1, th2, 0.0, 0.0])
    outcome = task.trial_outcome(state, 10.0, 10.0, HP, P)      # target far away: no reward possible
    assert (outcome == task.PENALTY) is penalised


@pytest.mark.parametrize("x, y, reachable", [
    (0.15, 0.15, True),
    (0.3, -0.3, False),      # in reach, but theta1 = -0.085 < 0
    (-0.5, 0.1, False),      # in reach, but theta1 = 3.74 > pi
    (0.6, 0.3, False),       # 0.78 m from the shoulder, beyond the 0.6 m reach (NaN angles)
])
def test_starts_obey_the_same_rule(x, y, reachable):
    assert task.reachable_start(x, y, P) is reachable


def test_step_count_rounds_and_is_at_least_one():
    assert task.step_count(4.0, 0.02) == 200 and task.step_count(4.0, 0.01) == 400
    assert task.step_count(0.1, 0.03) == 3 and task.step_count(0.001, 0.1) == 1
    assert CFG.max_steps == 200
