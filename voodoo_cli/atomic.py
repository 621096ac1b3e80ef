"""Writing a file whole or not at all.

A writer fills a temporary file in the target's own folder and renames it over the target with
:func:`os.replace` only once the content is complete. The rename is atomic only within one file
system, and the target's folder is the one place certain to be on the target's file system (the
system's temp folder often is not), so a reader sees the old file or the new one, never half of
one. A write that fails or is interrupted (any exception, KeyboardInterrupt included) removes
the temporary and leaves the old file as it was.

Temporaries are dot names ``.<name>.<pid>-<random><suffix>`` that no reader takes for the
finished file, unique per writer, and created with the user's usual permissions
(``tempfile.mkstemp`` would make them private, and the renamed file with them). An OSError
becomes a :class:`~voodoo_cli.errors.VoodooError` with a one-line message naming the target.

Typical use, for content at hand or streamed into a file::

    write_text_atomically(path, text)

    with TemporaryBeside(path) as temporary, open(temporary, "w") as f:
        ...  # write f; path appears when the with block ends cleanly
"""

from __future__ import annotations

import glob
import os
import secrets
from pathlib import Path

from voodoo_cli.errors import VoodooError


def write_failed(path: Path, exc: OSError) -> VoodooError:
    """The one-line error of a failed write of ``path``."""
    return VoodooError(f"cannot write {path}: {exc.strerror or exc}")


class TemporaryBeside:
    """A new empty temporary file beside ``path`` (created at once), renamed over ``path`` by
    :meth:`commit` or removed by :meth:`discard`.

    As a context manager it gives the temporary's path and commits when the block ends
    cleanly, discards on any exception. Writers whose file outlives one block (a streamed
    MCAP, two files renamed together) call :meth:`commit` and :meth:`discard` themselves.
    ``suffix`` ends the temporary's name (a video keeps ``.mp4`` so encoders pick the format).
    """

    def __init__(self, path: Path, suffix: str = ".part") -> None:
        self.target = Path(path)
        unique = f"{os.getpid()}-{secrets.token_hex(4)}"
        self.path = self.target.with_name(f".{self.target.name}.{unique}{suffix}")
        try:
            self.path.open("xb").close()
        except OSError as exc:
            raise write_failed(self.target, exc) from None

    def commit(self) -> None:
        """Rename the temporary over the target (the temporary is removed if that fails)."""
        try:
            os.replace(self.path, self.target)
        except OSError as exc:
            self.discard()
            raise write_failed(self.target, exc) from None

    def discard(self) -> None:
        """Remove the temporary (nothing happens when it is gone already)."""
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> Path:
        return self.path

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
            return
        self.discard()
        if isinstance(exc, OSError):
            raise write_failed(self.target, exc) from None


def remove_temporaries(path: Path) -> int:
    """Remove the temporaries that writers of ``path`` left behind (a killed process cannot
    discard its own); returns how many. Only for a caller that knows no writer of ``path`` is
    still running, such as the one task that produces it in a resumed run."""
    path = Path(path)
    removed = 0
    for temporary in path.parent.glob(f".{glob.escape(path.name)}.*.part"):
        temporary.unlink(missing_ok=True)
        removed += 1
    return removed


def write_bytes_atomically(path: Path, data: bytes, *, make_folder: bool = False) -> None:
    """Write ``data`` to ``path`` whole or not at all; ``make_folder`` creates a missing folder."""
    path = Path(path)
    if make_folder:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_failed(path, exc) from None
    with TemporaryBeside(path) as temporary:
        temporary.write_bytes(data)


def write_text_atomically(path: Path, text: str, *, make_folder: bool = False) -> None:
    """Write ``text`` as UTF-8 to ``path`` whole or not at all, line ends as given."""
    write_bytes_atomically(path, text.encode("utf-8"), make_folder=make_folder)
