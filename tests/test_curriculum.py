"""Choice of targets and starts, and the curriculum (paper §2.1, docs/readings.md).

- targets uniform in 0.03 < x, y < 0.27 (the whole target square in view);
- starts in the square of the current half-width around the target, inside the
  widest range -0.09 <= x, y <= 0.39 and the reach circle (x + 0.12)^2 + y^2 <= 0.6^2,
  with both joints within [0, pi] and the hand not already on the target;
- the half-width grows by ``radius_growth`` after a block of fresh trials whose
  success fraction reaches the threshold, never past ``radius_max``, and never shrinks;
- after a timeout the same start is retried with the target moved a fraction
  ``target_pull`` of the way toward it, kept in the target range.
"""
import math

import numpy as np
import pytest

from handreach.model import arm
from handreach.config import Config
from handreach.core import learner, task
from handreach.core import rng as rng_core
from handreach.core.learner import (CUR_SUCCESS, CUR_TRIALS, RADIUS, RETRY, START_X, START_Y,
                                    TARGET_X, TARGET_Y)

CFG = Config()
P = CFG.arm_params()
HP = CFG.task_params()
PARAMS = CFG.params()


def check_valid_start(x, y, tx, ty, radius):
    assert -0.09 <= x <= 0.39 and -0.09 <= y <= 0.39
    assert abs(x - tx) <= radius and abs(y - ty) <= radius
    assert (x + 0.12) ** 2 + y ** 2 <= 0.6 ** 2
    th1, th2 = arm.joint_angles(x, y)
    assert 0.0 <= th1 <= math.pi and 0.0 <= th2 <= math.pi
    assert not (abs(x - tx) < 0.06 and abs(y - ty) < 0.06)
    # From rest there, the trial neither ends nor starts rewarded.
    assert task.trial_outcome(np.array([th1, th2, 0.0, 0.0]), tx, ty, HP, P) == task.CONTINUE


def test_targets_are_inside_the_open_range():
    rng = rng_core.seed_state(1)
    xy = np.array([task.sample_target(rng, HP) for _ in range(5000)])
    assert (xy > 0.03).all() and (xy < 0.27).all()
    assert xy.min() < 0.035 and xy.max() > 0.265          # and spread over it


@pytest.mark.parametrize("radius", [0.07, 0.1, 0.2, 0.36])
def test_starts_are_valid_and_inside_the_current_range(radius):
    rng = rng_core.seed_state(2)
    for _ in range(400):
        tx, ty = task.sample_target(rng, HP)
        x, y, found = task.sample_start(tx, ty, radius, rng, HP, P)
        assert found
        check_valid_start(x, y, tx, ty, radius)


def test_the_widest_range_reaches_out_of_view():
    """radius_max = 0.36 covers [-0.09, 0.39]^2 from any target, so starts fall outside the sensor."""
    rng = rng_core.seed_state(3)
    xy = []
    for _ in range(3000):
        tx, ty = task.sample_target(rng, HP)
        xy.append(task.sample_start(tx, ty, CFG.curriculum.radius_max, rng, HP, P)[:2])
    xy = np.array(xy)
    assert (xy[:, 0] < 0.0).any() and (xy[:, 1] > 0.3).any() and (xy[:, 0] > 0.3).any()
    assert xy[:, 0].min() < -0.08 and xy[:, 1].max() > 0.38


def test_fresh_trial_draws_target_then_start_around_it():
    rng = rng_core.seed_state(4)
    ls = learner.initial_learner_state(100.0, 0.1)
    for _ in range(200):
        learner.choose_trial(ls, rng, PARAMS, P)
        assert 0.03 < ls[TARGET_X] < 0.27 and 0.03 < ls[TARGET_Y] < 0.27
        check_valid_start(ls[START_X], ls[START_Y], ls[TARGET_X], ls[TARGET_Y], 0.1)


def block_of(ls, hp, successes):
    for i in range(hp.curriculum.block):
        learner.finish_trial(task.REACHED if i < successes else task.PENALTY, 30, ls, hp)


def test_radius_widens_only_on_a_successful_block():
    hp = CFG.replace("curriculum", block=10, threshold=0.8, radius_growth=1.05).params()
    ls = learner.initial_learner_state(100.0, 0.1)
    block_of(ls, hp, successes=7)
    assert ls[RADIUS] == 0.1 and ls[CUR_TRIALS] == 0 and ls[CUR_SUCCESS] == 0
    block_of(ls, hp, successes=8)
    assert ls[RADIUS] == pytest.approx(0.105, rel=1e-15)
    for _ in range(9):                     # a block in progress decides nothing
        learner.finish_trial(task.REACHED, 30, ls, hp)
    assert ls[RADIUS] == pytest.approx(0.105, rel=1e-15)
    learner.finish_trial(task.REACHED, 30, ls, hp)
    assert ls[RADIUS] == pytest.approx(0.11025, rel=1e-14)
    block_of(ls, hp, successes=0)          # a failed block never shrinks the range
    assert ls[RADIUS] == pytest.approx(0.11025, rel=1e-14)


