"""Membrane constitutive laws: the :class:`MembraneLaw` contract and the built-in laws — NH and SK (the
paper's), Evans–Skalak (ES, K_s/G_s free) and Mooney–Rivlin (MR, softening to hardening)."""

from capsulekit.laws.base import MembraneLaw
from capsulekit.laws.evans_skalak import EvansSkalak
from capsulekit.laws.mooney_rivlin import MooneyRivlin
from capsulekit.laws.neo_hookean import NeoHookean
from capsulekit.laws.skalak import Skalak

BUILTIN_LAWS = {"nh": NeoHookean, "sk": Skalak, "es": EvansSkalak, "mr": MooneyRivlin}

__all__ = ["BUILTIN_LAWS", "EvansSkalak", "MembraneLaw", "MooneyRivlin", "NeoHookean", "Skalak"]
