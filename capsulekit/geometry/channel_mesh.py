"""Closed triangulated boundary B of a truncated straight channel: wall W and end sections S1, S2.

The channel is the prism {(x, y) in the cross-section, |z| ≤ L_t}. Its boundary is built from

- the axial levels z_0 = −L_t < … < z_N = +L_t (:func:`axial_levels`: uniform near z = 0, where the
  capsule sits, then geometrically graded towards the ends, as the paper refines the wall near the
  capsule, physics.md §3);
- a triangulated cross-section whose first nodes are the perimeter polygon, counter-clockwise seen
  from +z (:func:`rectangle_section`, :func:`disk_section`).

:func:`prism_boundary` sweeps the perimeter along the levels (each quad split in two triangles, the
diagonals alternating like a checkerboard) and closes the ends with the section triangulation, the
perimeter nodes shared with the wall. Triangle labels: :data:`WALL` = 0, :data:`INLET` = 1 (S1 at
z = −L_t), :data:`OUTLET` = 2 (S2 at z = +L_t).

Orientation: every triangle normal points *out of the fluid domain* (away from the channel interior),
the orientation :class:`~capsulekit.geometry.mesh.SurfaceMesh` uses for any closed surface, so that
``mesh.volume`` (divergence theorem) is the positive prism volume. The paper's normal on W, S1, S2
points into the suspending liquid (paper §II A), i.e. it is minus the mesh normal on B.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import Delaunay

from capsulekit.errors import MeshError, ParameterError
from capsulekit.geometry.mesh import Array, IntArray, SurfaceMesh

WALL, INLET, OUTLET = 0, 1, 2

MESH_DEFAULTS = {"element_size": 0.1, "half_length": 3.0, "max_element_size": 1.0}
"""Default mesh lengths of :func:`channel_levels`, in units of the length scale ℓ: a uniform wall, 0.1 ℓ
elements over L_t = 3 ℓ, no axial grading (the refined half-length defaults to L_t, whatever L_t is).

Graded far fields (elements growing by 1.2 to ℓ beyond |z| = 2 ℓ, the default until 2026-12-14) are
wrong by far more than their near field suggests: the wall-induced velocity of a force-free P2 load on
a sphere on the axis of the tube, against the axisymmetric solver (converged to 1e-5), was 14 % low at
the pole for a/ℓ = 0.9 and 23 % for a/ℓ = 0.5 with 0.1 ℓ graded, 1.2 % and 1.7 % with 0.1 ℓ uniform
over L_t = 3 ℓ (elongated far elements spoil the whole first-kind solve, and the refinement studies
had varied only the near size). The element size 0.1 ℓ resolves the lubrication film of a confined
capsule (a/ℓ = 1.1, Ca = 0.05: 0.2 ℓ, near the paper's 1905-node wall, was 5 % low on v_o/V).
L_t = 3 ℓ: the same load's wall velocity moves by 1.4 % of itself (0.1 % of the total) from L_t = 6 ℓ
(a/ℓ = 0.5, 0.2 ℓ uniform), and the square wall over L_t = 4 ℓ (21 606 unknowns) crashed the LU
factorisation here (OpenBLAS segfault), where 3 ℓ gives about 5600 nodes (the former default's
size). Capsules longer than about 3 ℓ (NH near Ca_max) want ``wall_half_length=4`` and more memory
(docs/validation.md)."""


def _n_intervals(length: float, size: float, multiple: int = 1) -> int:
    """Smallest count n ≥ multiple, a multiple of ``multiple``, with length / n ≤ size (to 1e-12)."""
    n = int(np.ceil(length / size * (1.0 - 1e-12) / multiple)) * multiple
    return max(multiple, n)


def _symmetric_grid(half: float, n: int) -> Array:
    """n + 1 equispaced nodes on [−half, half], exactly antisymmetric (the middle one is 0 for n even)."""
    t = half * np.linspace(-1.0, 1.0, n + 1)
    return 0.5 * (t - t[::-1])


def axial_levels(
    half_length: float,
    element_size: float,
    *,
    refined_half_length: float,
    growth: float,
    max_element_size: float,
) -> Array:
    """Axial node positions z, symmetric about 0, from −L_t to +L_t.

    Spacing ≤ ``element_size`` for |z| ≤ ``refined_half_length``, then growing geometrically by
    ``growth`` per element, capped at ``max_element_size``; the graded part is stretched or shrunk
    uniformly (by less than one growth step, never beyond ``max_element_size``) so that it ends
    exactly at ±L_t. A refined (graded) part shorter than half an element is left out (merged).

    Returns
    -------
    Array
        Increasing z, shape ``(2m + 1,)``, with z[m] = 0.
    """
    L, h = float(half_length), float(element_size)
    zr = min(float(refined_half_length), L)
    if zr < 0.5 * h:  # a refined part shorter than half an element: grade from z = 0
        zr = 0.0
    if L - zr < 0.5 * h:  # a graded part shorter than half an element: uniform up to L_t
        zr = L
    n_r = _n_intervals(zr, h) if zr > 0 else 0
    z = zr * np.arange(n_r + 1) / max(n_r, 1)
    rest = L - zr
    if rest > 0:
        step = zr / n_r if n_r else h / growth
        sizes: list[float] = []
        total = 0.0
        while total < rest:
            step = min(step * growth, max_element_size)
            sizes.append(step)
            total += step
        cum = np.cumsum(sizes)
        m = len(sizes)  # shrunk to end at L_t, or one element fewer stretched: the smaller change
        if m > 1:
            stretch = rest / cum[m - 2]
            if stretch * sizes[m - 2] <= max_element_size and stretch < cum[m - 1] / rest:
                m -= 1
        z = np.concatenate([z, zr + rest * cum[:m] / cum[m - 1]])
    z[-1] = L
    return np.concatenate([-z[:0:-1], z])


def _length(name: str, value: object, *, minimum: float = 0.0, strict: bool = True) -> float:
    """``value`` as a float, or a ParameterError unless it is finite and above (or at) ``minimum``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and (v > minimum if strict else v >= minimum)):
        op = ">" if strict else ">="
        raise ParameterError(f"{name} must be a finite number {op} {minimum:g}, got {value!r}")
    return v


