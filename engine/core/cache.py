"""The user cache folder where built databases are kept between runs."""

from __future__ import annotations

import os
from pathlib import Path


def user_cache_dir() -> Path:
    """`$STATEMATCH_CACHE`, else `$XDG_CACHE_HOME/statematch`, else `~/.cache/statematch`."""
    explicit = os.environ.get("STATEMATCH_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "statematch"
