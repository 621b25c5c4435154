"""The 3D solver against the axisymmetric one: the same capsules in a tube of radius ℓ.

The two solvers share no discretisation (triangulated surface with P1 elements and a meshed tube
against a spline meridian with conical elements and the tube's generating line), so their agreement
on L/ℓ, L_p/ℓ and v_o/V checks both. Cases: NH and SK (C = 1) at a/ℓ = 0.9, 1.0, 1.1 and three Ca
each, below the NH tube's Ca_max. Each 3D run starts from the steady state of the same capsule at the
next smaller Ca (continuation, recorded as ``start`` in the stored summary): the same steady state,
reached sooner. The reference is the axisymmetric tension-field membrane (the solver's default, the
wrinkled limit of the bending-free 3D elements); the carried-compression model is reported beside it.
``capsulekit validate axisym-crosscheck --store DIR`` keeps the runs (resumable).

``axisym-limits`` measures the axisymmetric solver against its analytic limits; ``tube-ca-max``
brackets the NH tube's Ca_max with the axisymmetric solver (runs from rest, as
:func:`capsulekit.verification.paper.bracket_ca_max`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from capsulekit.axisym.capsule_layer import capsule_self_weights
from capsulekit.axisym.flow import AxisymmetricFlow
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.rigid import rigid_sphere_velocity
from capsulekit.axisym.surface import on_icosphere
from capsulekit.axisym.wall import TubeWall
from capsulekit.bem.wall import wall_solver
from capsulekit.fem.kinematics import reference_configuration
from capsulekit.flow import CapsuleFlow, centroid_velocity
from capsulekit.geometry.channels import CircularChannel
from capsulekit.geometry.shapes import icosphere_nodes
from capsulekit.laws.registry import get_law

CROSSCHECK_CA: dict[float, tuple[float, ...]] = {0.9: (0.02, 0.05, 0.1), 1.0: (0.02, 0.04, 0.07),
                                                 1.1: (0.01, 0.03, 0.05)}
"""Capillary numbers per a/ℓ: from a nearly spherical capsule to a parachute, below the NH tube's
Ca_max (about 0.19, 0.10, 0.06 at a/ℓ = 0.9, 1.0, 1.1)."""
from capsulekit.verification.limits import haberman_sayre
from capsulekit.verification.paper import (
    CA_MAX_GUESS,
    TUBE_CA_MAX_NODES,
    bracket_ca_max,
    bracket_cost,
    bracket_runs,
)
from capsulekit.verification.rows import Row, row
from capsulekit.verification.runs import Case, Outcome, RunStore


def solver_crosscheck(nodes: int = 2562, wall_element_size: float = 0.1, meridian_nodes: tuple[int, ...] = (33, 65),
                      laws: tuple[str, ...] = ("nh", "sk"), size_ratios: tuple[float, ...] = (0.9, 1.0, 1.1),
                      store: Path | str | None = None) -> Iterator[Row]:
    """3D against axisymmetric in the tube: NH and SK, a/ℓ = 0.9, 1.0, 1.1, three Ca each.

    Rows: L, L_p, v_o/V of the 3D run (measured) against the finest axisymmetric run of the relaxed
    (tension-field) membrane (reference), with the coarser meridian's value, the carried-compression
    model's value, both run times and the steady verdicts in the note."""
    runs = RunStore(store)
    for law in laws:
        for a in size_ratios:
            previous: Outcome | None = None
            for ca in CROSSCHECK_CA[a]:
                three_d = runs.get(Case(law, a, ca, "circular", nodes, wall_element_size), start=previous)
                previous = three_d if three_d.steady else None
                axi = [runs.get(Case(law, a, ca, "circular", n, solver="axisymmetric")) for n in meridian_nodes]
                carried = runs.get(Case(law, a, ca, "circular", meridian_nodes[-1], solver="axisymmetric",
                                        relaxed=False))
                for key in ("L", "Lp", "vo_over_V"):
                    value = [o.summary.get(key, math.nan) for o in (three_d, *axi, carried)]  # nan: failed
                    coarse = ", ".join(f"{v:.4f} ({o.case.nodes})" for v, o in zip(value[1:-1], axi, strict=True))
                    yield row("axisym-crosscheck", f"{key} {law.upper()} a/ℓ={a} Ca={ca}: 3D vs axisymmetric",
                               value[0], value[-2],
                               f"3D {three_d.note}, wall {wall_element_size:g}ℓ; axisymmetric (relaxed) "
                               f"{coarse}, {axi[-1].note}; carried compression {value[-1]:.4f}; "
                               f"3D − relaxed {value[0] - value[-2]:+.4f}")


