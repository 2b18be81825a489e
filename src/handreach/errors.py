"""The one error type the CLI turns into a one-line message and a non-zero exit."""


class HandreachError(Exception):
    """A problem with the user's input: its message names the culprit and what is allowed."""
