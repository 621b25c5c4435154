"""Backend selection of the single-layer operator: a backend is a namespace of its loops.

``_backend(name)`` gives, for ``"numpy"`` (the reference loops of ``capsulekit.bem._numpy`` and
``kernels.stokeslet_sum``) or ``"numba"`` (``capsulekit.bem._numba``, imported when first
selected), a namespace with the functions named in ``_KERNELS``, which have the same signatures in
every backend. The operators (``capsulekit.bem.operators``, ``capsulekit.bem.pairs``) call the
loops only through it. Apart from the NumPy loops so that the reference backend knows of no other:
a new backend is one more entry in ``_BACKENDS``.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

from capsulekit.bem import kernels
from capsulekit.bem._numpy import (
    _numpy_apply_corrections,
    _numpy_ball_pairs,
    _numpy_classify,
    _numpy_corrections,
    _numpy_far_matrix,
    _numpy_point_forces,
)
from capsulekit.errors import ParameterError

_KERNELS = ("stokeslet_sum", "stresslet_sum", "point_forces", "far_matrix", "ball_pairs", "classify", "corrections",
            "apply_corrections")  # fmt: skip


def _numpy_backend() -> SimpleNamespace:
    return SimpleNamespace(
        stokeslet_sum=kernels.stokeslet_sum,
        stresslet_sum=kernels.stresslet_sum,
        point_forces=_numpy_point_forces,
        far_matrix=_numpy_far_matrix,
        ball_pairs=_numpy_ball_pairs,
        classify=_numpy_classify,
        corrections=_numpy_corrections,
        apply_corrections=_numpy_apply_corrections,
    )


def _numba_backend() -> SimpleNamespace:
    from capsulekit.bem import _numba

    return SimpleNamespace(**{name: getattr(_numba, name) for name in _KERNELS})


_BACKENDS: dict[str, Callable[[], SimpleNamespace]] = {"numpy": _numpy_backend, "numba": _numba_backend}


def _backend(name: str) -> SimpleNamespace:
    try:
        return _BACKENDS[name]()
    except KeyError:
        raise ParameterError(f"unknown backend {name!r}; available: {sorted(_BACKENDS)}") from None

