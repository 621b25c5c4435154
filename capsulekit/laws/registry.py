"""Membrane laws by name: the public ``available_laws`` and ``get_law``."""

from __future__ import annotations

from dataclasses import fields

from capsulekit import plugins
from capsulekit.errors import ParameterError
from capsulekit.laws.base import MembraneLaw


def available_laws() -> list[str]:
    """Names of every registered membrane law (built-ins and plugins), sorted.

    Examples
    --------
    >>> import capsulekit as ck
    >>> {"nh", "sk"} <= set(ck.available_laws())
    True
    """
    return sorted(plugins.available("laws"))


def get_law(name: str | MembraneLaw, **params: float) -> MembraneLaw:
    """A membrane law instance from its registered name and parameters.

    Parameters
    ----------
    name
        Registered name (case-insensitive: ``"nh"``, ``"sk"``, or a plugin's), or a law instance,
        returned unchanged when no parameters are given.
    **params
        Law parameters by field name (``shear_modulus``, ``area_ratio``) or alias (``C``).

    Raises
    ------
    ValueError
        Unknown name (the message lists the available laws) or unknown parameter (the message lists
        the law's parameters).

    Examples
    --------
    >>> import capsulekit as ck
    >>> round(ck.get_law("SK", C=2).area_modulus, 6)  # K_s = G_s (1 + 2C)
    5.0
    """
    if isinstance(name, MembraneLaw):
        if params:
            raise ParameterError("parameters cannot be given with a law instance")
        return name
    cls = plugins.load("laws", name)
    accepted = {f.name for f in fields(cls)}
    aliases = getattr(cls, "aliases", {})
    kwargs = {}
    for key, value in params.items():
        field_name = aliases.get(key, key)
        if field_name not in accepted:
            names = sorted(accepted | set(aliases))
            raise ParameterError(f"law {name!r} has no parameter {key!r}; it accepts {names}")
        kwargs[field_name] = float(value)
    return cls(**kwargs)
