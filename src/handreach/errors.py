"""The one error type the CLI turns into a one-line message and a non-zero exit."""


class HandreachError(ValueError):
    """A problem with the user's input: its message names the culprit and what is allowed.

    A ``ValueError``, the type Gymnasium and Python users catch for bad arguments.
    """
