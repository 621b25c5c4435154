"""Analytic limits and convergence of the 3D solver (``capsulekit validate``: stokes-drag, wall-length,
wall-noslip, shear, rigid-tube, confined-convergence).

Each case yields :mod:`~capsulekit.verification.rows`; fast, coarse versions of the same checks run
in ``make test``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from capsulekit.bem.kernels import stokeslet_sum
from capsulekit.bem.operators import single_layer_apply
from capsulekit.bem.wall import wall_solver
from capsulekit.dynamics import StopCriteria
from capsulekit.geometry.channels import CircularChannel, SimpleShear, SquareChannel
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.shapes import icosphere
from capsulekit.laws.neo_hookean import NeoHookean
from capsulekit.simulation import SHEAR_CRITERIA, Simulation
from capsulekit.verification.rows import Row, row


def stokes_drag(levels: tuple[int, ...] = (1, 2, 3, 4, 5)) -> Iterator[Row]:
    """Uniform density on a sphere: (1/8πμ) ∫ G dS = (2a/3μ) I at every surface point (Stokes drag)."""
    errors, sizes = [], []
    for level in levels:
        mesh = icosphere(level)
        u = single_layer_apply(mesh, np.tile([0.0, 0.0, 1.0], (mesh.n_points, 1)))
        err = float(np.abs(1.5 * u - [0.0, 0.0, 1.0]).max())
        errors.append(err)
        sizes.append(float(mesh.edge_lengths.mean()))
        yield row("stokes-drag", f"max |u/U - 1|, {mesh.n_points} nodes", err, None, f"h = {sizes[-1]:.4f} a")
    rate = float(np.polyfit(np.log(sizes), np.log(errors), 1)[0])
    yield row("stokes-drag", "convergence rate", rate, 2.0, "expected O(h²): inscribed P1 sphere")


_PAIR = np.array([[0.0, 0.2, -0.25], [0.1, -0.1, 0.25]])
_FORCE = np.array([[0.3, -0.2, 1.0], [-0.3, 0.2, -1.0]])


def _pair_disturbance(mesh, x):
    solver = wall_solver(mesh, use_cache=False)
    pair = lambda p: stokeslet_sum(p, _PAIR, _FORCE) / (8 * np.pi)
    phi = solver.density(pair(mesh.points))
    return pair(x) - single_layer_apply(mesh, phi, x)


def wall_length(half_lengths: tuple[float, ...] = (1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0),
                element_size: float = 0.25) -> Iterator[Row]:
    """Force-free point-force pair in the square duct: the velocity at probes near the pair against
    the truncation length L_t; the reference is the longest duct."""
    probes = np.array([[0.0, 0.0, 0.0], [0.4, 0.3, 0.5], [-0.5, 0.5, -0.8]])
    values = {L: _pair_disturbance(SquareChannel().boundary_mesh(element_size=element_size, half_length=L), probes)
              for L in half_lengths}
    ref = values[half_lengths[-1]]
    scale = float(np.abs(ref).max())
    for L in half_lengths[:-1]:
        yield row("wall-length", f"max |u(L_t={L:g}) - u(L_t={half_lengths[-1]:g})| / |u|",
                  float(np.abs(values[L] - ref).max()) / scale, None, f"element size {element_size} ℓ")


def wall_noslip(element_sizes: tuple[float, ...] = (0.4, 0.3, 0.2, 0.15)) -> Iterator[Row]:
    """The same pair: total velocity on the wall between the nodes (triangle centroids, |z| < ℓ)."""
    for h in element_sizes:
        mesh = SquareChannel().boundary_mesh(element_size=h, half_length=4.0)
        c = mesh.triangle_centroids[(mesh.labels == 0) & (np.abs(mesh.triangle_centroids[:, 2]) < 1.0)]
        scale = float(np.abs(stokeslet_sum(c, _PAIR, _FORCE) / (8 * np.pi)).max())
        yield row("wall-noslip", f"max |u| on the wall / |u_pair|, h = {h} ℓ",
                  float(np.abs(_pair_disturbance(mesh, c)).max()) / scale, None, f"{mesh.n_points} wall nodes")


def _run(sim: Simulation, start: SurfaceMesh | None = None) -> tuple[dict, SurfaceMesh]:
    """Summary (with the wall time of the whole run, wall assembly included) and final shape."""
    t0 = time.perf_counter()
    result = sim.run(start=start)
    summary = result.summary()
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary, result.mesh


def shear(capillary_numbers: tuple[float, ...] = (0.0375, 0.075, 0.15, 0.3, 0.6),
          nodes: tuple[int, ...] = (642, 2562), max_time: float = 30.0,
          averaging: float = 10.0) -> Iterator[Row]:
    """NH capsule, λ = 1, unbounded simple shear: steady D12 and inclination against the
    small-deformation limit D12 = (25/12) Ca, 45° (Barthès-Biesel & Rallison 1981).

    A run that does not settle by ``max_time`` (γ̇t) reports the mean of D12 and of the angle over
    the last ``averaging`` and their standard deviation in the note: at small Ca most of the
    membrane carries a negative minor tension and, without bending stiffness, wrinkles (Lac et
    al. 2004, J. Fluid Mech. 516), so the shape keeps fluctuating about a mean.
    """
    for ca in capillary_numbers:
        results = {}
        for n in nodes:
            sim = Simulation(law=NeoHookean(), flow=SimpleShear(), size_ratio=1.0, capillary_number=ca, nodes=n,
                             criteria=replace(SHEAR_CRITERIA, max_time=max_time))
            t0 = time.perf_counter()
            result = sim.run()
            s = result.summary()
            s["wall_time_s"] = time.perf_counter() - t0
            note = f"{n} nodes, steady={s['steady']}, t={s['time']:.2f}, {s['wall_time_s']:.0f} s"
            if not s["steady"]:
                h = result.run.history
                last = np.asarray(h.time) >= h.time[-1] - averaging
                d12, angle = np.asarray(h.deformation)[last], np.asarray(h.angle_deg)[last]
                s["D12"], s["angle_deg"] = float(d12.mean()), float(angle.mean())
                note += (f"; mean over the last {averaging:g}: D12 std {d12.std():.1e}, "
                         f"angle std {angle.std():.2f} deg")
            results[n] = s
            yield row("shear", f"D12 at Ca={ca}", s["D12"], 25 / 12 * ca, note)
            yield row("shear", f"angle (deg) at Ca={ca}", s["angle_deg"], 45.0, note)
        if len(nodes) > 1:
            a, b = results[nodes[0]], results[nodes[-1]]
            yield row("shear", f"D12 change {nodes[0]} -> {nodes[-1]} nodes at Ca={ca}",
                      abs(b["D12"] - a["D12"]) / b["D12"], None, "relative")
            yield row("shear", f"angle change (deg) {nodes[0]} -> {nodes[-1]} nodes at Ca={ca}",
                      b["angle_deg"] - a["angle_deg"], None, "difference")


def haberman_sayre(size_ratio: float) -> float:
    """Rigid sphere on the axis of a tube, v/V (Haberman & Sayre 1958, reflections; ~1 % for a/R ≤ 0.7).

    v/U_c = (1 − (2/3)λ² − 0.20217 λ⁵)/(1 − 0.75857 λ⁵), U_c = 2V, λ = a/R.
    """
    lam = size_ratio
    return 2.0 * (1 - 2 / 3 * lam**2 - 0.20217 * lam**5) / (1 - 0.75857 * lam**5)


def rigid_tube(size_ratios: tuple[float, ...] = (0.5, 0.7, 0.9), nodes: int = 642,
               capillary_number: float = 0.002) -> Iterator[Row]:
    """A capsule at very small Ca in a circular tube moves like a rigid sphere."""
    for a in size_ratios:
        sim = Simulation(law=NeoHookean(), flow=CircularChannel(), size_ratio=a, capillary_number=capillary_number,
                         nodes=nodes, criteria=StopCriteria(max_time=5.0))
        s = _run(sim)[0]
        yield row("rigid-tube", f"v_o/V at a/ℓ={a}", s["vo_over_V"], haberman_sayre(a),
                  f"Haberman-Sayre reference; {nodes} nodes, steady={s['steady']}, {s['wall_time_s']:.0f} s")


def confined_convergence(nodes: tuple[int, ...] = (642, 2562, 10242)) -> Iterator[Row]:
    """Square channel, NH, a/ℓ = 1.1, Ca = 0.05: L/ℓ, L_p/ℓ, v_o/V against resolution.

    Every level but 10242 starts from the same-volume spheroid; 10242 continues from the refined
    steady state of the level below (``SurfaceMesh.refined``; from the spheroid it would need ~1 h).
    Errors are against the finest level; the default resolution is the coarsest under 1 % on all
    three observables.
    """
    results: dict[int, dict] = {}
    previous: SurfaceMesh | None = None
    for n in nodes:
        sim = Simulation(law=NeoHookean(), flow=SquareChannel(), size_ratio=1.1, capillary_number=0.05, nodes=n)
        start = previous.refined() if n == 10242 and previous is not None and 4 * previous.n_points - 6 == n else None
        results[n], previous = _run(sim, start)
        s = results[n]
        how = "refined from the level below" if start is not None else "from the spheroid"
        for key in ("L", "Lp", "vo_over_V"):
            yield row("confined-convergence", f"{key} at {n} nodes", s[key], None,
                      f"steady={s['steady']} at t={s['time']:.2f}, {how}, {s['wall_time_s']:.0f} s")
    finest = results[nodes[-1]]
    for n in nodes[:-1]:
        for key in ("L", "Lp", "vo_over_V"):
            yield row("confined-convergence", f"{key} error at {n} nodes vs {nodes[-1]}",
                      abs(results[n][key] - finest[key]) / finest[key], None, "relative")
