"""Look up built-in and third-party parts by name.

A third-party package advertises a part in its ``pyproject.toml``::

    [project.entry-points."capsulekit.laws"]
    yeoh = "capsulekit_yeoh:Yeoh"

(groups: ``capsulekit.laws``, membrane laws; ``capsulekit.hypotheses``, the mismatch diagnosis's
candidate physics, each a :class:`capsulekit.diagnosis.Hypothesis`).

Built-ins win over plugins of the same name; a plugin that fails to load gives a warning and is
left out, it never breaks ``import capsulekit``. Names are case-insensitive.
"""

from __future__ import annotations

import warnings
from functools import cache
from importlib.metadata import entry_points
from typing import Any


def _builtin_laws() -> dict[str, Any]:
    from capsulekit.laws import BUILTIN_LAWS

    return dict(BUILTIN_LAWS)


def _builtin_hypotheses() -> dict[str, Any]:
    from capsulekit.diagnosis.hypotheses import BUILTIN_HYPOTHESES

    return dict(BUILTIN_HYPOTHESES)


BUILTIN_GROUPS = {"laws": _builtin_laws, "hypotheses": _builtin_hypotheses}
"""Each plugin group's built-in parts, imported on first use."""


def _builtin(group: str) -> dict[str, Any]:
    if group not in BUILTIN_GROUPS:
        raise ValueError(f"unknown plugin group {group!r}; known: {sorted(BUILTIN_GROUPS)}")
    return BUILTIN_GROUPS[group]()


@cache
def available(group: str) -> dict[str, Any]:
    """Return ``{name: part}`` for ``group`` ("laws", "hypotheses"), built-ins first, then entry points."""
    parts = _builtin(group)
    for ep in entry_points(group=f"capsulekit.{group}"):
        name = ep.name.lower()
        if name in parts:
            warnings.warn(f"plugin {ep.name!r} shadows a built-in {group} entry; ignored", RuntimeWarning,
                          stacklevel=2)
            continue
        try:
            parts[name] = ep.load()
        except Exception as err:  # noqa: BLE001 -- a broken plugin must not break capsulekit
            warnings.warn(f"{group} plugin {ep.name!r} failed to load: {err}", RuntimeWarning, stacklevel=2)
    return parts


def load(group: str, name: str) -> Any:
    """The part registered under ``name`` in ``group``; a ``ValueError`` lists what is available."""
    parts = available(group)
    try:
        return parts[name.lower()]
    except KeyError:
        raise ValueError(f"unknown {group[:-1]} {name!r}; available: {sorted(parts)}") from None
