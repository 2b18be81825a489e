"""The one layered network (paper §2.1): inputs -> hidden -> 3 outputs.

Every hidden and output neuron is a sigmoid shifted to the range (-0.5, 0.5).
Output 0 is the critic V; outputs 1 and 2 are the motion signals m1, m2.

Weights are stored input-major so that a sparse input touches contiguous rows:
  w_in  shape (n_inputs + 1, n_hidden), last row = hidden biases
  w_out shape (n_hidden + 1, 3),        last row = output biases

The inputs are mostly zeros (at most two of ten localised fields and a few
visual cells are active), so forward and backward passes loop only over the
non-zero inputs; ``active`` holds their indices and ``n_active`` their count.
"""

import numpy as np
from .compile import compiled, compiled_inline

from . import rng as rng_core
from .libm import exp, exp_fast, exp_in_range

N_OUTPUTS = 3
VALUE, MOTION1, MOTION2 = 0, 1, 2


@compiled_inline
def sigmoid(u):
    return 1.0 / (1.0 + exp(-u)) - 0.5   # libm.exp: math.exp's value, without its errno wrapper


def init_weights(n_inputs, n_hidden, init_range, rng):
    """Input->hidden weights uniform in +-init_range; hidden->output weights zero.

    Zero output weights make the first critic and motion outputs exactly 0, so
    the agent starts unbiased.

    Run once per run, so in plain Python and numpy (nothing to compile): the draws
    of ``rng_core.uniform_range(rng, -init_range, init_range)`` row by row, the same
    doubles as the compiled loop (``low + (high - low) * u`` in float64 either way).
    """
    low, high = -float(init_range), float(init_range)
    u = rng_core.uniforms(rng, (n_inputs + 1) * n_hidden).reshape(n_inputs + 1, n_hidden)
    w_in = low + (high - low) * u
    w_out = np.zeros((n_hidden + 1, N_OUTPUTS))
    return w_in, w_out


@compiled_inline
def sigmoid_layer(u, n):
    """u[j] = sigmoid(u[j]) for j < n, the same doubles. Where every exp argument is in
    the range of glibc's fast path (nearly always), a loop with no branch and no call
    (``libm.exp_fast``, glibc's exp written out), which LLVM vectorises; else ``sigmoid``
    one by one. (The output layer's three sigmoids call ``exp``: an inline copy there
    would cost the cold compile more than it saves.)"""
    in_range = True
    for j in range(n):
        in_range &= exp_in_range(-u[j])
    if in_range:
        for j in range(n):
            u[j] = 1.0 / (1.0 + exp_fast(-u[j])) - 0.5
    else:
        for j in range(n):
            u[j] = sigmoid(u[j])


@compiled
def nonzero_inputs(x, active):
    """Write the indices of the non-zero entries of ``x``, ascending, into ``active``; returns their count."""
    n_active = 0
    for i in range(x.shape[0]):
        if x[i] != 0.0:
            active[n_active] = i
            n_active += 1
    return n_active


@compiled_inline
def forward_active(x, active, n_active, w_in, w_out, hidden, out):
    """Forward pass over the inputs listed in ``active[:n_active]`` (ascending;
    every other input is taken as zero); fills ``hidden`` and ``out``."""
    n_inputs = w_in.shape[0] - 1
    n_hidden = hidden.shape[0]
    for j in range(n_hidden):
        hidden[j] = w_in[n_inputs, j]
    # Two inputs per pass over the hidden sums: each sum still adds its inputs one at a
    # time, in order (the same bits), with half the passes' loads, stores and set-up.
    a = 0
    while a + 1 < n_active:
        i, k = active[a], active[a + 1]
        xi, xk = x[i], x[k]
        for j in range(n_hidden):
            hidden[j] = (hidden[j] + w_in[i, j] * xi) + w_in[k, j] * xk
        a += 2
    if a < n_active:
        i = active[a]
        xi = x[i]
        for j in range(n_hidden):
            hidden[j] += w_in[i, j] * xi
    sigmoid_layer(hidden, n_hidden)
    # The three output sums side by side: each still adds bias, then hidden 0, 1, ...
    # in order (the same bits), but as three independent chains the CPU overlaps them.
    u0 = w_out[n_hidden, VALUE]
    u1 = w_out[n_hidden, MOTION1]
    u2 = w_out[n_hidden, MOTION2]
    for j in range(n_hidden):
        h = hidden[j]
        u0 += w_out[j, VALUE] * h
        u1 += w_out[j, MOTION1] * h
        u2 += w_out[j, MOTION2] * h
    out[VALUE] = sigmoid(u0)
    out[MOTION1] = sigmoid(u1)
    out[MOTION2] = sigmoid(u2)


@compiled
def forward(x, w_in, w_out, active, hidden, out):
    """Forward pass of a dense input vector; fills ``active`` (non-zero input
    indices), ``hidden`` and ``out``. Returns n_active."""
    n_active = nonzero_inputs(x, active)
    forward_active(x, active, n_active, w_in, w_out, hidden, out)
    return n_active


@compiled_inline
def backprop(x, active, n_active, hidden, out, target, lr, w_in, w_out, delta_hidden):
    """One step of error back-propagation on squared error toward ``target``.

    Uses the activations of the forward pass given (``hidden``, ``out``); the
    hidden deltas are computed with the output weights before they change.
    """
    n_inputs = x.shape[0]
    n_hidden = hidden.shape[0]
    d0 = (target[0] - out[0]) * (0.5 + out[0]) * (0.5 - out[0])
    d1 = (target[1] - out[1]) * (0.5 + out[1]) * (0.5 - out[1])
    d2 = (target[2] - out[2]) * (0.5 + out[2]) * (0.5 - out[2])
    # One pass per hidden unit: its row of w_out is read for the delta before it changes.
    for j in range(n_hidden):
        back = w_out[j, 0] * d0 + w_out[j, 1] * d1 + w_out[j, 2] * d2
        delta_hidden[j] = lr * back * (0.5 + hidden[j]) * (0.5 - hidden[j])
        hj = lr * hidden[j]
        w_out[j, 0] += hj * d0
        w_out[j, 1] += hj * d1
        w_out[j, 2] += hj * d2
    w_out[n_hidden, 0] += lr * d0
    w_out[n_hidden, 1] += lr * d1
    w_out[n_hidden, 2] += lr * d2
    for a in range(n_active):
        i = active[a]
        xi = x[i]
        for j in range(n_hidden):
            w_in[i, j] += delta_hidden[j] * xi
    for j in range(n_hidden):
        w_in[n_inputs, j] += delta_hidden[j]
