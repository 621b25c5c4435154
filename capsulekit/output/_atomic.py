"""Atomic file writes for the outputs: write a temporary sibling, then rename it over the target; text,
standard JSON and matplotlib figures through it."""

from __future__ import annotations

import json
import math
import os
import uuid
from collections.abc import Callable
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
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


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def json_ready(value: Any) -> Any:
    """``value`` as standard JSON can hold it, recursively: NaN and infinities as None, NumPy scalars and
    arrays as numbers and lists, dataclasses as dicts, paths as strings."""
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if is_dataclass(value) and not isinstance(value, type):
        return json_ready(asdict(value))
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | Path, document: Any, *, indent: int = 1) -> Path:
    """Write ``document`` (:func:`json_ready`) to ``path`` atomically."""
    return write_text(path, json.dumps(json_ready(document), indent=indent) + "\n")


def save_figure(fig: Any, path: str | Path, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG to ``path`` atomically, and close it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    finally:
        plt.close(fig)
