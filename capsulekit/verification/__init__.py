"""Verification: named validation cases at production resolution (``capsulekit validate NAME``).

Each case returns rows ``{"case", "quantity", "measured", "reference", "rel_error", "note"}``;
the command prints them as a table and writes them as JSON. The results of a run by hand are
recorded in ``docs/validation.md`` with the machine and date. Fast, coarse versions of the same
checks run in ``make test``.

Modules: :mod:`.limits` (analytic limits, convergence), :mod:`.paper` (the reference paper's results)
and :mod:`.paper_figures`, :mod:`.crosscheck` (3D against axisymmetric), on the stored runs of
:mod:`.runs`; every case yields :mod:`.rows`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from capsulekit.verification import crosscheck, paper
from capsulekit.verification.limits import (
    confined_convergence,
    rigid_tube,
    shear,
    stokes_drag,
    wall_length,
    wall_noslip,
)
from capsulekit.verification.rows import Row

CASES: dict[str, Callable[..., Iterator[Row]]] = {
    "stokes-drag": stokes_drag,
    "wall-length": wall_length,
    "wall-noslip": wall_noslip,
    "shear": shear,
    "rigid-tube": rigid_tube,
    "confined-convergence": confined_convergence,
    "fig3-profiles": paper.fig3_profiles,
    "fig3-bending": paper.fig3_bending,
    "fig3-high-ca": paper.fig3_high_ca,
    "ca-max": paper.ca_max,
    "fig9-pairs": paper.fig9_pairs,
    "apparent-radius": paper.apparent_radius,
    "axisym-limits": crosscheck.axisymmetric_limits,
    "axisym-crosscheck": crosscheck.solver_crosscheck,
    "tube-ca-max": crosscheck.tube_ca_max,
    "fixed-shape-crosscheck": crosscheck.fixed_shape_crosscheck,
    "axisym-crosscheck-extrapolated": crosscheck.extrapolated_crosscheck,
    "axisym-crosscheck-bending": crosscheck.bending_crosscheck,
}
"""Every case by name. The paper-reproduction cases (:mod:`.paper`) and the solver cross-check
(:mod:`.crosscheck`) also take ``store=DIR`` to keep and reuse their runs."""

