"""Atomic file writes for the outputs: write a temporary sibling, then rename it over the target."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary sibling of ``path`` and rename it to ``path``.

    The temporary name keeps the suffix of ``path`` (writers that pick the format from the suffix
    still work) and starts with a dot. If ``write`` raises, the temporary file is removed and
    ``path`` is left as it was: a reader never sees a half-written file under the final name.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
