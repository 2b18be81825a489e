"""The 5 x 5 visual sensor (handreach.model.sensor.visual) on cases computed by hand.

Cells are 0.06 m squares covering 0 <= x, y <= 0.3; cell [ix, iy] spans
x in [0.06 ix, 0.06 (ix + 1)], y in [0.06 iy, 0.06 (iy + 1)]. Hand and target
are 0.06 m squares centred on their points; a cell's output is the sum of the
areas they cover over the cell's area, clipped at 1.
"""
import numpy as np
import pytest

from handreach.model import sensor

FAR = (0.27, 0.27)   # a target parked in the top-right cell, away from the hand


def expected(cells):
    out = np.zeros((5, 5))
    for (ix, iy), value in cells.items():
        out[ix, iy] = value
    return out


def test_shape_and_bottom_left_indexing():
    v = sensor.visual((0.03, 0.09), FAR)      # hand centred in column 0, row 1
    assert v.shape == (5, 5)
    np.testing.assert_allclose(v, expected({(0, 1): 1.0, (4, 4): 1.0}), atol=1e-12)


def test_hand_at_cell_centres():
    for ix in range(5):
        for iy in range(4):
            v = sensor.visual((0.03 + 0.06 * ix, 0.03 + 0.06 * iy), (0.27, 0.27))
            cells = {(ix, iy): 1.0, (4, 4): 1.0}
            np.testing.assert_allclose(v, expected(cells), atol=1e-12)


def test_hand_and_target_on_the_same_spot_clip_at_one():
    v = sensor.visual((0.15, 0.15), (0.15, 0.15))
    np.testing.assert_allclose(v, expected({(2, 2): 1.0}), atol=1e-12)


def test_hand_and_target_overlapping_in_part():
    # Hand x in [0.03, 0.09] (half of columns 0 and 1), y in [0.06, 0.12] (row 1);
    # target fills cell [1, 1]: 0.5 + 1 clips to 1 there.
    v = sensor.visual((0.06, 0.09), (0.09, 0.09))
    np.testing.assert_allclose(v, expected({(0, 1): 0.5, (1, 1): 1.0}), atol=1e-12)
    # Below 1 the areas add. Hand on the corner (0.12, 0.12): a quarter of cells
    # [1, 1], [1, 2], [2, 1], [2, 2]. Target x in [0.09, 0.15] (0.03 of columns 1
    # and 2), y in [0.13, 0.19] (0.05 of row 2, 0.01 of row 3).
    v = sensor.visual((0.12, 0.12), (0.12, 0.16))
    big, small = 0.03 * 0.05 / 0.0036, 0.03 * 0.01 / 0.0036
    want = {(1, 1): 0.25, (2, 1): 0.25, (1, 2): 0.25 + big, (2, 2): 0.25 + big,
            (1, 3): small, (2, 3): small}
    np.testing.assert_allclose(v, expected(want), atol=1e-12)


def test_hand_on_a_cell_corner_covers_four_quarters():
    v = sensor.visual((0.06, 0.06), FAR)
    np.testing.assert_allclose(v, expected({(0, 0): 0.25, (0, 1): 0.25, (1, 0): 0.25, (1, 1): 0.25,
                                            (4, 4): 1.0}), atol=1e-12)


def test_hand_off_centre():
    # x in [0.015, 0.075]: 0.045 of column 0, 0.015 of column 1; y in [0.0, 0.06]: row 0.
    v = sensor.visual((0.045, 0.03), FAR)
    np.testing.assert_allclose(v, expected({(0, 0): 0.75, (1, 0): 0.25, (4, 4): 1.0}), atol=1e-12)


def test_hand_partly_out_of_view():
    # x in [-0.05, 0.01]: 0.01 of column 0; y in [0.12, 0.18]: all of row 2.
    v = sensor.visual((-0.02, 0.15), FAR)
    np.testing.assert_allclose(v, expected({(0, 2): 0.01 * 0.06 / 0.0036, (4, 4): 1.0}), atol=1e-12)
    # Over the top-right corner: x in [0.26, 0.32] -> 0.04 of column 4; y in [0.28, 0.34] -> 0.02 of row 4.
    v = sensor.visual((0.29, 0.31), (0.03, 0.03))
    np.testing.assert_allclose(v, expected({(4, 4): 0.04 * 0.02 / 0.0036, (0, 0): 1.0}), atol=1e-12)


def test_hand_out_of_view_leaves_only_the_target():
    for hand in [(-0.04, 0.15), (0.15, -0.031), (0.34, 0.2), (0.1, 0.45)]:
        v = sensor.visual(hand, (0.15, 0.15))
        np.testing.assert_allclose(v, expected({(2, 2): 1.0}), atol=1e-12)


def test_hand_and_target_cannot_be_told_apart():
    a = sensor.visual((0.07, 0.2), (0.22, 0.11))
    b = sensor.visual((0.22, 0.11), (0.07, 0.2))
    np.testing.assert_array_equal(a, b)


def test_total_area_is_conserved_when_apart_and_in_view():
    rng = np.random.default_rng(3)
    n = 0
    while n < 50:
        hand, target = rng.uniform(0.03, 0.27, 2), rng.uniform(0.03, 0.27, 2)
        if np.all(np.abs(hand - target) < 0.06):
            continue            # overlapping: clipping may lose area
        v = sensor.visual(hand, target)
        assert v.sum() == pytest.approx(2.0, abs=1e-12)
        assert v.min() >= 0.0 and v.max() <= 1.0
        n += 1


def test_one_field_size_defines_the_cells():
    from handreach.core import sensor as core
    assert core.FIELD_SIZE == 0.3 and core.CELL_SIZE == 0.06 and core.N_CELLS * core.CELL_SIZE == 0.3


@pytest.mark.parametrize("shape", [0, 1])
def test_the_sparse_encoder_lists_exactly_the_non_zero_inputs(shape):
    """core.sensor.encode_active (the learner's path) against the dense encoder:
    the same values, bit for bit, at exactly the non-zero inputs, ascending;
    including hands on cell borders and angles on field centres."""
    import math
    from handreach.core import sensor as core
    g = np.random.default_rng(3)
    cases = [((0.06, 0.12), (0.18, 0.24), (math.pi / 9 * 3, math.pi / 9 * 5, 0.0, math.pi)),
             ((-0.2, 0.5), (0.03, 0.03), (0.0, math.pi, -4.0, 4.0))]
    cases += [(tuple(g.uniform(-0.1, 0.4, 2)), tuple(g.uniform(0.03, 0.27, 2)),
               tuple(g.uniform([-0.2, -0.2, -4, -4], [3.4, 3.4, 4, 4]))) for _ in range(300)]
    for i, (hand, target, state) in enumerate(cases):
        # every other case with the clock seen (task.clock_seen), at a time in or past [0, 1]
        sp = core.SENSOR_PARAMS._replace(localization=shape, clock_input=i % 2 == 1)
        clock = float(g.uniform(-0.1, 1.1))
        n_in = core.n_inputs(sp)
        dense = np.empty(n_in)
        core.encode_inputs(np.array(state), *hand, *target, sp, dense, np.zeros(2), 0.0, clock)
        sparse = np.full(n_in, 7.0)          # stale values must not matter
        active = np.zeros(n_in, np.int64)
        n = core.encode_active(np.array(state), *hand, *target, sp, sparse, active, np.zeros(2), 0.0, clock)
        np.testing.assert_array_equal(active[:n], np.flatnonzero(dense))
        np.testing.assert_array_equal(sparse[active[:n]], dense[active[:n]])