def channel_levels(
    length_scale: float,
    *,
    element_size: float | None = None,
    half_length: float | None = None,
    refined_half_length: float | None = None,
    growth: float = 1.2,
    max_element_size: float | None = None,
) -> tuple[float, Array]:
    """Validate a channel's mesh options and return (element size h, :func:`axial_levels`).

    ``None`` takes the default of :data:`MESH_DEFAULTS` times ``length_scale`` (element size 0.1 ℓ,
    L_t = 3 ℓ, refined half-length L_t (uniform), largest axial size ℓ but at least h). Raises
    :class:`~capsulekit.errors.ParameterError` for non-finite, non-positive sizes, a negative
    refined half-length, growth < 1 or a largest size below h.
    """
    d = {k: v * length_scale for k, v in MESH_DEFAULTS.items()}
    h = _length("element_size", d["element_size"] if element_size is None else element_size)
    L = _length("half_length", d["half_length"] if half_length is None else half_length)
    zr = _length("refined_half_length", L if refined_half_length is None  # default: uniform throughout
                 else refined_half_length, strict=False)  # fmt: skip
    g = _length("growth", growth, minimum=1.0, strict=False)
    hmax = max(d["max_element_size"], h) if max_element_size is None else max_element_size
    hmax = _length("max_element_size", hmax, minimum=h, strict=False)
    return h, axial_levels(L, h, refined_half_length=zr, growth=g, max_element_size=hmax)


def rectangle_section(
    half_depth: float, half_width: float, element_size: float
) -> tuple[Array, IntArray, int]:
    """Structured triangulation of the rectangle |x| ≤ a, |y| ≤ b (a = ``half_depth``, b = ``half_width``).

    Each side gets an even number of intervals of size ≤ ``element_size`` (the four corners are
    nodes; the even counts make the mesh symmetric under x → −x and y → −y).

    Returns
    -------
    points, triangles, n_perimeter
        Section nodes ``(p, 2)``, the first ``n_perimeter`` being the perimeter counter-clockwise from
        the corner (−a, −b); triangles ``(t, 3)`` counter-clockwise seen from +z.
    """
    nx = _n_intervals(2.0 * half_depth, element_size, 2)
    ny = _n_intervals(2.0 * half_width, element_size, 2)
    xs, ys = _symmetric_grid(half_depth, nx), _symmetric_grid(half_width, ny)
    ring = (
        [(i, 0) for i in range(nx)]
        + [(nx, j) for j in range(ny)]
        + [(i, ny) for i in range(nx, 0, -1)]
        + [(0, j) for j in range(ny, 0, -1)]
    )
    index = -np.ones((nx + 1, ny + 1), dtype=np.int64)
    for k, (ri, rj) in enumerate(ring):
        index[ri, rj] = k
    inner = index == -1
    index[inner] = len(ring) + np.arange(int(inner.sum()))
    gi, gj = np.nonzero(index >= 0)
    points = np.empty((index.size, 2))
    points[index[gi, gj]] = np.column_stack([xs[gi], ys[gj]])
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    a, b, c, d = index[i, j], index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]  # CCW cell corners
    even = ((i + j) % 2 == 0).ravel()
    a, b, c, d = (v.ravel() for v in (a, b, c, d))
    tri = np.concatenate([
        np.where(even[:, None], np.column_stack([a, b, c]), np.column_stack([a, b, d])),
        np.where(even[:, None], np.column_stack([a, c, d]), np.column_stack([b, c, d])),
    ])  # fmt: skip
    return points, tri, len(ring)


