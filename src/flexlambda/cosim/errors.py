"""The one exception type that the command line turns into a one-line error."""


class UserError(Exception):
    """Bad input or a failure the user can act on; printed without a traceback."""

    exit_status = 2  # what the command line exits with