def extrapolated_crosscheck(nodes: int = 2562, wall_sizes: tuple[float, float] = (0.1, 0.08),
                            wall_half_length: float = 2.5, meridian_nodes: int = 65, speed_tolerance: float = 2e-3,
                            laws: tuple[str, ...] = ("nh", "sk"), size_ratios: tuple[float, ...] = (1.0, 1.1),
                            cases: tuple[tuple[str, float, float], ...] | None = None, bending_modulus: float = 0.0,
                            store: Path | str | None = None) -> Iterator[Row]:
    """The thin-film cross-check cases, 3D extrapolated to a zero wall element size, axisym settled to 2e-3 V.

    Rows of L, L_p and v_o/V of the 3D runs Richardson-extrapolated to a zero wall element size (order 2, see
    :func:`fixed_shape_crosscheck`) from two uniform walls, against the axisymmetric (relaxed) run settled
    to a largest node speed of ``speed_tolerance`` [V] (the default 0.02 V leaves the confined slugs still
    contracting: 0.7 % on L at a/ℓ = 1.1, docs/validation.md). Each 3D run continues, on its wall, from
    the stored default-wall steady state of the same case (0.1ℓ over L_t = 3ℓ, run if absent) to the
    default tolerance, at which the continuations stop with node speeds of 0.005–0.009 V; settling one
    further to 2e-3 V (NH a/ℓ 1.1, Ca 0.01) moved L by −0.09 % and v_o by −0.07 % in 14 ℓ/V, a cost
    (16 min a run here) that the 3D side does not repay.

    ``cases`` (law, a/ℓ, Ca) replaces the laws × size ratios × :data:`CROSSCHECK_CA` grid. With
    ``bending_modulus`` k_b/(G_s ℓ²) > 0 both solvers model the same membrane with Helfrich bending
    (:mod:`capsulekit.fem.bending`, :mod:`capsulekit.axisym.membrane`), which carries its compression:
    the axisymmetric run carries it (no tension field) and each 3D run continues from the bending-free
    run on the same wall to ``speed_tolerance`` too (with bending the 3D default tolerance stopped NH
    a/ℓ 1.1, Ca 0.05 0.9 % short on L). The notes give the 3D shape's :func:`azimuthal_asymmetry`: the
    comparison holds only where the 3D state is axisymmetric.
    """
    runs = RunStore(store)
    grid = cases or tuple((law, a, ca) for law in laws for a in size_ratios for ca in CROSSCHECK_CA[a])
    for law, a, ca in grid:
        base = runs.get(Case(law, a, ca, "circular", nodes))
        levels = [runs.get(Case(law, a, ca, "circular", nodes, h, wall_half_length=wall_half_length),
                           start=base if base.steady else None) for h in wall_sizes]
        if bending_modulus:
            levels = [runs.get(Case(law, a, ca, "circular", nodes, h, wall_half_length=wall_half_length,
                                    speed_tolerance=speed_tolerance, bending_modulus=bending_modulus),
                               start=o if o.steady else None) for h, o in zip(wall_sizes, levels)]
        axi = runs.get(Case(law, a, ca, "circular", meridian_nodes, solver="axisymmetric", relaxed=not bending_modulus,
                            speed_tolerance=speed_tolerance, bending_modulus=bending_modulus))
        membrane = f" k_b={bending_modulus:g}" if bending_modulus else ""
        mode, amplitude, roughness = azimuthal_asymmetry(levels[1].mesh.points)
        for key in ("L", "Lp", "vo_over_V"):
            coarse, fine = (o.summary.get(key, math.nan) for o in levels)
            value = richardson(wall_sizes, (coarse, fine), 2.0)
            yield row("axisym-crosscheck-extrapolated", f"{key} {law.upper()} a/ℓ={a} Ca={ca}{membrane}: 3D (h → 0) "
                       "vs axisymmetric", value, axi.summary[key],
                       f"3D walls {wall_sizes[0]:g}ℓ / {wall_sizes[1]:g}ℓ over L_t = {wall_half_length:g}ℓ: "
                       f"{coarse:.4f} / {fine:.4f} ({levels[0].note}; {levels[1].note}); "
                       f"axisymmetric ({'carried' if bending_modulus else 'relaxed'}, node speeds < "
                       f"{speed_tolerance:g} V) {axi.note}; 3D − axisymmetric {value - axi.summary[key]:+.4f}; "
                       f"3D azimuthal mode {mode} of {amplitude:.3f}ℓ, roughness {roughness:.3f}ℓ")


