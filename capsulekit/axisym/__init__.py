"""Axisymmetric boundary-integral solver: a capsule on the axis of a circular tube (physics.md §1–5).

A capsule centred in a circular tube stays axisymmetric, so the Stokes equations reduce to boundary
integrals along generating curves in the meridian plane (z, r): the capsule meridian, from pole to pole,
and the tube's wall and end disks. This package shares no discretisation with the 3D solver
(:mod:`capsulekit.bem`, :mod:`capsulekit.fem`) and is orders of magnitude cheaper, so it checks it and
fills charts. Units and conventions are those of the 3D code: lengths over R = ℓ, velocities over the
mean velocity V, tensions over G_s, Ca = μV/G_s; node arrays are ``(n, 2)`` as (z, r).

Layers, each its own module:

- :mod:`~capsulekit.axisym.kernels` (NumPy reference) and :mod:`~capsulekit.axisym._numba`: the ring
  Stokeslet M_αβ from complete elliptic integrals (Pozrikidis 1992, §2.4);
- :mod:`~capsulekit.axisym.quadrature`: Gauss–Legendre and Gauss–log rules;
- :mod:`~capsulekit.axisym.meridian`: the meridian as periodic cubic splines of the material parameter;
- :mod:`~capsulekit.axisym.operators`, :mod:`~capsulekit.axisym.capsule_layer`,
  :mod:`~capsulekit.axisym.wall`: single layers with near-singular refinement and singularity
  subtraction; the tube with its LU-factored matrix;
- :mod:`~capsulekit.axisym.membrane`, :mod:`~capsulekit.axisym.wrinkling`: stretches, tensions and the load
  for any registered law, with the tension-field treatment of compression;
- :mod:`~capsulekit.axisym.flow`, :mod:`~capsulekit.axisym.solver`: node velocities and time steps to the
  steady state, and :class:`~capsulekit.axisym.solver.AxisymmetricSolver`, the solver behind
  :class:`capsulekit.Simulation`; :mod:`~capsulekit.axisym.observables`, :mod:`~capsulekit.axisym.rigid`:
  the summary observables and the rigid-sphere limit; :mod:`~capsulekit.axisym.surface`: the revolved
  surface and snapshots for the outputs (VTK, rerun, figures).

Examples
--------
>>> import capsulekit as ck
>>> from capsulekit import axisym
>>> result = axisym.run_axisymmetric(ck.get_law("nh"), 0.9, 0.05)  # doctest: +SKIP
>>> s = result.summary()  # doctest: +SKIP
>>> s["steady"], round(s["vo_over_V"], 3), round(s["L"], 3)  # about 4 s  # doctest: +SKIP
(True, 1.228, 1.902)
"""

from capsulekit.axisym.flow import AxisymmetricFlow, poiseuille
from capsulekit.axisym.kernels import ring_log_coefficient, ring_stokeslet
from capsulekit.axisym.membrane import AxisymmetricMembraneState, membrane_load, membrane_state
from capsulekit.axisym.meridian import Meridian, MeridianBasis, sphere_nodes, uniform_theta
from capsulekit.axisym.observables import profile, profile_observables
from capsulekit.axisym.rigid import rigid_sphere_velocity
from capsulekit.axisym.solver import (
    DEFAULT_NODES,
    AxisymmetricResult,
    AxisymmetricRKC,
    AxisymmetricSolver,
    initial_meridian,
    run_axisymmetric,
)
from capsulekit.axisym.surface import axisymmetric_snapshot, revolve
from capsulekit.axisym.wall import TubeWall
from capsulekit.axisym.wrinkling import relaxed_tensions

__all__ = [
    "DEFAULT_NODES",
    "AxisymmetricFlow",
    "AxisymmetricMembraneState",
    "AxisymmetricRKC",
    "AxisymmetricResult",
    "AxisymmetricSolver",
    "Meridian",
    "MeridianBasis",
    "TubeWall",
    "axisymmetric_snapshot",
    "initial_meridian",
    "membrane_load",
    "membrane_state",
    "poiseuille",
    "profile",
    "profile_observables",
    "relaxed_tensions",
    "revolve",
    "rigid_sphere_velocity",
    "ring_log_coefficient",
    "ring_stokeslet",
    "run_axisymmetric",
    "sphere_nodes",
    "uniform_theta",
]
