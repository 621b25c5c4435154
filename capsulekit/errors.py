"""Exceptions raised by capsulekit."""


class CapsulekitError(Exception):
    """Base class of capsulekit's errors."""


class MeshError(CapsulekitError, ValueError):
    """A mesh is malformed (wrong shapes, indices out of range, not closed, ...)."""


class ParameterError(CapsulekitError, ValueError):
    """A user parameter is out of its physical or numerical range."""


class ConvergenceError(CapsulekitError, RuntimeError):
    """An iterative computation did not converge."""
