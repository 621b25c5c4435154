"""Membrane finite elements: P1 triangles, stretches, tensions, energy and nodal forces."""
