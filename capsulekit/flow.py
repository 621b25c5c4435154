"""Velocity of the membrane nodes for a given capsule shape: fem load → boundary integrals.

Nondimensional units (physics.md §1): lengths over ℓ (over a for unbounded shear), velocities over
V (over γ̇a), tensions over G_s. Then the viscosity is μ̂ = Ca, and with λ = 1 (paper eq. 9–10,
physics.md §3)

    u(x) = u∞(x) + (1/Ca) ( −S_C[q](x) + S_B[φ](x) ),    S_X[f](x) = (1/8π) ∫_X G(x, y)·f(y) dS_y,

where q is the membrane load (:func:`capsulekit.fem.membrane_load`) and φ solves the wall equation
(:mod:`capsulekit.bem.wall`). In a channel the solver integrates in the frame of the capsule
centroid: the centroid velocity v_o e_z is subtracted (paper §III C), with

    v_o = (1/V) ∮_C z (u·n) dS,

the exact rate of change of the volume centroid of an incompressible capsule, integrated exactly
for the P1 velocity on flat triangles.

Volume: the continuous velocity is divergence-free, but its discretisation is not exactly, so the
P1 capsule slowly gains or loses volume (0.3 % over γ̇t = 2 at 162 nodes, decreasing as h²). With
``volume_correction`` (default) a uniform normal velocity c n̂_i is added at every node with c
chosen so that the exact discrete volume flux Σ_T A_T n_T·ū_T vanishes; c is reported
(:meth:`CapsuleFlow.volume_flux_correction`) so that the correction stays visible and can be
checked to shrink under refinement.

Viscosity ratio. With an inner fluid λ times as viscous as the carrier (λ = 1 above), the membrane
velocity solves the second-kind equation (Pozrikidis 1992, eq. 5.3.9, with the wall; Ramanujan &
Pozrikidis 1998, eq. 2.5)

    ((1 + λ)/2) u(x) − (1 − λ) W[u](x) = u∞(x) + (1/Ca) ( −S_C[q](x) + S_B[φ_q](x) ),   x on C,

where W[u] = K_C[u] + S_B[φ_u] is the capsule's double layer (:mod:`capsulekit.bem.double_layer`)
plus the wall's answer to it (S_B[φ_u] = −K_C[u] on B keeps the wall at rest). The right-hand side is
the λ = 1 velocity; GMRES solves the equation from it (:meth:`CapsuleFlow.second_kind_solve`). The
operator's spectrum lies between min(λ, 1) and max(λ, 1) (K_C's eigenvalues are in [−1/2, 1/2]), so a
few iterations suffice. A translation, the steady state in a channel, is left unchanged by λ exactly:
K_C[U] = −U/2 on C and 0 on B (a rotation too on C; on B to the quadrature error).

Deflation (Pozrikidis 1992, §6.4). K_C's eigenvalue +1/2 belongs to the normal field n, the one mode
that changes the volume; the operator scales it by λ, so the discretisation's small volume flux would
be amplified by 1/λ (and at λ = 0 the equation is singular). W uses K_C[u] − (1/2) n ∮u·n dS / A, the
same operator on every field of zero flux — the exact velocity has none, and a rigid motion none
exactly in the discrete flux — with that mode moved to (1 + λ)/2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

from capsulekit.bem.double_layer import double_layer_operator
from capsulekit.bem.mirror import MirrorSymmetry
from capsulekit.bem.operators import single_layer_apply, single_layer_operator
from capsulekit.bem.wall import WallSolver
from capsulekit.errors import ConvergenceError
from capsulekit.fem import MembraneReference, bending_load, membrane_load
from capsulekit.geometry.channels import Channel, UndisturbedFlow
from capsulekit.geometry.mesh import Array, SurfaceMesh
from capsulekit.laws.base import MembraneLaw

SECOND_KIND_TOLERANCE = 1e-8
"""GMRES's relative residual for the viscosity-ratio equation (below the 1e-5 of the quadrature)."""
SECOND_KIND_RESTART = 30
SECOND_KIND_MAXITER = 10


def volume_flux(mesh: SurfaceMesh, u: Array) -> float:
    """dV/dt = ∮ u·n dS, exact for P1 velocities on flat triangles: Σ_T A_T n_T·(u_0 + u_1 + u_2)/3."""
    return float(np.einsum("mc,mc->", mesh._area_vectors, u[mesh.triangles].sum(axis=1)) / 6.0)


