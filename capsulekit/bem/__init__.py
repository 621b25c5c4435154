"""Boundary-integral Stokes operators (capsule surface and channel wall)."""
