"""Models of human reaching beside the learned reach (paper §4, docs/human-models.md).

- ``minimum_jerk``: Flash & Hogan (1985), the closed-form hand trajectory.
- ``torque_change``: Uno, Kawato & Suzuki (1989), minimum torque change of the
  same arm, by direct multiple shooting with CasADi + IPOPT.
- ``minimum_time``: the fastest reach of the same arm under its torque and
  velocity limits, same solver; also time plus effort (``effort``) and the arm
  through the core's actuator lag (``time_constant``).
- ``compare``: the learned reach against the three, pair by pair.

CasADi is an optional dependency (``pip install handreach[human]``); only the
optimal-control modules need it, and they say so in a one-line error.
"""

# The comparison's options, here so the CLI can show them without importing the solvers.
END_MODES = ("reach", "target")      # where minimum jerk and minimum torque change end (see compare)
INTERVALS_RANGE = (10, 400)          # control intervals of the optimal-control solvers
