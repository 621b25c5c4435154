"""Exceptions raised by capsulekit.

A run that ends for a physical or numerical reason does not raise: :meth:`capsulekit.Simulation.run`
returns a result whose ``outcome`` says why (:mod:`capsulekit.outcomes`). The solvers raise the
:class:`ConvergenceError` family internally, and the run turns each into its outcome (the class
attribute ``outcome``). Only an interruption reaches the caller, as :class:`RunInterrupted`, so that
a loop over runs stops when the user asks it to.
"""

from __future__ import annotations

from typing import Any


class CapsulekitError(Exception):
    """Base class of capsulekit's errors."""


class MeshError(CapsulekitError, ValueError):
    """A mesh is malformed (wrong shapes, indices out of range, not closed, ...)."""


class ParameterError(CapsulekitError, ValueError):
    """A user parameter is out of its physical or numerical range."""


class OutputFolderError(CapsulekitError, OSError):
    """An output folder cannot take a run: not writable, too little free space, or it holds another run."""


class ConvergenceError(CapsulekitError, RuntimeError):
    """An iterative computation did not converge; a run that meets one ends with outcome ``diverged``."""

    outcome = "diverged"


class WallCrossedError(ConvergenceError):
    """The capsule crossed the channel wall: the lubrication film was not resolved (outcome ``wall-crossed``)."""

    outcome = "wall-crossed"


class RunInterrupted(KeyboardInterrupt):
    """A run was interrupted (Ctrl-C, SIGTERM) and ended cleanly: ``result`` holds the last accepted state
    (its outcome ``interrupted``) and the outputs were closed with it.

    A :class:`KeyboardInterrupt`, not an :class:`Exception`: a caller's ``except Exception`` around one
    run of a sweep does not swallow the user's request to stop.
    """

    def __init__(self, result: Any) -> None:
        super().__init__("the run was interrupted")
        self.result = result
