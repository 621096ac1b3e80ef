"""The one exception type that reaches a user.

Every stage raises :class:`VoodooError` for bad input (a missing path, a file that is not MCAP, a
missing topic, ...). The CLI prints its message as one line on stderr and exits non-zero; any
other exception is a bug.
"""


class VoodooError(Exception):
    """Bad input or a failed job, told to the user as one line (``str(error)``)."""

    exit_code: int = 2


def warn(message: str) -> None:
    """Tell the user something that does not stop the job (one line on stderr)."""
    import sys

    print(f"warning: {message}", file=sys.stderr)
