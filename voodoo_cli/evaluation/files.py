"""Writing report and labels files whole or not at all."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from voodoo_cli.errors import VoodooError


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path``: a temporary file in the same folder, then os.replace.

    A reader never sees a half-written file, and a failed write leaves the old file (if any) and
    no temporary behind. The folder is created when missing; OSError becomes a VoodooError.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise VoodooError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="") as file:
            file.write(text)
        os.replace(temporary, path)
    except BaseException as exc:
        Path(temporary).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise VoodooError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise
