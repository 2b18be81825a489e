"""A dense layer of a float32 multilayer perceptron (a Stable-Baselines3 policy's), one row at a time.

Each output is float32(b + sum_j x_j w_j) with the sum taken in float64 in the order
j = 0, 1, ... (each product of two float32 numbers is exact in float64). Every row is
computed alone, so a row's result does not depend on the batch it is in; a BLAS matrix
product does not promise that (numpy calls one kernel for one row and another for many,
and they round differently). A tanh activation is the caller's (numpy's float32 tanh,
elementwise); ReLU is applied here.
"""
import numpy as np

from .compile import compiled


@compiled
def dense(x, w, b, relu, out):
    """out (n, m) float32 = x (n, k) float32 @ w (k, m) + b (m,), then max(., 0) if ``relu``;
    w and b float64 (the float32 weights, exactly)."""
    n, k = x.shape
    m = w.shape[1]
    acc = np.empty(m)
    for i in range(n):
        for c in range(m):
            acc[c] = b[c]
        for j in range(k):
            xj = np.float64(x[i, j])
            for c in range(m):
                acc[c] += xj * w[j, c]
        for c in range(m):
            y = np.float32(acc[c])
            out[i, c] = max(y, np.float32(0.0)) if relu else y
