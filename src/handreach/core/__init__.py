"""The compiled core: plain numba functions on arrays and floats.

Nothing here imports plotting, the CLI or file formats. Friendly wrappers live
one level up (``handreach.arm``, ``handreach.sensor``, ...); training,
evaluation, figures and the Gymnasium environment all call these functions.
"""
