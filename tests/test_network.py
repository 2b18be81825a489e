"""The 65-20-3 network (handreach.core.network): forward pass against the dense
formula, and back-propagation against central differences of the squared error.

Weights are input-major with the bias in the last row:
w_in (n_inputs + 1, n_hidden), w_out (n_hidden + 1, 3). Every neuron is the
sigmoid 1 / (1 + e^-u) - 0.5, of range (-0.5, 0.5).
"""
import math

import numpy as np
import pytest

from handreach.core import network
from handreach.core import rng as rng_core

N_IN, N_HID = 65, 20


def sig(u):
    return 1.0 / (1.0 + np.exp(-u)) - 0.5


def sparse_input(rng):
    """Like the real inputs: mostly zeros, a few cells and two fields per variable active."""
    x = np.zeros(N_IN)
    x[[3, 4, 9]] = rng.uniform(0.1, 1.0, 3)
    for start in (25, 35, 45, 55):
        k = rng.integers(0, 9)
        f = rng.uniform(0.05, 0.95)
        x[start + k], x[start + k + 1] = 1.0 - f, f
    return x


def random_net(rng):
    return rng.uniform(-1.0, 1.0, (N_IN + 1, N_HID)), rng.uniform(-1.0, 1.0, (N_HID + 1, 3))


def run_forward(x, w_in, w_out):
    active = np.zeros(N_IN, np.int64)
    hidden = np.zeros(N_HID)
    out = np.zeros(3)
    n = network.forward(x, w_in, w_out, active, hidden, out)
    return active, n, hidden, out


def error(x, target, w_in, w_out):
    out = run_forward(x, w_in, w_out)[3]
    return 0.5 * np.sum((target - out) ** 2)


def test_sigmoid_range():
    assert network.sigmoid(0.0) == 0.0
    assert network.sigmoid(40.0) == pytest.approx(0.5) and network.sigmoid(-40.0) == pytest.approx(-0.5)
    assert network.sigmoid(1.0) == pytest.approx(1 / (1 + math.exp(-1)) - 0.5, rel=1e-15)


def test_forward_is_the_dense_formula_and_lists_active_inputs():
    rng = np.random.default_rng(0)
    x = sparse_input(rng)
    w_in, w_out = random_net(rng)
    active, n, hidden, out = run_forward(x, w_in, w_out)
    np.testing.assert_array_equal(np.sort(active[:n]), np.flatnonzero(x))
    h = sig(w_in[:N_IN].T @ x + w_in[N_IN])
    np.testing.assert_allclose(hidden, h, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out, sig(w_out[:N_HID].T @ h + w_out[N_HID]), rtol=0, atol=1e-14)


def test_initial_weights():
    w_in, w_out = network.init_weights(N_IN, N_HID, 0.7, rng_core.seed_state(5))
    assert w_in.shape == (N_IN + 1, N_HID) and w_out.shape == (N_HID + 1, 3)
    assert np.abs(w_in).max() <= 0.7 and np.abs(w_in).max() > 0.6
    assert not w_out.any()
    out = run_forward(sparse_input(np.random.default_rng(1)), w_in, w_out)[3]
    np.testing.assert_array_equal(out, 0.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_backprop_is_gradient_descent(seed):
    """Delta w = -lr dE/dw, E = 1/2 |target - out|^2, for every weight the input touches."""
    rng = np.random.default_rng(seed)
    x = sparse_input(rng)
    w_in, w_out = random_net(rng)
    target = rng.uniform(-0.45, 0.45, 3)
    lr = 0.3
    active, n, hidden, out = run_forward(x, w_in, w_out)
    new_in, new_out = w_in.copy(), w_out.copy()
    network.backprop(x, active, n, hidden, out, target, lr, new_in, new_out, np.zeros(N_HID))

    h = 1e-6

    def grad(w, i, j):
        up, down = w.copy(), w.copy()
        up[i, j] += h
        down[i, j] -= h
        if w is w_in:
            return (error(x, target, up, w_out) - error(x, target, down, w_out)) / (2 * h)
        return (error(x, target, w_in, up) - error(x, target, w_in, down)) / (2 * h)

    touched = list(np.flatnonzero(x)) + [N_IN]          # active inputs and the bias row
    for i in touched:
        for j in range(N_HID):
            assert new_in[i, j] - w_in[i, j] == pytest.approx(-lr * grad(w_in, i, j), abs=1e-10)
    for i in range(N_HID + 1):
        for k in range(3):
            assert new_out[i, k] - w_out[i, k] == pytest.approx(-lr * grad(w_out, i, k), abs=1e-10)
    untouched = np.setdiff1d(np.arange(N_IN), touched)
    np.testing.assert_array_equal(new_in[untouched], w_in[untouched])
    # And the step is not trivially zero.
    assert np.abs(new_in - w_in).max() > 1e-4 and np.abs(new_out - w_out).max() > 1e-3


def test_backprop_lowers_the_error():
    rng = np.random.default_rng(2)
    x = sparse_input(rng)
    w_in, w_out = random_net(rng)
    target = np.array([0.4, -0.2, 0.1])
    before = error(x, target, w_in, w_out)
    for _ in range(50):
        active, n, hidden, out = run_forward(x, w_in, w_out)
        network.backprop(x, active, n, hidden, out, target, 0.5, w_in, w_out, np.zeros(N_HID))
    assert error(x, target, w_in, w_out) < 0.01 * before


def test_initial_weights_in_python_are_the_compiled_draws():
    """``init_weights`` runs once per run in plain Python (``rng_core.uniforms``): the same
    doubles, and the same random state after, as the compiled loop of
    ``uniform_range`` draws it replaced, for many seeds, sizes and ranges."""
    import numba

    @numba.njit
    def compiled_init(n_inputs, n_hidden, init_range, rng):
        w_in = np.empty((n_inputs + 1, n_hidden))
        for i in range(n_inputs + 1):
            for j in range(n_hidden):
                w_in[i, j] = rng_core.uniform_range(rng, -init_range, init_range)
        return w_in

    rng = np.random.default_rng(3)
    for k in range(60):
        seed, n_in, n_hid = int(rng.integers(0, 2 ** 63)), int(rng.integers(1, 120)), int(rng.integers(1, 60))
        init_range = [1.0, 0.7, 0.1, 2.5, 1][k % 5] if k < 50 else float(rng.uniform(0.0, 3.0))
        a, b = rng_core.seed_state(seed), rng_core.seed_state(seed)
        w_in, w_out = network.init_weights(n_in, n_hid, init_range, a)
        expected = compiled_init(n_in, n_hid, init_range, b)
        np.testing.assert_array_equal(w_in.view(np.uint64), expected.view(np.uint64))
        np.testing.assert_array_equal(a, b)
        assert w_in.flags.c_contiguous and w_out.shape == (n_hid + 1, 3) and not w_out.any()
