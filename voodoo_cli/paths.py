"""Where the shared real data lives (``../shared/data`` beside the checkout)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path | None:
    """``$VOODOO_SHARED_DATA``, else ``../shared/data`` beside the checkout; None where absent."""
    env = os.environ.get("VOODOO_SHARED_DATA")
    candidates = [Path(env)] if env else [REPO_ROOT.parent / "shared" / "data"]
    for path in candidates:
        if path.is_dir():
            return path
    return None
