"""Every rejection sampler is bounded: settings that leave no
valid start give a failure flag or a one-line error, never a hang.

A valid start (core.task.valid_start) is inside the start range, reachable with
both joints within [0, pi], and not touching the target
(|dx|, |dy| < touch_size). With a start radius of 0 the only candidate is the
target itself, which touches it, so no start is ever valid; a start range far
from the target square leaves an empty square to draw from.
"""
import numpy as np
import pytest

from handreach.config import ArmConfig, Config, TaskConfig
from handreach.core import learner, network, task
from handreach.core import rng as rng_core
from handreach.errors import HandreachError

CFG = Config()
HP, P = CFG.task_params(), CFG.arm_params()
PARAMS = CFG.params()


def test_radius_zero_gives_up_after_the_bounded_draws():
    rng = rng_core.seed_state(1)
    x, y, found = task.sample_start(0.15, 0.15, 0.0, rng, HP, P)
    assert not found and np.isnan(x) and np.isnan(y)


def test_a_square_outside_the_start_range_gives_up_without_drawing():
    hp = HP._replace(start_low=0.45, start_high=0.8)    # 0.15 + 0.1 < 0.45: the square misses the range
    rng = rng_core.seed_state(2)
    before = rng.copy()
    _, _, found = task.sample_start(0.15, 0.15, 0.1, rng, hp, P)
    assert not found
    np.testing.assert_array_equal(rng, before)


def test_the_bound_is_a_fixed_number_of_draws():
    """Two uniforms per try: after a failure the generator is exactly 2 * MAX_SAMPLER_TRIES draws on."""
    rng = rng_core.seed_state(3)
    task.sample_start(0.15, 0.15, 0.0, rng, HP, P)
    other = rng_core.seed_state(3)
    for _ in range(2 * task.MAX_SAMPLER_TRIES):
        rng_core.uniform(other)
    np.testing.assert_array_equal(rng, other)


def test_valid_settings_still_find_a_start():
    rng = rng_core.seed_state(4)
    for _ in range(100):
        tx, ty = task.sample_target(rng, HP)
        x, y, found = task.sample_start(tx, ty, 0.1, rng, HP, P)
        assert found and not (abs(x - tx) < 0.06 and abs(y - ty) < 0.06)


def fresh_learner():
    rng = rng_core.seed_state(5)
    w_in, w_out = network.init_weights(65, 20, 1.0, rng)
    ls = learner.initial_learner_state(100.0, 0.1)
    return w_in, w_out, ls, rng


def test_run_trials_stops_with_a_status_and_leaves_the_state_as_it_was():
    """A hand-edited checkpoint with start radius 0: status RUN_NO_START, nothing changed."""
    w_in, w_out, ls, rng = fresh_learner()
    stats = np.zeros(learner.N_STATS)
    assert learner.run_trials(5, w_in, w_out, ls, rng, PARAMS, P, stats) == learner.RUN_OK == 0
    assert ls[learner.TRIALS] == 5 and stats[learner.S_TRIALS] == 5
    ls[learner.RADIUS] = 0.0
    ls[learner.RETRY] = 0.0            # the next trial is fresh, so it needs a new start
    before = [a.copy() for a in (w_in, w_out, ls, rng, stats)]
    assert learner.run_trials(10, w_in, w_out, ls, rng, PARAMS, P, stats) == learner.RUN_NO_START == 1
    for got, want in zip((w_in, w_out, ls, rng, stats), before):
        np.testing.assert_array_equal(got, want)


def unchecked_config():
    """A Config built directly (no load-time check) with the shoulder 1 m to the right: nothing in reach."""
    return Config(arm=ArmConfig(base_x=1.0))


def test_env_reset_with_an_impossible_config_is_an_error():
    from handreach.rl.hand_reach import HandReachEnv
    env = HandReachEnv(config=unchecked_config())
    with pytest.raises(HandreachError, match="no valid start"):
        env.reset(seed=0)


def test_vector_env_reset_with_an_impossible_config_is_an_error():
    from handreach.rl.vector import HandReachVectorEnv
    env = HandReachVectorEnv(2, config=unchecked_config())
    with pytest.raises(HandreachError, match="no valid start"):
        env.reset(seed=0)


def test_random_pairs_with_an_impossible_start_range_is_an_error():
    from handreach.analysis.evaluation import random_pairs
    config = Config(task=TaskConfig(start_low=0.45, start_high=0.8))
    with pytest.raises(HandreachError, match="no valid start"):
        random_pairs(config, 3, seed=0)


def test_run_trials_refuses_a_network_of_another_sensor():
    """A 65-input network with a 10 x 10 sensor (140 inputs): status RUN_WRONG_INPUTS, nothing changed."""
    w_in, w_out, ls, rng = fresh_learner()
    stats = np.zeros(learner.N_STATS)
    before = [a.copy() for a in (w_in, w_out, ls, rng, stats)]
    params = Config().replace("sensor", cells=10).params()
    assert learner.run_trials(3, w_in, w_out, ls, rng, params, P, stats) == learner.RUN_WRONG_INPUTS == 2
    for got, want in zip((w_in, w_out, ls, rng, stats), before):
        np.testing.assert_array_equal(got, want)


def test_the_geometry_check_in_numpy_is_the_compiled_predicates():
    """``Config``'s load-time check runs ``task.worst_start_fraction`` and
    ``task.unreachable_target`` in numpy (nothing to compile at load): point for point
    the compiled ``valid_start`` / ``reachable_start``, and the same grids' results as
    compiled loops over them, on random arms, ranges and radii, with points on the
    reach circles, the base's lines and the base itself."""
    import math

    import numba

    from handreach.config import CHECK_STARTS, CHECK_TARGETS
    from handreach.core import arm

    @numba.njit
    def fraction(target_x, target_y, radius, n, hp, p):
        lo_x, hi_x = max(hp.start_low, target_x - radius), min(hp.start_high, target_x + radius)
        lo_y, hi_y = max(hp.start_low, target_y - radius), min(hp.start_high, target_y + radius)
        if not (lo_x <= hi_x and lo_y <= hi_y):
            return 0.0
        valid = 0
        for i in range(n):
            x = lo_x + (i + 0.5) / n * (hi_x - lo_x)
            for j in range(n):
                if task.valid_start(x, lo_y + (j + 0.5) / n * (hi_y - lo_y), target_x, target_y, hp, p):
                    valid += 1
        return valid / (n * n)

    @numba.njit
    def worst(radius, n_targets, n_starts, hp, p):
        best, bx, by = 2.0, math.nan, math.nan
        span = hp.target_high - hp.target_low
        for i in range(n_targets):
            tx = hp.target_low + span * i / (n_targets - 1)
            for j in range(n_targets):
                ty = hp.target_low + span * j / (n_targets - 1)
                f = fraction(tx, ty, radius, n_starts, hp, p)
                if f < best:
                    best, bx, by = f, tx, ty
        return best, bx, by

    @numba.njit
    def unreachable(n_targets, hp, p):
        span = hp.target_high - hp.target_low
        for i in range(n_targets):
            tx = hp.target_low + span * i / (n_targets - 1)
            for j in range(n_targets):
                ty = hp.target_low + span * j / (n_targets - 1)
                if not task.reachable_start(tx, ty, p):
                    return True, tx, ty
        return False, math.nan, math.nan

    @numba.njit
    def valid(xs, ys, txs, tys, hp, p, out):
        for k in range(xs.size):
            out[k] = task.valid_start(xs[k], ys[k], txs[k], tys[k], hp, p)

    def same(a, b):
        return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))

    rng = np.random.default_rng(7)
    found = 0
    for k in range(60):
        l1, l2 = (float(v) for v in rng.uniform(0.1, 0.5, 2))
        l2 = l1 if k % 5 == 0 else l2
        p = arm.make_arm_params(length1=l1, length2=l2, base_x=float(rng.choice([-0.12, 0.0, rng.uniform(-0.3, 0.3)])),
                                base_y=float(rng.choice([0.0, rng.uniform(-0.2, 0.2)])))
        low = float(rng.choice([0.0, 0.03, rng.uniform(-0.2, 0.2)]))
        start_low = float(rng.choice([low, 0.0, rng.uniform(-0.3, 0.2)]))
        hp = HP._replace(target_low=low, target_high=low + float(rng.uniform(0.01, 0.6)), start_low=start_low,
                         start_high=start_low + float(rng.uniform(0.01, 0.7)),
                         touch_size=float(rng.choice([0.06, rng.uniform(0.0, 0.2)])))
        for radius in (float(rng.uniform(0.0, 0.5)), 0.1, 1.0, hp.touch_size):
            assert same(task.worst_start_fraction(radius, CHECK_TARGETS, CHECK_STARTS, hp, p),
                        worst(radius, CHECK_TARGETS, CHECK_STARTS, hp, p)), (k, radius)
        result = task.unreachable_target(CHECK_TARGETS, hp, p)
        assert same(result, unreachable(CHECK_TARGETS, hp, p)), k
        found += result[0]
        n = 2000
        angle = rng.uniform(-np.pi, np.pi, n)
        reach = rng.choice([abs(l1 - l2), l1 + l2, rng.uniform(0.0, l1 + l2 + 0.1)], n)
        span = (hp.start_low - 0.1, hp.start_high + 0.1)
        xs = np.where(rng.random(n) < 0.5, p.base_x + reach * np.cos(angle), rng.uniform(*span, n))
        ys = np.where(rng.random(n) < 0.2, p.base_y,
                      np.where(rng.random(n) < 0.5, p.base_y + reach * np.sin(angle), rng.uniform(*span, n)))
        xs[:20] = p.base_x
        txs, tys = rng.uniform(hp.target_low, hp.target_high, n), rng.uniform(hp.target_low, hp.target_high, n)
        expected = np.zeros(n, bool)
        valid(xs, ys, txs, tys, hp, p, expected)
        np.testing.assert_array_equal(task.valid_points(xs, ys, txs, tys, hp, p), expected)
    assert 0 < found < 60, "both outcomes of the reach check were met"
