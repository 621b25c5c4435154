"""capsulekit: mechanics of elastic microcapsules flowing through microfluidic channels.

Users write ``import capsulekit as ck``. Conventions (axes, scales, units) are those of
``shared/design/physics.md``: channel axis z, width along y, lengths over ℓ, velocities over the mean
velocity V, tensions over G_s.
"""

from importlib.metadata import PackageNotFoundError, version

from capsulekit.dynamics import AdaptiveRK23, FixedStepEuler, Solver, StopCriteria
from capsulekit.errors import CapsulekitError, ConvergenceError, MeshError, ParameterError
from capsulekit.geometry.channels import (
    Channel,
    CircularChannel,
    RectangularChannel,
    SimpleShear,
    SquareChannel,
    UndisturbedFlow,
)
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.geometry.shapes import geodesic_sphere, icosphere, icosphere_level, sphere_of_nodes
from capsulekit.laws import MembraneLaw, NeoHookean, Skalak
from capsulekit.laws.registry import available_laws, get_law
from capsulekit.simulation import Simulation, SimulationResult

try:
    __version__ = version("capsulekit")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "AdaptiveRK23",
    "CapsulekitError",
    "Channel",
    "CircularChannel",
    "ConvergenceError",
    "FixedStepEuler",
    "MembraneLaw",
    "MeshError",
    "NeoHookean",
    "ParameterError",
    "RectangularChannel",
    "SimpleShear",
    "Simulation",
    "SimulationResult",
    "Skalak",
    "Solver",
    "SquareChannel",
    "StopCriteria",
    "SurfaceMesh",
    "UndisturbedFlow",
    "__version__",
    "available_laws",
    "geodesic_sphere",
    "get_law",
    "icosphere",
    "icosphere_level",
    "sphere_of_nodes",
]
