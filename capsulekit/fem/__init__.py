"""Membrane finite elements: P1 triangles, stretches, tensions, energy, nodal forces and load; the
optional Helfrich bending stiffness on the same mesh."""

from capsulekit.fem.bending import bending_energy, bending_forces, bending_load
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
    "bending_energy",
    "bending_forces",
    "bending_load",
    "membrane_energy",
    "membrane_load",
    "membrane_state",
    "nodal_forces",
    "reference_configuration",
    "stiffness_matrix",
]