def test_radius_never_passes_its_maximum():
    hp = CFG.replace("curriculum", block=5, threshold=0.8, radius_growth=1.3, radius_max=0.36).params()
    ls = learner.initial_learner_state(100.0, 0.1)
    radii = []
    for _ in range(20):
        block_of(ls, hp, successes=5)
        radii.append(ls[RADIUS])
    assert max(radii) == 0.36 and radii[-1] == 0.36
    assert all(b >= a for a, b in zip(radii, radii[1:]))


def test_retried_trials_do_not_count_toward_a_block():
    hp = CFG.replace("curriculum", block=4, threshold=0.5).params()
    ls = learner.initial_learner_state(100.0, 0.1)
    learner.finish_trial(task.TIMEOUT, 200, ls, hp)     # fresh: counts, sets the retry
    assert ls[RETRY] == 1.0 and ls[CUR_TRIALS] == 1
    learner.finish_trial(task.REACHED, 50, ls, hp)      # the retry: not counted
    assert ls[RETRY] == 0.0 and ls[CUR_TRIALS] == 1 and ls[CUR_SUCCESS] == 0


def test_retry_pulls_the_target_toward_the_start():
    rng = rng_core.seed_state(5)
    ls = learner.initial_learner_state(100.0, 0.1)
    learner.choose_trial(ls, rng, PARAMS, P)
    start = ls[START_X], ls[START_Y]
    target = np.array([ls[TARGET_X], ls[TARGET_Y]])
    learner.finish_trial(task.TIMEOUT, HP.max_steps, ls, PARAMS)
    state_before = rng.copy()
    learner.choose_trial(ls, rng, PARAMS, P)
    assert (ls[START_X], ls[START_Y]) == start           # same start
    np.testing.assert_array_equal(rng, state_before)     # nothing drawn
    want = target + 0.25 * (np.array(start) - target)
    assert (ls[TARGET_X], ls[TARGET_Y]) == pytest.approx(tuple(want), abs=1e-15)
    # After a success the next trial is fresh again.
    learner.finish_trial(task.REACHED, 20, ls, PARAMS)
    learner.choose_trial(ls, rng, PARAMS, P)
    assert (ls[START_X], ls[START_Y]) != start


def test_repeated_retries_stay_in_the_target_range():
    """A start outside the view drags the target to the edge of its range and no further."""
    ls = learner.initial_learner_state(100.0, 0.36)
    ls[START_X], ls[START_Y] = -0.08, 0.38
    ls[TARGET_X], ls[TARGET_Y] = 0.2, 0.1
    rng = rng_core.seed_state(6)
    distance = math.hypot(0.2 + 0.08, 0.1 - 0.38)
    for _ in range(40):
        learner.finish_trial(task.TIMEOUT, HP.max_steps, ls, PARAMS)
        learner.choose_trial(ls, rng, PARAMS, P)
        tx, ty = ls[TARGET_X], ls[TARGET_Y]
        # Closed range: a pulled target may sit on the boundary (square still wholly in view).
        assert 0.03 <= tx <= 0.27 and 0.03 <= ty <= 0.27
        new_distance = math.hypot(tx - ls[START_X], ty - ls[START_Y])
        assert new_distance <= distance + 1e-15
        distance = new_distance
    assert (tx, ty) == pytest.approx((0.03, 0.27), abs=1e-12)


def test_learning_keeps_the_radius_in_bounds():
    cfg = CFG.replace("curriculum", block=10, threshold=0.3)
    hp = cfg.params()
    rng = rng_core.seed_state(7)
    from handreach.core import network
    w_in, w_out = network.init_weights(65, 20, 1.0, rng)
    ls = learner.initial_learner_state(cfg.learner.n_max_start, cfg.curriculum.radius_start)
    stats = np.zeros(learner.N_STATS)
    seen = []
    for _ in range(20):
        learner.run_trials(50, w_in, w_out, ls, rng, hp, P, stats)
        seen.append(ls[RADIUS])
        # Only whole powers of the growth factor, capped.
        k = round(math.log(ls[RADIUS] / cfg.curriculum.radius_start) / math.log(cfg.curriculum.radius_growth))
        assert ls[RADIUS] == pytest.approx(min(0.36, 0.1 * 1.05 ** k), rel=1e-12) or ls[RADIUS] == 0.36
    assert 0.1 <= min(seen) and 0.1 < max(seen) <= 0.36
    assert all(b >= a for a, b in zip(seen, seen[1:]))