BENDING_CROSSCHECK_CASES: tuple[tuple[str, float, float], ...] = (("nh", 1.1, 0.05), ("nh", 1.0, 0.07),
                                                                ("nh", 0.9, 0.05))
"""(law, a/ℓ, Ca) of the cross-check with bending: the parachutes whose L, L_p the bending-free models disagree on."""

BENDING_CROSSCHECK_MODULUS = 0.01
"""k_b/(G_s ℓ²) of that check. The bending-free 3D body is wrinkled at the mesh scale where it is
compressed (rms 0.01–0.027ℓ off its mean surface); at k_b = 0.005 the NH a/ℓ 1.1, Ca 0.05 capsule
folds into six longitudinal lobes (0.086ℓ), a state the axisymmetric solver cannot have; at 0.01 it
stays axisymmetric (docs/validation.md)."""


def bending_crosscheck(store: Path | str | None = None) -> Iterator[Row]:
    """:func:`extrapolated_crosscheck` of :data:`BENDING_CROSSCHECK_CASES` with Helfrich bending in both solvers."""
    yield from extrapolated_crosscheck(cases=BENDING_CROSSCHECK_CASES, bending_modulus=BENDING_CROSSCHECK_MODULUS,
                                       store=store)


FIXED_SHAPE_CASES: tuple[tuple[str, float, float], ...] = (("nh", 1.1, 0.01), ("nh", 1.1, 0.03), ("nh", 1.1, 0.05),
                                                          ("sk", 1.1, 0.01), ("sk", 1.1, 0.05), ("nh", 1.0, 0.02))
"""(law, a/ℓ, Ca) of the fixed-shape check: the thin films, where the 3D and axisymmetric runs differ most."""


def fixed_shape_velocities(law: str, size_ratio: float, capillary_number: float, meridian: Meridian, *,
                           level: int = 4, wall_element_size: float = 0.1,
                           wall_half_length: float = 2.5) -> tuple[float, float]:
    """v_o/V of one axisymmetric shape under its own load by each solver's fluid operator, (3D, axisymmetric).

    No dynamics: the axisymmetric tension-field load of ``meridian`` (a steady state, say) is put on the
    ``level`` icosphere (:func:`capsulekit.axisym.surface.on_icosphere`) in a 3D tube meshed uniformly at
    ``wall_element_size`` over ±``wall_half_length``; both velocities are volume-corrected as in the runs,
    and v_o = (1/V) ∮ z (u·n) dS is each solver's own quadrature of it. The difference is the fluid
    solvers' alone (membrane mechanics and time stepping take no part).
    """
    reference = Meridian(meridian.basis, sphere_nodes(meridian.basis.theta, size_ratio))
    axi = AxisymmetricFlow(law=get_law(law), reference=reference, capillary_number=capillary_number, wall=TubeWall())
    q = axi.load(meridian.nodes)
    u = axi.lab_velocity(meridian.nodes)
    u = u + axi.volume_flux_correction(meridian, u) * meridian.normals
    mesh, q3 = on_icosphere(meridian, level, q)
    channel = CircularChannel()
    boundary = channel.boundary_mesh(element_size=wall_element_size, half_length=wall_half_length,
                                     refined_half_length=wall_half_length)
    flow = CapsuleFlow(law=get_law(law), reference=reference_configuration(mesh), triangles=mesh.triangles,
                       undisturbed=channel, capillary_number=capillary_number, wall=wall_solver(boundary))
    u3 = channel.undisturbed_velocity(mesh.points) + flow.disturbance(mesh.points, q3)
    u3 = u3 + flow.volume_flux_correction(mesh, u3) * mesh.vertex_normals
    return float(centroid_velocity(mesh, u3)[2]), meridian.centroid_velocity(u)