def disk_section(radius: float, element_size: float) -> tuple[Array, IntArray, int]:
    """Triangulation of the disk r ≤ R on concentric rings, by Delaunay (scipy.spatial).

    The perimeter has a multiple of 4 nodes, uniformly spaced from (R, 0) with chord ≤
    ``element_size``; inner rings at radii R m / M (M intervals of size ≤ ``element_size``), each
    with a multiple of 4 nodes, alternately offset by half a step; a node at the centre.

    Returns
    -------
    points, triangles, n_perimeter
        As :func:`rectangle_section`: perimeter first (counter-clockwise), triangles counter-clockwise
        seen from +z.
    """
    R, h = float(radius), float(element_size)
    n_p = _n_intervals(2.0 * np.pi * R, h, 4)
    n_p = max(n_p, 8)
    rings = [R * np.column_stack([np.cos(t), np.sin(t)]) for t in [2.0 * np.pi * np.arange(n_p) / n_p]]
    M = _n_intervals(R, h)
    for m in range(M - 1, 0, -1):
        r = R * m / M
        n = _n_intervals(2.0 * np.pi * r, h, 4)
        t = 2.0 * np.pi * (np.arange(n) + 0.5 * ((M - m) % 2)) / n
        rings.append(r * np.column_stack([np.cos(t), np.sin(t)]))
    rings.append(np.zeros((1, 2)))
    points = np.concatenate(rings)
    tri = Delaunay(points).simplices.astype(np.int64)
    e1, e2 = points[tri[:, 1]] - points[tri[:, 0]], points[tri[:, 2]] - points[tri[:, 0]]
    clockwise = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    tri[clockwise] = tri[clockwise][:, ::-1]
    if len(np.unique(tri)) != len(points) or len(tri) != 2 * len(points) - n_p - 2:
        raise MeshError("Delaunay triangulation of the disk section dropped nodes or the perimeter")
    return points, tri, n_p


def prism_boundary(
    section_points: Array, section_triangles: IntArray, n_perimeter: int, z: Array
) -> SurfaceMesh:
    """Closed boundary of the prism (section) × [z_0, z_N], outward normals, labelled (module docstring).

    Parameters
    ----------
    section_points
        Section nodes ``(p, 2)``; the first ``n_perimeter`` form the perimeter, counter-clockwise
        seen from +z.
    section_triangles
        Section triangles ``(t, 3)``, counter-clockwise seen from +z, whose boundary edges are the
        perimeter edges.
    n_perimeter
        Number of perimeter nodes.
    z
        Increasing axial levels ``(N + 1,)``.

    Returns
    -------
    SurfaceMesh
        Nodes: the perimeter at every level (level-major), then the inner nodes of S1, then of S2.
    """
    n_p, n_z = int(n_perimeter), len(z)
    perim, inner = section_points[:n_p], section_points[n_p:]
    n_in = len(inner)
    wall_pts = np.column_stack([np.tile(perim, (n_z, 1)), np.repeat(z, n_p)])
    ends = [np.column_stack([inner, np.full(n_in, zk)]) for zk in (z[0], z[-1])]
    points = np.concatenate([wall_pts, *ends])

    i, j = np.meshgrid(np.arange(n_z - 1), np.arange(n_p), indexing="ij")
    a, b = i * n_p + j, i * n_p + (j + 1) % n_p
    c, d = b + n_p, a + n_p  # quad a, b (level i) — c, d (level i + 1), outward counter-clockwise
    even = ((i + j) % 2 == 0).ravel()
    a, b, c, d = (v.ravel() for v in (a, b, c, d))
    wall = np.concatenate([
        np.where(even[:, None], np.column_stack([a, b, c]), np.column_stack([a, b, d])),
        np.where(even[:, None], np.column_stack([a, c, d]), np.column_stack([b, c, d])),
    ])  # fmt: skip

    def end(level: int, inner_offset: int) -> IntArray:
        glob = np.concatenate([level * n_p + np.arange(n_p), inner_offset + np.arange(n_in)])
        return glob[section_triangles]

    inlet = end(0, n_z * n_p)[:, ::-1]  # normal −e_z
    outlet = end(n_z - 1, n_z * n_p + n_in)  # normal +e_z
    triangles = np.concatenate([wall, inlet, outlet])
    labels = np.repeat([WALL, INLET, OUTLET], [len(wall), len(inlet), len(outlet)])
    return SurfaceMesh(points, triangles, labels)
