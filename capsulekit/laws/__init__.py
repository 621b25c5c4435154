"""Membrane constitutive laws: the :class:`MembraneLaw` contract and the built-in NH and SK laws."""

from capsulekit.laws.base import MembraneLaw
from capsulekit.laws.neo_hookean import NeoHookean
from capsulekit.laws.skalak import Skalak

BUILTIN_LAWS = {"nh": NeoHookean, "sk": Skalak}

__all__ = ["BUILTIN_LAWS", "MembraneLaw", "NeoHookean", "Skalak"]