def observed_order(h: tuple[float, float, float], v: tuple[float, float, float]) -> float:
    """p with v(h) = v₀ + C hᵖ through three (h, v) (h decreasing), by bisection on p ∈ [0.25, 8]; NaN when
    no such p exists (the three are not in the asymptotic range of one power)."""
    ratio = (v[0] - v[1]) / (v[1] - v[2])
    f = lambda p: (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - ratio
    return float(brentq(f, 0.25, 8.0)) if f(0.25) * f(8.0) < 0 else math.nan


def richardson(h: tuple[float, float], v: tuple[float, float], order: float) -> float:
    """v₀ from v(h) = v₀ + C hᵖ at two sizes."""
    return v[1] + (v[1] - v[0]) * h[1] ** order / (h[0] ** order - h[1] ** order)


def azimuthal_asymmetry(points: np.ndarray, *, modes: int = 8, bands: int = 9) -> tuple[int, float, float]:
    """How far a 3D capsule is from axisymmetric: (m, amplitude, roughness) [length].

    The surface nodes ``(n, 3)`` (centred on their mean) are cut into ``bands`` adjacent slabs across
    the middle 80 % of their axial extent; in each, r(φ) of the outer sheet (nodes with r > r_max/2: a
    parachute's cup is left out) is fitted by least squares with
    r0 + r1 δz + r2 δz² + Σ_{m=1..modes} (a_m cos mφ + b_m sin mφ) (a fit, not a sum: the nodes of a
    slab are not evenly spread in φ, nor in z). Returned: the largest √(a_m² + b_m²) over the slabs with
    its m (longitudinal folds: their number and half-height), and the largest rms residual of a slab's
    fit (what no mode up to ``modes`` carries: wrinkles at the mesh scale). A 2562-node icosphere
    stretched to a spheroid gives 7e-5ℓ and 8e-4ℓ (r0(z) is not quite quadratic over a slab).
    """
    x = points - points.mean(axis=0)
    z, r, phi = x[:, 2], np.hypot(x[:, 0], x[:, 1]), np.arctan2(x[:, 1], x[:, 0])
    centres = np.linspace(z.min(), z.max(), bands + 2)[1:-1]
    best, roughness = (0, 0.0), 0.0
    for z0 in centres:
        sel = np.abs(z - z0) < 0.5 * (centres[1] - centres[0])
        sel &= r > 0.5 * r[sel].max(initial=0.0)
        if sel.sum() < 2 * modes + 6:
            continue
        dz = z[sel] - z0
        basis = np.stack([np.ones_like(dz), dz, dz**2]
                         + [f(m * phi[sel]) for m in range(1, modes + 1) for f in (np.cos, np.sin)], axis=1)
        c = np.linalg.lstsq(basis, r[sel], rcond=None)[0]
        amplitudes = np.hypot(c[3::2], c[4::2])
        m = int(np.argmax(amplitudes))
        if amplitudes[m] > best[1]:
            best = (m + 1, float(amplitudes[m]))
        roughness = max(roughness, float(np.std(r[sel] - basis @ c)))
    return best[0], best[1], roughness


def fixed_shape_crosscheck(wall_sizes: tuple[float, float, float] = (0.12, 0.1, 0.08), level: int = 4,
                           wall_half_length: float = 2.5, meridian_nodes: int = 65,
                           store: Path | str | None = None) -> Iterator[Row]:
    """The 3D fluid operator against the axisymmetric one at fixed shapes, in the thinnest films.

    Rows: the 3D operator's v_o/V at the axisymmetric steady shapes of :data:`FIXED_SHAPE_CASES` on
    three tube walls (:func:`fixed_shape_velocities`), against the axisymmetric operator's (reference);
    the order observed from the three walls and the Richardson extrapolation h → 0 of the two finest."""
    runs = RunStore(store)
    for law, a, ca in FIXED_SHAPE_CASES:
        o = runs.get(Case(law, a, ca, "circular", meridian_nodes, solver="axisymmetric"))
        meridian = Meridian(MeridianBasis(uniform_theta(meridian_nodes)), np.asarray(o.points))
        tag = f"{law.upper()} a/ℓ={a} Ca={ca}"
        values: list[float] = []
        reference = 0.0
        for h in wall_sizes:
            v3, reference = fixed_shape_velocities(law, a, ca, meridian, level=level, wall_element_size=h,
                                                   wall_half_length=wall_half_length)
            values.append(v3)
            yield row("fixed-shape", f"3D operator v_o/V, {tag}, wall {h:g}ℓ", v3, reference,
                       f"{icosphere_nodes(level)} capsule nodes, L_t = {wall_half_length:g}ℓ; "
                       f"reference: axisymmetric operator, {meridian_nodes} nodes")
        coarse, middle, fine = values
        p = observed_order(wall_sizes, (coarse, middle, fine))
        pair = (wall_sizes[1], wall_sizes[2])
        local = [math.log((a - reference) / (b - reference)) / math.log(h0 / h1)
                 for a, b, h0, h1 in zip(values, values[1:], wall_sizes, wall_sizes[1:], strict=False)]
        yield row("fixed-shape", f"observed order in the wall element size, {tag}", p, 2.0,
                   "from the three walls alone (NaN: not one power law); local orders of the error against the "
                   "reference: " + ", ".join(f"{x:.2f}" for x in local))
        yield row("fixed-shape", f"3D v_o/V extrapolated to h → 0 (order 2), {tag}",
                   richardson(pair, (middle, fine), 2.0), reference,
                   f"from walls {pair[0]:g}ℓ and {pair[1]:g}ℓ; with the observed order {p:.2f}: "
                   f"{richardson(pair, (middle, fine), p):.5f}")


def tube_ca_max(size_ratios: tuple[float, ...] = (0.9, 1.0, 1.1, 1.2), nodes: int = TUBE_CA_MAX_NODES,
                precision: float = 0.05, refine: bool = True,
                store: Path | str | None = None) -> Iterator[Row]:
    """Ca_max of NH capsules in the tube of radius ℓ by the axisymmetric solver (paper Fig. 4's tube);
    ``refine``: every steady run is checked on 2n − 1 meridian nodes (:func:`bracket_ca_max`)."""
    for a in size_ratios:
        lo, hi, outcomes = bracket_ca_max(a, "circular", nodes=nodes, guess=CA_MAX_GUESS.get(a, 0.1),
                                          precision=precision, solver="axisymmetric", refine=refine, store=store)
        yield row("tube-ca-max", f"Ca_max tube at a/ℓ={a}, bracket midpoint", 0.5 * (lo + hi), None,
                   f"[{lo:.4g}, {hi:.4g}] from runs {bracket_runs(outcomes)}, {nodes} meridian nodes"
                   f"{f' (checked on {2 * nodes - 1})' if refine else ''}, {bracket_cost(outcomes)}")


def axisymmetric_limits(nodes: tuple[int, ...] = (9, 17, 33, 65)) -> Iterator[Row]:
    """Stokes' law on the meridian (a uniform density 3μU/2a translates the sphere at U) against the
    meridian nodes, with the observed order; the rigid sphere on the tube axis under refinement of the
    meridian and of the tube (a/ℓ = 0.5, 0.7, 0.9), Haberman–Sayre as the reference at 0.5."""
    errors = []
    for n in nodes:
        b = MeridianBasis(uniform_theta(n))
        f = np.zeros((n, 2))
        f[:, 0] = 1.5
        u = capsule_self_weights(Meridian(b, sphere_nodes(b.theta, 1.0))).apply(f)
        errors.append(float(np.abs(u - [1.0, 0.0]).max()))
        yield row("axisym-limits", f"Stokes' law, largest velocity error at {n} nodes", errors[-1], None,
                   "uniform density 3μU/2a on the unit sphere, U = 1")
    order = -np.polyfit(np.log([n - 1 for n in nodes]), np.log(errors), 1)[0]
    yield row("axisym-limits", "Stokes' law, observed order in h", float(order), 4.0, "spline meridian")
    for a in (0.5, 0.7, 0.9):
        coarse = rigid_sphere_velocity(a, nodes=33)
        fine = rigid_sphere_velocity(a, nodes=65, wall=TubeWall(element_size=0.05))
        yield row("axisym-limits", f"rigid sphere v_o/V at a/ℓ={a}, 65 nodes, tube elements 0.05ℓ", fine,
                   haberman_sayre(a) if a == 0.5 else None,
                   f"33 nodes, 0.1ℓ: {coarse:.6f} (change {abs(fine - coarse):.1e}); Haberman–Sayre valid at 0.5 only")
