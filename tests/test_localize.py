"""Localisation of a continuous input into receptive fields (handreach.model.sensor.localize),
and the layout of the 65 network inputs.

Default reading (docs/readings.md): n triangular fields with centres evenly spaced on
[low, high] (spacing (high - low) / (n - 1)), each falling to 0 at its
neighbours' centres; values outside the range are clipped to it.
"""
import math

import numpy as np
import pytest

from handreach.model import sensor


def one_hot(k, n=10):
    e = np.zeros(n)
    e[k] = 1.0
    return e


@pytest.mark.parametrize("k", range(10))
def test_value_at_a_centre_is_one_hot(k):
    np.testing.assert_allclose(sensor.localize(k * math.pi / 9, 0.0, math.pi), one_hot(k), atol=1e-12)


def test_between_two_centres_is_linear():
    # 30% of the way from centre 3 to centre 4.
    v = sensor.localize((3 + 0.3) * math.pi / 9, 0.0, math.pi)
    want = np.zeros(10)
    want[3], want[4] = 0.7, 0.3
    np.testing.assert_allclose(v, want, atol=1e-12)


def test_velocity_zero_sits_between_the_middle_fields():
    # Centres -pi + k 2pi/9: zero is half-way between k = 4 and k = 5.
    v = sensor.localize(0.0, -math.pi, math.pi)
    want = np.zeros(10)
    want[4] = want[5] = 0.5
    np.testing.assert_allclose(v, want, atol=1e-12)


def test_other_n_and_range():
    # n = 5 on [0, 1]: centres 0, 0.25, 0.5, 0.75, 1; 0.3 is 20% past 0.25.
    np.testing.assert_allclose(sensor.localize(0.3, 0.0, 1.0, n=5), [0.0, 0.8, 0.2, 0.0, 0.0], atol=1e-12)


def test_outside_the_range_is_clipped():
    np.testing.assert_allclose(sensor.localize(-0.7, 0.0, math.pi), one_hot(0), atol=1e-12)
    np.testing.assert_allclose(sensor.localize(5.0, 0.0, math.pi), one_hot(9), atol=1e-12)
    np.testing.assert_allclose(sensor.localize(-9.0, -math.pi, math.pi), one_hot(0), atol=1e-12)


def test_triangles_form_a_partition_of_unity():
    for value in np.linspace(-math.pi, math.pi, 101):
        v = sensor.localize(value, -math.pi, math.pi)
        assert v.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.count_nonzero(v) <= 2 and v.min() >= 0.0


def test_gaussian_shape():
    # Unit-spacing Gaussians: field j at centre k gives exp(-(j - k)^2 / 2).
    v = sensor.localize(2 * math.pi / 9, 0.0, math.pi, shape="gaussian")
    np.testing.assert_allclose(v, np.exp(-0.5 * (np.arange(10) - 2.0) ** 2), rtol=1e-12)


def test_network_input_layout():
    """[0:25] cells as ix * 5 + iy, then theta1, theta2 on [0, pi] and dtheta1, dtheta2 on [-pi, pi]."""
    from handreach.model import arm
    th1, th2 = arm.joint_angles(0.03, 0.09)        # hand centred in cell [0, 1]
    state = np.array([th1, th2, 0.0, -math.pi])
    x = sensor.network_inputs(state, (0.27, 0.27))
    assert x.shape == (65,)
    cells = np.zeros(25)
    cells[0 * 5 + 1] = cells[4 * 5 + 4] = 1.0
    np.testing.assert_allclose(x[:25], cells, atol=1e-12)
    np.testing.assert_allclose(x[25:35], sensor.localize(th1, 0.0, math.pi), atol=1e-15)
    np.testing.assert_allclose(x[35:45], sensor.localize(th2, 0.0, math.pi), atol=1e-15)
    want = np.zeros(10)
    want[4] = want[5] = 0.5
    np.testing.assert_allclose(x[45:55], want, atol=1e-12)
    np.testing.assert_allclose(x[55:65], one_hot(0), atol=1e-12)


@pytest.mark.parametrize("kwargs", [dict(n=1), dict(n=0), dict(n=2.5), dict(low=1.0, high=1.0),
                                    dict(low=2.0, high=1.0), dict(shape="box")])
def test_bad_arguments_raise_a_one_line_error(kwargs):
    from handreach.errors import HandreachError
    args = dict(value=0.5, low=0.0, high=1.0, n=10) | kwargs
    with pytest.raises(HandreachError) as info:
        sensor.localize(**args)
    assert "\n" not in str(info.value) and "allowed" in str(info.value)