def centroid_velocity(mesh: SurfaceMesh, u: Array) -> Array:
    """d/dt of the volume centroid x_c = (1/V) ∫ x dV, (1/V) [∮ x (u·n) dS − x_c ∮ u·n dS], exact for P1
    fields on flat triangles (the second term vanishes for a volume-conserving field; without it a field
    with a flux would move the centroid by x_c × flux / V too many).

    On a triangle with hats φ_k, ∫ φ_j φ_k dS = A (1 + δ_jk)/12, so
    ∫_T x (u·n) dS = (A/12) [Σ_k x_k (u_k·n) + (Σ_k x_k)(Σ_k u_k·n)].
    """
    x = mesh.points[mesh.triangles]  # (m, 3, 3)
    un = np.einsum("mkc,mc->mk", u[mesh.triangles], mesh.triangle_normals)  # (m, 3)
    A = mesh.triangle_areas
    integral = (np.einsum("mkc,mk->mc", x, un) + x.sum(axis=1) * un.sum(axis=1)[:, None]) * (A / 12.0)[:, None]
    return (integral.sum(axis=0) - mesh.centroid * volume_flux(mesh, u)) / mesh.volume


@dataclass(frozen=True, eq=False)
class CapsuleFlow:
    """The velocity callable of a capsule in a flow: ``flow(points) -> (n, 3)``.

    Parameters
    ----------
    law
        Membrane law (its G_s sets the tension unit; use G_s = 1 for nondimensional runs).
    reference
        Stress-free configuration of the membrane.
    triangles
        Capsule connectivity, shape ``(m, 3)``.
    undisturbed
        u∞ (a channel with ℓ = 1 and V = 1, or simple shear with γ̇ = 1).
    capillary_number
        Ca = μV/G_s (channels) or μγ̇a/G_s (shear).
    wall
        Factored wall operator of the channel boundary, None for unbounded flow.
    bending_modulus
        Helfrich k_b over G_s ℓ² (over G_s a² in shear) of :mod:`capsulekit.fem.bending`; 0: the
        bending-free membrane of the paper.
    comoving
        Subtract the centroid velocity along z (the capsule frame of paper §III C).
    held
        Subtract the centroid's lateral (x, y) velocity too: the capsule is held where it is across the
        channel (:class:`~capsulekit.simulation.Simulation`'s ``hold_offset``).
    symmetry
        How the channel's two mirrors permute the capsule's nodes (:mod:`capsulekit.bem.mirror`),
        required when ``wall`` is reduced to them.
    volume_correction
        Add the uniform normal velocity that cancels the discrete volume flux (module docstring).
    spontaneous_curvature
        H₀ [1/ℓ] of the bending energy (:mod:`capsulekit.fem.bending`); 0: every sphere is free of it.
    viscosity_ratio
        λ, the inner fluid's viscosity over the carrier's (1: the paper's; module docstring, "Viscosity
        ratio").
    body_force
        Δρ g, the capsule's excess weight per unit volume [G_s/ℓ², a 3-vector]: the hydrostatic jump
        of the buoyancy-corrected pressure across the membrane adds −(Δρ g·x) n to the load
        (:meth:`load`), whose integral gives the fluid the force Δρ g V; zero (default): no gravity.
    """

    law: MembraneLaw
    reference: MembraneReference
    triangles: np.ndarray
    undisturbed: UndisturbedFlow
    capillary_number: float
    wall: WallSolver | None = None
    bending_modulus: float = 0.0
    comoving: bool = True
    held: bool = False
    volume_correction: bool = True
    symmetry: MirrorSymmetry | None = None
    body_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    spontaneous_curvature: float = 0.0
    viscosity_ratio: float = 1.0

    @property
    def viscosity(self) -> float:
        """μ̂ = Ca G_s in units where V = ℓ = 1."""
        return self.capillary_number * self.law.shear_modulus

    def mesh(self, points: Array) -> SurfaceMesh:
        return SurfaceMesh(points, self.triangles)

    def load(self, points: Array) -> Array:
        """Membrane load q (n, 3) in units of G_s/ℓ: elastic, plus bending when k_b > 0."""
        q = membrane_load(self.law, self.reference, points)
        if self.bending_modulus:
            q = q + bending_load(points, self.triangles, self.bending_modulus, self.spontaneous_curvature)
        if any(self.body_force):
            q = q + sedimentation_load(self.mesh(points), np.asarray(self.body_force, dtype=float))
        return q

    def wall_density(self, capsule: SurfaceMesh, q: Array) -> Array:
        """φ on the wall nodes with S_B[φ] = S_C[q] there (u_d = 0 on B); for a wall reduced to the
        mirror symmetries, the symmetric φ of a symmetric capsule and load."""
        if self.wall is None:
            raise ValueError("unbounded flow: there is no wall density")
        return self.wall.density(single_layer_apply(capsule, q, self.wall.targets))

    @property
    def mirrored(self) -> bool:
        """The wall is solved in the mirror-symmetric subspace (:mod:`capsulekit.bem.mirror`)."""
        return self.wall is not None and self.wall.symmetry is not None

    def symmetric_part(self, points: Array) -> Array:
        """``points`` projected onto the mirror-symmetric shapes when :attr:`mirrored` (a symmetric
        shape is unchanged; RKC's power iteration perturbs the shape in every direction), else as given."""
        return self.symmetry.symmetrise(points) if self.mirrored and self.symmetry is not None else points

    def disturbance(self, points: Array, q: Array) -> Array:
        """u_d = (1/μ)(−S_C[q] + S_B[φ]) at the membrane nodes for a load q (n, 3), lab frame. When
        :attr:`mirrored` (a symmetric shape and load), evaluated on one node of each mirror orbit of the
        capsule and carried to the others by symmetry (a quarter of the two capsule-target applies)."""
        capsule = self.mesh(points)
        symmetry = self.symmetry if self.mirrored else None
        targets = points if symmetry is None else points[symmetry.representatives]
        u = -single_layer_apply(capsule, q, None if symmetry is None else targets)
        if self.wall is not None:
            u += single_layer_apply(self.wall.mesh, self.wall_density(capsule, q), targets)
        if symmetry is not None:
            u = symmetry.expand(symmetry.restrict(u))
        return u / self.viscosity

    def lab_velocity(self, points: Array) -> Array:
        """u = u∞ + u_d at the membrane nodes, in the laboratory (channel) frame, (n, 3). When
        :attr:`mirrored`, that of the shape's symmetric part (:meth:`symmetric_part`), a symmetric field:
        the dynamics restricted to the mirror-symmetric subspace (:mod:`capsulekit.bem.mirror`)."""
        return self._lab_velocity(self.symmetric_part(points))

    def _lab_velocity(self, points: Array) -> Array:
        u = self.undisturbed.undisturbed_velocity(points) + self.disturbance(points, self.load(points))
        return u if self.viscosity_ratio == 1.0 else self.second_kind_solve(points, u)

    def double_layer_velocity(self, points: Array) -> Callable[[Array], Array]:
        """u ↦ W[u] = K_C[u] + S_B[φ_u] at the nodes, with S_B[φ_u] = −K_C[u] on B: the double layer of the
        membrane velocity u (n, 3) and the wall's answer to it (module docstring, "Viscosity ratio"), its
        operators prepared once for the shape ``points``."""
        capsule = self.mesh(points)
        on_capsule = double_layer_operator(capsule)
        normals, area = capsule.vertex_normals, capsule.area

        def deflated(u: Array) -> Array:  # K_C − (1/2) n (∮ u·n dS)/A: module docstring, "Viscosity ratio"
            return on_capsule(u) - (0.5 * volume_flux(capsule, u) / area) * normals

        if self.wall is None:
            return deflated
        wall = self.wall
        on_wall = double_layer_operator(capsule, wall.targets)
        symmetry = self.symmetry if self.mirrored else None
        targets = points if symmetry is None else points[symmetry.representatives]
        back = single_layer_operator(wall.mesh, targets)

        def apply(u: Array) -> Array:
            answer = back(wall.density(-on_wall(u)))
            if symmetry is not None:
                answer = symmetry.expand(symmetry.restrict(answer))
            return deflated(u) + answer

        return apply

    def second_kind_solve(self, points: Array, u1: Array) -> Array:
        """The membrane velocity u (n, 3) of ((1 + λ)/2) u − (1 − λ) W[u] = u1, with u1 the velocity at
        λ = 1 (:meth:`double_layer_velocity`), by GMRES from u1 to :data:`SECOND_KIND_TOLERANCE`."""
        lam = self.viscosity_ratio
        shape = u1.shape
        W = self.double_layer_velocity(points)

        def apply(v: Array) -> Array:
            v = v.reshape(shape)
            return (0.5 * (1.0 + lam) * v - (1.0 - lam) * W(v)).ravel()

        operator = LinearOperator((u1.size, u1.size), matvec=apply, dtype=float)
        u, info = gmres(operator, u1.ravel(), x0=u1.ravel(), rtol=SECOND_KIND_TOLERANCE, atol=0.0,
                        restart=SECOND_KIND_RESTART, maxiter=SECOND_KIND_MAXITER)
        if info != 0:
            raise ConvergenceError(f"the viscosity-ratio equation (λ = {lam:g}) did not converge in "
                                   f"{SECOND_KIND_MAXITER} GMRES cycles of {SECOND_KIND_RESTART}")
        return u.reshape(shape)

    def volume_flux_correction(self, mesh: SurfaceMesh, u: Array) -> float:
        """c such that u + c n̂ has zero discrete volume flux (n̂: nodal normals)."""
        return -volume_flux(mesh, u) / volume_flux(mesh, mesh.vertex_normals)

    def to_frame(self, mesh: SurfaceMesh, u: Array) -> Array:
        """Volume-corrected velocity in the integration frame (linear in u at fixed shape)."""
        u = u.copy()
        if self.volume_correction:
            u += self.volume_flux_correction(mesh, u) * mesh.vertex_normals
        if self.comoving or self.held:
            v = centroid_velocity(mesh, u)
            if self.held:
                u[:, :2] -= v[:2]
            if self.comoving:
                u[:, 2] -= v[2]
        return u

    def __call__(self, points: Array) -> Array:
        """Node velocities in the integration frame: lab velocity, volume-corrected, comoving."""
        points = self.symmetric_part(points)
        return self.to_frame(self.mesh(points), self._lab_velocity(points))


