"""The one way the core is compiled.

- cached on disk (``cache=True``): a warm start loads instead of compiling;
- no fastmath: IEEE arithmetic in the order written, so one seed gives the same
  bits on every machine;
- numpy's error model: a division is a plain division (inf or NaN on a zero
  divisor) instead of a zero test and a Python exception on each of the ~60
  divisions of a learning step. Validated settings never divide by zero
  (``Config`` refuses task.reward == task.penalty, the only setting that could).
"""
from numba import njit

compiled = njit(cache=True, error_model="numpy")
