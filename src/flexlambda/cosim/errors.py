"""The one exception type that the command line turns into a one-line error, and the log of a bug."""


class UserError(Exception):
    """Bad input or a failure the user can act on; printed without a traceback."""

    exit_status = 2  # what the command line exits with


def write_bug_log(exc: BaseException, label: str, folder: str | None = None) -> str:
    """Write the traceback of an exception nobody foresaw to a log file; its path (for the one line).

    The log goes to ``folder`` (a run's output folder), else FLEXLAMBDA_LOG_DIR,
    else the temp folder.
    """
    import os
    import sys
    import tempfile
    import time
    import traceback

    folder = folder or os.environ.get("FLEXLAMBDA_LOG_DIR") or tempfile.gettempdir()
    name = "".join(c if c.isalnum() or c in "-_." else "_" for c in label)
    path = os.path.join(str(folder), f"error-{name}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log")
    try:
        with open(path, "w") as log:
            log.write(" ".join(sys.argv) + "\n\n" + "".join(traceback.format_exception(exc)))
    except OSError:
        return "(no log: its folder could not be written)"
    return path
