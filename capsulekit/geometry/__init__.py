"""Geometry: surface meshes, capsule shapes, channels and their undisturbed flows."""
