"""Membrane finite elements: P1 triangles, stretches, tensions, energy, nodal forces and load."""

from capsulekit.fem.kinematics import MembraneReference, reference_configuration
from capsulekit.fem.membrane import (
    MembraneState,
    membrane_energy,
    membrane_load,
    membrane_state,
    nodal_forces,
    stiffness_matrix,
)

__all__ = [
    "MembraneReference",
    "MembraneState",
    "membrane_energy",
    "membrane_load",
    "membrane_state",
    "nodal_forces",
    "reference_configuration",
    "stiffness_matrix",
]