def sedimentation_load(mesh: SurfaceMesh, body_force: Array) -> Array:
    """The load of a capsule heavier than the fluid by Δρ per unit volume in gravity g, ``(n, 3)``.

    Inside, the fluid's pressure carries the extra hydrostatic gradient Δρ g; measured from the centroid
    the traction jump is (Δρ g·(x − x_c)) n, and in this module's sign (the load enters the velocity as
    −S[q]/μ) the load is q = −(Δρ g·(x − x_c)) n̂ at the nodes. ∮ (g·x) n dS = V g (divergence
    theorem), so the capsule pushes the fluid with its excess weight Δρ g V; a freely circulating drop
    of equal viscosity settles at Hadamard–Rybczynski's (4/15) Δρ g a²/μ (tested), a rigid-like capsule at
    Stokes' U_s = (2/9) Δρ g a²/μ. On the mesh the lumped sum Σ A_i n_i ⊗ x_i is V·I only to O(h²) (0.4 %
    at 642 nodes), so the gradient is taken as h = V M⁻¹ g with M = Σ A_i n_i ⊗ (x_i − x_c): the
    discrete load then carries the weight exactly. ``body_force`` = Δρ g [G_s/ℓ²]."""
    x = mesh.points - mesh.centroid
    weighted = mesh.vertex_normals * mesh.vertex_areas[:, None]
    gradient = mesh.volume * np.linalg.solve(weighted.T @ x, body_force)
    return -(x @ gradient)[:, None] * mesh.vertex_normals


def pressure_drop(flow: CapsuleFlow, points: Array) -> float:
    """Additional pressure drop ΔP = p(S1) − p(S2) due to the capsule, over μV/ℓ (paper eq. 7).

    The reciprocal theorem between the undisturbed flow (u∞, σ∞) and the disturbance, which
    vanishes on B, gives Q ΔP = ∫_C u∞·q dS (Q = V × section area; q, the load on the membrane,
    is the traction jump of the disturbance). This uses only the capsule, not the wall density:
    reading ΔP off φ on the end sections instead is polluted by the small discrete flux leak of
    the P1 wall solve, which adds an error growing linearly with L_t (tests/test_wall.py measures
    it and checks that its extrapolation to L_t = 0 agrees with this formula).
    """
    unit = flow.undisturbed
    if not isinstance(unit, Channel):
        raise TypeError("the pressure drop is defined for channels only")
    mesh = flow.mesh(points)
    q = flow.load(points)
    integral = float(np.einsum("ij,ij,i->", unit.undisturbed_velocity(points), q, mesh.vertex_areas))
    return integral / (unit.cross_section_area * unit.mean_velocity) / flow.capillary_number
