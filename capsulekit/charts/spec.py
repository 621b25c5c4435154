"""What a chart is: one membrane law in one channel at one resolution, over a grid of (a/ℓ, Ca).

A :class:`ChartSpec` holds everything that makes two charts comparable — the law and its parameters,
the channel and its aspect ratio, the solver, the capsule resolution, the bending modulus — and the
grid. Its :attr:`~ChartSpec.key` (the HDF5 group name) is made of the physics only, not of the grid,
so that a sweep over more Ca values extends the same chart. Each grid point is run by
:meth:`ChartSpec.simulation`, the same :class:`~capsulekit.Simulation` as ``capsulekit simulate``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field, replace
from typing import cast

import numpy as np

from capsulekit._typing import Array
from capsulekit.axisym.meridian import Meridian, MeridianBasis, uniform_theta
from capsulekit.axisym.solver import AxisymmetricSolver
from capsulekit.dynamics import StopCriteria
from capsulekit.errors import ParameterError
from capsulekit.geometry.channels import CircularChannel, RectangularChannel, SquareChannel
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.transfer import carried_onto
from capsulekit.laws.base import MembraneLaw
from capsulekit.laws.registry import available_laws, get_law
from capsulekit.newton import NewtonKrylov
from capsulekit.simulation import Simulation

GEOMETRIES = ("square", "rectangular", "circular")
SOLVERS = ("3d", "axisymmetric")
STEADY_METHODS = ("time", "newton")
"""How a 3D case reaches its steady state (:attr:`ChartSpec.steady`)."""
CHART_AREA_TOLERANCE = 1e-4
"""Steady-state area tolerance of a chart's runs (over the initial area, per unit time; the paper's
criterion, and ``capsulekit simulate``'s, is 5e-4). Measured on the tube chart at 33 meridian nodes,
NH a/ℓ 1.1, Ca 0.02: with 5e-4 the run from rest stops at tV/ℓ 3.5 still contracting, L 0.67 % and
v_o 0.36 % away from the run continued from Ca 0.01; with 1e-4 the two agree to 9e-5 and 7e-5 (2e-5:
5e-6), for 20–40 % more evaluations. A chart must not depend on where its cases started from."""

DEFAULT_NODES = {"3d": 2562, "axisymmetric": 33}
"""The default resolution of each solver (:data:`capsulekit.simulation.DEFAULT_NODES`, the meridian's
:data:`capsulekit.axisym.solver.DEFAULT_NODES`)."""


@dataclass(frozen=True)
class ChartSpec:
    """One chart: a law, a channel, a resolution and the (a/ℓ, Ca) grid.

    Parameters
    ----------
    law
        Registered law name (``capsulekit laws``).
    law_parameters
        The law's parameters other than its defaults, e.g. ``{"area_ratio": 1.0}`` (SK's C).
    geometry
        ``square``, ``rectangular`` (then ``width_over_depth``) or ``circular``.
    size_ratios, capillary_numbers
        The grid: a/ℓ and Ca values, each strictly increasing.
    solver
        ``3d`` or ``axisymmetric`` (circular only); None: the axisymmetric solver in a tube, 3D otherwise.
    nodes
        Capsule nodes (meridian nodes for the axisymmetric solver); None: :data:`DEFAULT_NODES`.
    width_over_depth
        W/h of a rectangular channel (ℓ = √(Wh)/2); 1 otherwise.
    bending_modulus
        Helfrich k_b/(G_s ℓ²), 0 for the paper's bending-free membrane.
    prestress
        Osmotic inflation α (:mod:`capsulekit.laws.prestress`), 0 for the paper's stress-free capsule.
    bending_reference
        ``flat`` or ``sphere`` (:attr:`capsulekit.Simulation.bending_reference`).
    depth_offset
        x/ℓ of a capsule held off the axis along the depth h, the microscope's line of sight
        (``Simulation(offset=(x, 0), hold_offset=True)``: the shape of one passing there while it migrates;
        3D only); its profile is the section x = 0, the channel's mid-plane the microscope is focused on.
        0 for the paper's centred capsule.
    wall_element_size
        The 3D wall's element size [ℓ]; None: the default (0.1ℓ, docs/validation.md). A finer wall is a
        reference for the charts' own error (``benchmarks/chart_accuracy.py``), not a chart of its own.
    steady
        How each 3D case reaches its steady state: ``time`` (RKC2 time steps to the stop criteria) or
        ``newton`` (:class:`~capsulekit.newton.NewtonKrylov`: time steps through the transient, then the
        stationary equation solved directly; experimental: it falls back to the time steps wherever the
        membrane is compressed, most of the paper's chart, docs/benchmarks.md). Not part of
        :attr:`physics`: where Newton converges it lands within the time steps' own stop-criterion error
        of their steady state (measured at NH square a/ℓ 1.0, Ca 0.05, and in ``tests/test_newton.py``),
        and the sweep's provenance records which was used.
    max_time
        Time limit [ℓ/V] of each case's run (its outcome ``max-time`` past it).
    area_tolerance
        Steady-state area tolerance of each run (:data:`CHART_AREA_TOLERANCE`).
    """

    law: str
    size_ratios: tuple[float, ...]
    capillary_numbers: tuple[float, ...]
    geometry: str = "square"
    law_parameters: dict[str, float] = field(default_factory=dict)
    solver: str | None = None
    nodes: int | None = None
    width_over_depth: float = 1.0
    bending_modulus: float = 0.0
    prestress: float = 0.0
    bending_reference: str = "flat"
    depth_offset: float = 0.0
    wall_element_size: float | None = None
    steady: str = "time"
    max_time: float = 40.0
    area_tolerance: float = CHART_AREA_TOLERANCE

    def __post_init__(self) -> None:
        if self.law not in available_laws():
            raise ParameterError(f"unknown law {self.law!r}; available: {available_laws()}")
        if self.geometry not in GEOMETRIES:
            raise ParameterError(f"unknown geometry {self.geometry!r}; choose from {list(GEOMETRIES)}")
        solver = self.solver or ("axisymmetric" if self.geometry == "circular" else "3d")
        if solver not in SOLVERS:
            raise ParameterError(f"unknown solver {solver!r}; choose from {list(SOLVERS)}")
        if solver == "axisymmetric" and self.geometry != "circular":
            raise ParameterError("the axisymmetric solver needs the circular geometry")
        object.__setattr__(self, "solver", solver)
        object.__setattr__(self, "nodes", self.nodes or DEFAULT_NODES[solver])
        for name in ("size_ratios", "capillary_numbers"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or not all(math.isfinite(v) and v > 0 for v in values):
                raise ParameterError(f"{name} must be positive numbers, got {values!r}")
            if any(b <= a for a, b in itertools.pairwise(values)):
                raise ParameterError(f"{name} must be strictly increasing, got {values!r}")
            object.__setattr__(self, name, values)
        if self.geometry != "rectangular" and self.width_over_depth != 1.0:
            raise ParameterError("width_over_depth is for the rectangular geometry")
        if not (self.width_over_depth > 0 and self.bending_modulus >= 0 and self.max_time > 0
                and self.area_tolerance > 0):
            raise ParameterError("width_over_depth, max_time and area_tolerance must be positive, bending_modulus ≥ 0")
        if not self.depth_offset >= 0:
            raise ParameterError(f"depth_offset is a distance off the axis, ≥ 0 (got {self.depth_offset:g}; the "
                                 "capsule at −x is the mirror image of the one at x)")
        if self.depth_offset and solver != "3d":
            raise ParameterError("a capsule off the axis (depth_offset) needs the 3D solver")
        if self.steady not in STEADY_METHODS:
            raise ParameterError(f"unknown steady method {self.steady!r}; choose from {list(STEADY_METHODS)}")
        if self.steady == "newton" and solver != "3d":
            raise ParameterError("the Newton–Krylov steady solve is for the 3D solver; the axisymmetric one takes steady 'time'")
        if self.wall_element_size is not None and not (solver == "3d" and self.wall_element_size > 0):
            raise ParameterError(f"wall_element_size is the 3D wall's element size, > 0 (got {self.wall_element_size!r}"
                                 f" with the {solver} solver)")
        object.__setattr__(self, "law_parameters", {k: float(v) for k, v in sorted(self.law_parameters.items())})
        self.membrane_law()  # the law's own checks of its parameters
        for a in self.size_ratios:  # the run's own checks, before any case runs
            self.simulation(a, self.capillary_numbers[0])

    def membrane_law(self) -> MembraneLaw:
        return get_law(self.law, **self.law_parameters)

    @property
    def physics(self) -> dict:
        """What makes two charts the same chart, JSON-ready (the HDF5 group's attributes)."""
        law = self.membrane_law()
        return {"law": self.law, "law_parameters": law.parameters(), "geometry": self.geometry,
                "width_over_depth": self.width_over_depth, "solver": self.solver, "nodes": self.nodes,
                "bending_modulus": self.bending_modulus, "max_time": self.max_time,
                "area_tolerance": self.area_tolerance,
                **({"prestress": self.prestress} if self.prestress else {}),  # absent at 0: the keys stay
                **({"depth_offset": self.depth_offset} if self.depth_offset else {}),
                **({"wall_element_size": self.wall_element_size} if self.wall_element_size is not None else {}),
                **({"bending_reference": self.bending_reference} if self.bending_reference != "flat" else {})}

    @property
    def key(self) -> str:
        """HDF5 group name: readable, with a digest of :attr:`physics` (e.g. ``nh-circular-axisymmetric-n33-1a2b3c4d``)."""
        digest = hashlib.sha256(json.dumps(self.physics, sort_keys=True).encode()).hexdigest()[:8]
        return f"{self.law}-{self.geometry}-{self.solver}-n{self.nodes}-{digest}"

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (number of a/ℓ, number of Ca)."""
        return len(self.size_ratios), len(self.capillary_numbers)

    def flow(self) -> SquareChannel | RectangularChannel | CircularChannel:
        if self.geometry == "square":
            return SquareChannel()
        if self.geometry == "circular":
            return CircularChannel()
        r = math.sqrt(self.width_over_depth)  # ℓ = √(W h)/2 = 1: W = 2√r, h = 2/√r
        return RectangularChannel(2.0 * r, 2.0 / r)

    def simulation(self, size_ratio: float, capillary_number: float) -> Simulation:
        """The run of one grid point (the same as ``capsulekit simulate`` with these settings)."""
        sim = Simulation(law=self.membrane_law(), flow=self.flow(), size_ratio=size_ratio,
                         capillary_number=capillary_number, nodes=self.nodes,
                         solver=(AxisymmetricSolver() if self.solver == "axisymmetric"
                                 else NewtonKrylov() if self.steady == "newton" else None),
                         bending_modulus=self.bending_modulus, prestress=self.prestress,
                         bending_reference=self.bending_reference, offset=(self.depth_offset, 0.0),
                         hold_offset=bool(self.depth_offset), wall_element_size=self.wall_element_size)
        criteria = sim.criteria if sim.criteria is not None else StopCriteria()
        return replace(sim, criteria=replace(criteria, max_time=self.max_time, area_tolerance=self.area_tolerance))

    def refined(self) -> ChartSpec:
        """The same chart one resolution finer: 2n − 1 meridian nodes, or the next icosphere (4n − 6)."""
        nodes = cast(int, self.nodes)
        return replace(self, nodes=2 * nodes - 1 if self.solver == "axisymmetric" else 4 * nodes - 6)

    def refined_shape(self, shape: Array) -> Array:
        """A final shape of this chart carried to :meth:`refined`'s nodes: the meridian spline evaluated
        at the finer nodes' parameters, or the surface subdivided — or, for a geodesic sphere cut by an
        odd k > 1 (4002 nodes), whose subdivision is not the finer sphere's mesh, carried onto that mesh
        by material position (:func:`~capsulekit.geometry.transfer.carried_onto`)."""
        if self.solver == "axisymmetric":
            basis = MeridianBasis(uniform_theta(cast(int, self.nodes)))
            return Meridian(basis, np.asarray(shape)).evaluate(uniform_theta(cast(int, self.refined().nodes)))
        a, ca = self.size_ratios[0], self.capillary_numbers[0]
        reference = self.simulation(a, ca).reference_mesh()
        subdivided = SurfaceMesh(np.asarray(shape), reference.triangles).refined()
        finer = self.refined().simulation(a, ca).reference_mesh()
        if np.array_equal(subdivided.triangles, finer.triangles):
            return subdivided.points
        return carried_onto(reference, np.asarray(shape), finer)

    def grid(self) -> np.ndarray:
        """All grid points as ``(n_a, n_ca, 2)`` (a/ℓ, Ca)."""
        a, ca = np.meshgrid(self.size_ratios, self.capillary_numbers, indexing="ij")
        return np.stack([a, ca], axis=-1)
