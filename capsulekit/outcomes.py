"""How a run ended: the outcome names, their exit codes and what a user should do about each.

Every run ends with one outcome (``summary.json``'s ``outcome``, ``RunResult.outcome``):

=================  ====  ==========================================================================
outcome            exit  meaning
=================  ====  ==========================================================================
steady             0     the steady state of the stop criteria was reached (physics.md §4)
no-steady-state    0     the physics has none: continuous elongation (NH above Ca_max, paper Fig. 4)
max-time           3     not settled by ``max_time``: no verdict yet, run longer or continue
wall-crossed       4     the capsule crossed the channel wall: the lubrication film was not resolved
diverged           5     the numerical solution broke down (non-finite velocity, step underflow, a
                         folded meridian)
interrupted        130   stopped by the user (Ctrl-C or SIGTERM), as a shell reports SIGINT
=================  ====  ==========================================================================

Exit code 2 is a usage error (bad parameter, unusable output folder) before any computation, and 1
an unexpected error (a bug), with its traceback. The first two outcomes are the physics' answer; the
others are not, and their observables (of the last accepted state) are not a steady shape.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

from capsulekit.errors import RunInterrupted

R = TypeVar("R")


@dataclass(frozen=True)
class Outcome:
    """One way a run can end.

    Parameters
    ----------
    name
        The machine-readable outcome (``summary.json``'s ``outcome``).
    exit_code
        The ``capsulekit`` command's exit status for it.
    advice
        What to do, for the console's one-line message.
    """

    name: str
    exit_code: int
    advice: str


OUTCOMES: dict[str, Outcome] = {o.name: o for o in (
    Outcome("steady", 0, "steady state reached"),
    Outcome("no-steady-state", 0, "the capsule has no steady state here (a physical outcome, e.g. NH above Ca_max)"),
    Outcome("max-time", 3, "not steady yet: rerun with a larger --max-time"),
    Outcome("wall-crossed", 4, "the lubrication film is not resolved: refine --wall-element-size or --nodes"),
    Outcome("diverged", 5, "the numerical solution broke down: try more --nodes, a smaller Ca or bending"),
    Outcome("interrupted", 130, "interrupted: the outputs hold the run up to its last accepted step"),
)}

USAGE_EXIT_CODE = 2
"""Exit status of a usage error (bad parameter, unusable output folder), raised before any computation."""



def unless_interrupted(result: R, outcome: str) -> R:
    """``result``, or :class:`~capsulekit.errors.RunInterrupted` carrying it when ``outcome`` is
    ``interrupted``: the one rule of :meth:`capsulekit.Simulation.run` for a user's interrupt."""
    if outcome == "interrupted":
        raise RunInterrupted(result)
    return result
