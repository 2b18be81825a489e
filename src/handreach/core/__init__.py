"""The compiled core: plain numba functions on arrays and floats.

Nothing here imports plotting, the CLI or file formats. Friendly wrappers live
one level up (``handreach.model.arm``, ``handreach.model.sensor``, ...); training,
evaluation, figures and the Gymnasium environment all call these functions.
"""
