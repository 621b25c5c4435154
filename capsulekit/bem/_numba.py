"""Numba backend of the Stokes kernels and of the single-layer assembly loops.

Every public function here has the signature of its NumPy reference (``capsulekit.bem.kernels``
for the kernels, the ``_numpy_*`` functions of ``capsulekit.bem._numpy`` for the assembly
loops: ``point_forces``, ``far_matrix``, ``pair_moments``, ``polar_moments``, ``ball_pairs``,
``classify``, ``corrections``, ``apply_corrections``) and is tested against it. The wrappers only
normalise the arrays; the jitted loops run in parallel over targets, pairs or balls, which own
their rows of the output, so there are no races (``point_forces`` and ``apply_corrections``,
which sum into shared rows, are serial).
Compiled code is cached on disk (``cache=True``). Conventions as in ``kernels``: ``G = 0`` for
coincident points (within the exclusion radius), no ``1/8πμ`` factor (Pozrikidis 1992, eq. 2.2.8;
physics.md §3).

Speed. The loops over sources and over quadrature nodes are compiled with the LLVM flags
``contract, reassoc, nsz, arcp`` (fused multiply-add and reordered sums, so that they vectorise;
no ``nnan``/``ninf``/``afn``: square roots, divisions and ``exp`` stay IEEE, and the ``inf`` of a
coincident point is selected away, never multiplied), with branch-free kernels, sources stored
component-major and the per-pair sums in scalars. Results then differ from the NumPy reference in
the last digits (``1e−15`` relative, more only where the terms of a rule cancel), which the tests
bound.

One file on purpose (over the ~400-line guideline): numba decides whether a cached function is
stale from the source of its own module only, so per-pair helpers in another module could be
edited while the cached loops that inline them keep running the old code, silently.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

from capsulekit._typing import Array

_BETA_MIN = 1e-12  # as in quadrature.polar_sinh_rule
POLAR, GAUSS = 3, 4  # pair kinds of classify (0, 1, 2: Duffy with the target at that vertex)
_FAST = {"contract", "reassoc", "nsz", "arcp"}  # see the module docstring


def _f64(a: ArrayLike) -> Array:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


def _i64(a: ArrayLike) -> NDArray[np.int64]:
    return np.ascontiguousarray(np.asarray(a, dtype=np.int64))


# --------------------------------------------------------------------- per-pair building blocks
# Per-pair code works on tuples of scalars (X: the target, V: the nine vertex coordinates, the
# 18 moment sums: three hats times the six components xx, yy, zz, xy, xz, yz of G).
@njit(cache=True, inline="always")
def _g6x(rx, ry, rz, r2min):
    """As :func:`_g6`, zeros for ``|r|² ≤ r2min``."""
    r2 = rx * rx + ry * ry + rz * rz
    if r2 <= r2min:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / math.sqrt(r2)
    inv3 = inv * inv * inv
    return (inv + rx * rx * inv3, inv + ry * ry * inv3, inv + rz * rz * inv3,
            rx * ry * inv3, rx * rz * inv3, ry * rz * inv3)  # fmt: skip


@njit(cache=True, inline="always")
def _g6(rx, ry, rz):
    """The six independent components (xx, yy, zz, xy, xz, yz) of G(r); zeros at r = 0."""
    return _g6x(rx, ry, rz, 0.0)


@njit(cache=True, inline="always")
def _zero18():
    z = 0.0
    return (z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z, z)


@njit(cache=True, inline="always")
def _accumulate(a, c0, c1, c2, g):
    """``a[6k + c] += c_k g_c``: the moments of the three hats, (xx, yy, zz, xy, xz, yz) each."""
    return (a[0] + c0 * g[0], a[1] + c0 * g[1], a[2] + c0 * g[2],
            a[3] + c0 * g[3], a[4] + c0 * g[4], a[5] + c0 * g[5],
            a[6] + c1 * g[0], a[7] + c1 * g[1], a[8] + c1 * g[2],
            a[9] + c1 * g[3], a[10] + c1 * g[4], a[11] + c1 * g[5],
            a[12] + c2 * g[0], a[13] + c2 * g[1], a[14] + c2 * g[2],
            a[15] + c2 * g[3], a[16] + c2 * g[4], a[17] + c2 * g[5])  # fmt: skip


@njit(cache=True, inline="always")
def _store(M, p, a, scale, b):
    """``M[p] = scale · a − b`` expanded to the symmetric (3, 3, 3) moments of pair p."""
    for k in range(3):
        o = 6 * k
        M[p, k, 0, 0] = scale * a[o] - b[o]
        M[p, k, 1, 1] = scale * a[o + 1] - b[o + 1]
        M[p, k, 2, 2] = scale * a[o + 2] - b[o + 2]
        M[p, k, 0, 1] = M[p, k, 1, 0] = scale * a[o + 3] - b[o + 3]
        M[p, k, 0, 2] = M[p, k, 2, 0] = scale * a[o + 4] - b[o + 4]
        M[p, k, 1, 2] = M[p, k, 2, 1] = scale * a[o + 5] - b[o + 5]


@njit(cache=True, inline="always")
def _target(x, i):
    return x[i, 0], x[i, 1], x[i, 2]


@njit(cache=True, inline="always")
def _mesh_vertices(points, tri, e):
    a, b, c = tri[e, 0], tri[e, 1], tri[e, 2]
    return (points[a, 0], points[a, 1], points[a, 2], points[b, 0], points[b, 1], points[b, 2],
            points[c, 0], points[c, 1], points[c, 2])  # fmt: skip


@njit(cache=True, inline="always")
def _pair_vertices(v, p):
    return (v[p, 0, 0], v[p, 0, 1], v[p, 0, 2], v[p, 1, 0], v[p, 1, 1], v[p, 1, 2],
            v[p, 2, 0], v[p, 2, 1], v[p, 2, 2])  # fmt: skip


@njit(cache=True, inline="always")
def _vertex(V, k):
    return V[3 * k], V[3 * k + 1], V[3 * k + 2]


@njit(cache=True, inline="always")
def _two_area(V):
    e1x, e1y, e1z = V[3] - V[0], V[4] - V[1], V[5] - V[2]
    e2x, e2y, e2z = V[6] - V[0], V[7] - V[1], V[8] - V[2]
    nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    return math.sqrt(nx * nx + ny * ny + nz * nz)


@njit(cache=True)
def _nearest_point(X, V):
    """Barycentric coordinates (3-tuple) of the point of the triangle nearest to ``X``.

    The projection of ``X`` on the plane when it lies inside the triangle, else the point of the
    boundary nearest to the projection (as ``quadrature.closest_point_barycentric``).
    """
    e1x, e1y, e1z = V[3] - V[0], V[4] - V[1], V[5] - V[2]
    e2x, e2y, e2z = V[6] - V[0], V[7] - V[1], V[8] - V[2]
    nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    nn = nx * nx + ny * ny + nz * nz
    rx, ry, rz = X[0] - V[0], X[1] - V[1], X[2] - V[2]
    d = (rx * nx + ry * ny + rz * nz) / nn
    rx, ry, rz = rx - d * nx, ry - d * ny, rz - d * nz  # projection on the plane, from vertex 0
    # λ1 = ((r × e2)·n)/|n|², λ2 = ((e1 × r)·n)/|n|²
    l1 = ((ry * e2z - rz * e2y) * nx + (rz * e2x - rx * e2z) * ny + (rx * e2y - ry * e2x) * nz) / nn
    l2 = ((e1y * rz - e1z * ry) * nx + (e1z * rx - e1x * rz) * ny + (e1x * ry - e1y * rx) * nz) / nn
    l0 = 1.0 - l1 - l2
    if l0 >= 0.0 and l1 >= 0.0 and l2 >= 0.0:
        return l0, l1, l2
    px, py, pz = V[0] + rx, V[1] + ry, V[2] + rz
    best, b0, b1, b2 = np.inf, 0.0, 0.0, 0.0
    for k in range(3):
        j = (k + 1) % 3
        ax, ay, az = _vertex(V, k)
        bx, by, bz = _vertex(V, j)
        abx, aby, abz = bx - ax, by - ay, bz - az
        apx, apy, apz = px - ax, py - ay, pz - az
        t = min(max((apx * abx + apy * aby + apz * abz) / (abx * abx + aby * aby + abz * abz), 0.0), 1.0)
        dx, dy, dz = apx - t * abx, apy - t * aby, apz - t * abz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist < best:
            best = dist
            b0 = (1.0 - t) if k == 0 else (t if j == 0 else 0.0)
            b1 = (1.0 - t) if k == 1 else (t if j == 1 else 0.0)
            b2 = (1.0 - t) if k == 2 else (t if j == 2 else 0.0)
    return b0, b1, b2


@njit(cache=True)
def _distance(X, V):
    l0, l1, l2 = _nearest_point(X, V)
    dx = X[0] - (l0 * V[0] + l1 * V[3] + l2 * V[6])
    dy = X[1] - (l0 * V[1] + l1 * V[4] + l2 * V[7])
    dz = X[2] - (l0 * V[2] + l1 * V[5] + l2 * V[8])
    return math.sqrt(dx * dx + dy * dy + dz * dz)


# The loops over quadrature points below accumulate into 18 scalars (not a tuple) and evaluate G
# without a branch: compiled with _FAST they vectorise over the points (3x faster than a tuple).
@njit(cache=True, inline="always", fastmath=_FAST)
def _rule_pair(X, V, xi_, eta_, w_):
    """``Σ_q w_q φ_k G(X − y_q)`` (18-tuple) for the rule ``(ξ, η, w)`` (SoA); times 2A by the caller."""
    e1x, e1y, e1z = V[3] - V[0], V[4] - V[1], V[5] - V[2]
    e2x, e2y, e2z = V[6] - V[0], V[7] - V[1], V[8] - V[2]
    dx, dy, dz = X[0] - V[0], X[1] - V[1], X[2] - V[2]  # x − y = d − ξ e1 − η e2
    a0 = a1 = a2 = a3 = a4 = a5 = b0 = b1 = b2 = b3 = b4 = b5 = c0 = c1 = c2 = c3 = c4 = c5 = 0.0
    for q in range(w_.shape[0]):
        xi, eta, w = xi_[q], eta_[q], w_[q]
        rx, ry, rz = dx - xi * e1x - eta * e2x, dy - xi * e1y - eta * e2y, dz - xi * e1z - eta * e2z
        r2 = rx * rx + ry * ry + rz * rz
        inv = 1.0 / math.sqrt(r2) if r2 > 0.0 else 0.0
        inv3 = inv * inv * inv
        gxx, gyy, gzz = inv + rx * rx * inv3, inv + ry * ry * inv3, inv + rz * rz * inv3
        gxy, gxz, gyz = rx * ry * inv3, rx * rz * inv3, ry * rz * inv3
        h0, h1, h2 = w * (1.0 - xi - eta), w * xi, w * eta
        a0 += h0 * gxx; a1 += h0 * gyy; a2 += h0 * gzz; a3 += h0 * gxy; a4 += h0 * gxz; a5 += h0 * gyz  # fmt: skip
        b0 += h1 * gxx; b1 += h1 * gyy; b2 += h1 * gzz; b3 += h1 * gxy; b4 += h1 * gxz; b5 += h1 * gyz  # fmt: skip
        c0 += h2 * gxx; c1 += h2 * gyy; c2 += h2 * gzz; c3 += h2 * gxy; c4 += h2 * gxz; c5 += h2 * gyz  # fmt: skip
    return (a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5, c0, c1, c2, c3, c4, c5)


@njit(cache=True, fastmath=_FAST)
def _polar_pair(X, V, us, ws, ut, wt):
    """The polar sinh rule of ``quadrature.polar_sinh_rule``, summed (18-tuple; times 2A: by the caller)."""
    two_area = _two_area(V)
    lq = _nearest_point(X, V)
    qx = lq[0] * V[0] + lq[1] * V[3] + lq[2] * V[6]
    qy = lq[0] * V[1] + lq[1] * V[4] + lq[2] * V[7]
    qz = lq[0] * V[2] + lq[1] * V[5] + lq[2] * V[8]
    dqx, dqy, dqz = X[0] - qx, X[1] - qy, X[2] - qz
    D = math.sqrt(dqx * dqx + dqy * dqy + dqz * dqz)
    a0 = a1 = a2 = a3 = a4 = a5 = b0 = b1 = b2 = b3 = b4 = b5 = c0 = c1 = c2 = c3 = c4 = c5 = 0.0
    for k in range(3):
        sub = lq[(k + 2) % 3]  # area of (q, x_k, x_k+1) over the area of the triangle
        if sub <= 0.0:
            continue
        kk = (k + 1) % 3
        ax, ay, az = _vertex(V, k)
        bx, by, bz = _vertex(V, kk)
        abx, aby, abz = bx - ax, by - ay, bz - az
        L = math.sqrt(abx * abx + aby * aby + abz * abz)
        h_e = sub * two_area / L
        t0 = ((qx - ax) * abx + (qy - ay) * aby + (qz - az) * abz) / (L * L)
        tau = t0 if 0.0 < t0 < 1.0 else 0.5
        # barycentric coordinates 1 and 2 of the edge point (1 − t) x_k + t x_k+1: e + t d
        e1 = 1.0 if k == 1 else 0.0
        e2 = 1.0 if k == 2 else 0.0
        d1 = (1.0 if kk == 1 else 0.0) - e1
        d2 = (1.0 if kk == 2 else 0.0) - e2
        for piece in range(2):
            ta = 0.0 if piece == 0 else tau
            span = tau if piece == 0 else 1.0 - tau
            tf = (t0 - ta) / span
            eps = max(math.sqrt(h_e * h_e + D * D) / (span * L), 1e-15)
            lo, hi = math.asinh(-tf / eps), math.asinh((1.0 - tf) / eps)
            for j in range(wt.shape[0]):
                xi = lo + (hi - lo) * (ut[j] + 1.0) / 2.0
                t = ta + span * (tf + eps * math.sinh(xi))
                dt = span * eps * math.cosh(xi) * (hi - lo) / 2.0 * wt[j]
                wx, wy, wz = ax - qx + t * abx, ay - qy + t * aby, az - qz + t * abz
                beta = D / max(math.sqrt(wx * wx + wy * wy + wz * wz), 1e-300)
                # s = β sinh(ζ), ζ = u ζ_max (u ∈ [0, 1]), or s = u on the triangle (β ≤ β_min)
                sinh_map = beta > _BETA_MIN
                zmax = math.asinh(1.0 / beta) if sinh_map else 0.0
                m1, m2 = e1 + t * d1, e2 + t * d2
                cw = sub * dt
                for i in range(ws.shape[0]):
                    u = (us[i] + 1.0) / 2.0
                    ez = math.exp(zmax * u)  # sinh and cosh from one exp
                    s = beta * 0.5 * (ez - 1.0 / ez) if sinh_map else u
                    ds = beta * 0.5 * (ez + 1.0 / ez) * zmax / 2.0 * ws[i] if sinh_map else ws[i] / 2.0
                    # y = (1 − s) q + s [(1 − t) x_k + t x_k+1] = q + s w
                    l1 = (1.0 - s) * lq[1] + s * m1
                    l2 = (1.0 - s) * lq[2] + s * m2
                    rx, ry, rz = dqx - s * wx, dqy - s * wy, dqz - s * wz
                    r2 = rx * rx + ry * ry + rz * rz
                    inv = 1.0 / math.sqrt(r2) if r2 > 0.0 else 0.0
                    inv3 = inv * inv * inv
                    gxx, gyy, gzz = inv + rx * rx * inv3, inv + ry * ry * inv3, inv + rz * rz * inv3
                    gxy, gxz, gyz = rx * ry * inv3, rx * rz * inv3, ry * rz * inv3
                    w = cw * s * ds
                    h0, h1, h2 = w * (1.0 - l1 - l2), w * l1, w * l2
                    a0 += h0 * gxx; a1 += h0 * gyy; a2 += h0 * gzz; a3 += h0 * gxy; a4 += h0 * gxz; a5 += h0 * gyz  # fmt: skip
                    b0 += h1 * gxx; b1 += h1 * gyy; b2 += h1 * gzz; b3 += h1 * gxy; b4 += h1 * gxz; b5 += h1 * gyz  # fmt: skip
                    c0 += h2 * gxx; c1 += h2 * gyy; c2 += h2 * gzz; c3 += h2 * gxy; c4 += h2 * gxz; c5 += h2 * gyz  # fmt: skip
    return (a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5, c0, c1, c2, c3, c4, c5)


@njit(cache=True)
def _surface_pair(X, e, y, index, W, r2min):
    """What the surface rule gives the pair: Σ_q W_eqk G(X − y_s(e,q)), points within √r2min out."""
    a = _zero18()
    for q in range(index.shape[1]):
        s = index[e, q]
        g = _g6x(X[0] - y[s, 0], X[1] - y[s, 1], X[2] - y[s, 2], r2min)
        a = _accumulate(a, W[e, q, 0], W[e, q, 1], W[e, q, 2], g)
    return a


# ----------------------------------------------------------------------------------- kernels
@njit(parallel=True, cache=True)
def _stokeslet(x, y, r2min):
    out = np.zeros((x.shape[0], y.shape[0], 3, 3))
    for i in prange(x.shape[0]):
        for j in range(y.shape[0]):
            gxx, gyy, gzz, gxy, gxz, gyz = _g6x(
                x[i, 0] - y[j, 0], x[i, 1] - y[j, 1], x[i, 2] - y[j, 2], r2min
            )
            out[i, j, 0, 0], out[i, j, 1, 1], out[i, j, 2, 2] = gxx, gyy, gzz
            out[i, j, 0, 1] = out[i, j, 1, 0] = gxy
            out[i, j, 0, 2] = out[i, j, 2, 0] = gxz
            out[i, j, 1, 2] = out[i, j, 2, 1] = gyz
    return out


@njit(parallel=True, cache=True, fastmath=_FAST)
def _stokeslet_sum(x, ys, fs, r2min):
    """``ys``, ``fs``: component-major ``(3, m)``; branch-free inner loop (it vectorises)."""
    n, m = x.shape[0], ys.shape[1]
    out = np.zeros((n, 3))
    for i in prange(n):
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        ux = uy = uz = 0.0
        for j in range(m):
            rx, ry, rz = x0 - ys[0, j], x1 - ys[1, j], x2 - ys[2, j]
            r2 = rx * rx + ry * ry + rz * rz
            inv = 1.0 / math.sqrt(r2) if r2 > r2min else 0.0
            fx, fy, fz = fs[0, j], fs[1, j], fs[2, j]
            c = (rx * fx + ry * fy + rz * fz) * inv * inv * inv
            ux += inv * fx + c * rx
            uy += inv * fy + c * ry
            uz += inv * fz + c * rz
        out[i, 0], out[i, 1], out[i, 2] = ux, uy, uz
    return out


def stokeslet(x: ArrayLike, y: ArrayLike, exclusion_radius: float = 0.0) -> Array:
    """Numba version of :func:`capsulekit.bem.kernels.stokeslet`: (n, 3), (m, 3) -> (n, m, 3, 3)."""
    return _stokeslet(np.atleast_2d(_f64(x)), np.atleast_2d(_f64(y)), float(exclusion_radius) ** 2)


def stokeslet_sum(
    targets: ArrayLike, sources: ArrayLike, forces: ArrayLike, exclusion_radius: float = 0.0
) -> Array:
    """Numba version of :func:`capsulekit.bem.kernels.stokeslet_sum`: -> (n, 3)."""
    ys = np.ascontiguousarray(np.atleast_2d(_f64(sources)).T)
    fs = np.ascontiguousarray(np.atleast_2d(_f64(forces)).T)
    return _stokeslet_sum(np.atleast_2d(_f64(targets)), ys, fs, float(exclusion_radius) ** 2)


@njit(parallel=True, cache=True, fastmath=_FAST)
def _stresslet_sum(x, ys, us, ns, u0, r2min):
    """``ys``, ``us``, ``ns``: component-major ``(3, m)``; branch-free inner loop (it vectorises)."""
    n, m = x.shape[0], ys.shape[1]
    out = np.zeros((n, 3))
    for i in prange(n):
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        a0, a1, a2 = u0[i, 0], u0[i, 1], u0[i, 2]
        vx = vy = vz = 0.0
        for j in range(m):
            rx, ry, rz = ys[0, j] - x0, ys[1, j] - x1, ys[2, j] - x2
            r2 = rx * rx + ry * ry + rz * rz
            inv = 1.0 / math.sqrt(r2) if r2 > r2min else 0.0
            inv2 = inv * inv
            c = (-6.0 * ((us[0, j] - a0) * rx + (us[1, j] - a1) * ry + (us[2, j] - a2) * rz)
                 * (rx * ns[0, j] + ry * ns[1, j] + rz * ns[2, j]) * inv2 * inv2 * inv)
            vx += c * rx
            vy += c * ry
            vz += c * rz
        out[i, 0], out[i, 1], out[i, 2] = vx, vy, vz
    return out


def stresslet_sum(targets: ArrayLike, sources: ArrayLike, densities: ArrayLike, normals: ArrayLike,
                  subtract: ArrayLike, exclusion_radius: float = 0.0) -> Array:
    """Numba version of :func:`capsulekit.bem.kernels.stresslet_sum`: -> (n, 3)."""
    def major(a: ArrayLike) -> Array:
        return np.ascontiguousarray(np.atleast_2d(_f64(a)).T)

    return _stresslet_sum(np.atleast_2d(_f64(targets)), major(sources), major(densities), major(normals),
                          np.atleast_2d(_f64(subtract)), float(exclusion_radius) ** 2)


# ---------------------------------------------------------------------------------- assembly
@njit(parallel=True, cache=True, fastmath=_FAST)
def _far_matrix(x, y, ptr, idx, val, n_nodes, r2min):
    n, S = x.shape[0], y.shape[0]
    out = np.zeros((n, 3, n_nodes, 3))
    for i in prange(n):
        for s in range(S):
            rx, ry, rz = x[i, 0] - y[s, 0], x[i, 1] - y[s, 1], x[i, 2] - y[s, 2]
            if rx * rx + ry * ry + rz * rz <= r2min:
                continue
            gxx, gyy, gzz, gxy, gxz, gyz = _g6(rx, ry, rz)
            for p in range(ptr[s], ptr[s + 1]):
                j, w = idx[p], val[p]
                out[i, 0, j, 0] += w * gxx
                out[i, 1, j, 1] += w * gyy
                out[i, 2, j, 2] += w * gzz
                out[i, 0, j, 1] += w * gxy
                out[i, 1, j, 0] += w * gxy
                out[i, 0, j, 2] += w * gxz
                out[i, 2, j, 0] += w * gxz
                out[i, 1, j, 2] += w * gyz
                out[i, 2, j, 1] += w * gyz
    return out


def far_matrix(
    targets: Array, points: Array, weights: tuple[NDArray, NDArray, NDArray], n_nodes: int,
    exclusion_radius: float,
) -> Array:  # fmt: skip
    """``Σ_s G(x_i − y_s) B_sj`` into column node ``j``, shape ``(n, 3, N, 3)``, no prefactor.

    ``points`` ``(S, 3)``: the nodes of the surface rule; ``weights``: the sparse ``(S, N)`` map
    ``B`` from nodal densities to point forces, as CSR ``(ptr, indices, data)``. Points within
    ``exclusion_radius`` of a target are left out.
    """
    ptr, idx = (np.ascontiguousarray(a, dtype=np.int64) for a in weights[:2])
    val = _f64(weights[2])
    return _far_matrix(_f64(targets), _f64(points), ptr, idx, val, int(n_nodes), float(exclusion_radius) ** 2)


@njit(parallel=True, cache=True, fastmath=_FAST)
def _pair_moments(x, v, rp, rw):
    stride = 0 if rp.shape[0] == 1 else 1  # one rule for all pairs, or one per pair
    M = np.empty((x.shape[0], 3, 3, 3))
    zero = _zero18()
    for p in prange(x.shape[0]):
        V = _pair_vertices(v, p)
        r = np.int64(p) * stride
        _store(M, p, _rule_pair(_target(x, p), V, rp[r, 0], rp[r, 1], rw[r]), _two_area(V), zero)
    return M


def pair_moments(targets: Array, vertices: Array, rule_points: Array, rule_weights: Array) -> Array:
    """``M[p, k] = ∫_{T_p} G(x_p − y) φ_k(y) dS_y`` by a given rule, shape ``(P, 3, 3, 3)``.

    ``rule_points`` ``(R, Q, 2)`` and ``rule_weights`` ``(R, Q)`` with ``R = 1`` (one rule for
    every pair) or ``R = P``.
    """
    rp = _f64(np.asarray(rule_points, dtype=np.float64).transpose(0, 2, 1))  # (R, 2, Q): ξ and η rows
    return _pair_moments(_f64(targets), _f64(vertices), rp, _f64(rule_weights))


@njit(parallel=True, cache=True, fastmath=_FAST)
def _polar_moments(x, v, us, ws, ut, wt):
    M = np.empty((x.shape[0], 3, 3, 3))
    zero = _zero18()
    for p in prange(x.shape[0]):
        V = _pair_vertices(v, p)
        _store(M, p, _polar_pair(_target(x, p), V, us, ws, ut, wt), _two_area(V), zero)
    return M


def polar_moments(targets: Array, vertices: Array, *, n_radial: int = 8, n_angular: int = 8) -> Array:
    """Pair moments by :func:`capsulekit.bem.quadrature.polar_sinh_rule`, fused, ``(P, 3, 3, 3)``."""
    us, ws = np.polynomial.legendre.leggauss(n_radial)
    ut, wt = np.polynomial.legendre.leggauss(n_angular)
    return _polar_moments(_f64(targets), _f64(vertices), us, ws, ut, wt)


# ------------------------------------------------------------------------- special pairs
@njit(parallel=True, cache=True)
def _classify(x, points, tri, rows, elements, node, h, centroids, mid_radius, near_distance, levels):
    P = rows.shape[0]
    kind = np.empty(P, dtype=np.int64)
    ratio = np.zeros(P)
    for p in prange(P):
        i, e = rows[p], elements[p]
        k = -1
        for j in range(3):
            if tri[e, j] == node[i]:
                k = j
        if k >= 0:
            kind[p] = k  # the target is vertex k: Duffy
            continue
        X = _target(x, i)
        dx, dy, dz = X[0] - centroids[e, 0], X[1] - centroids[e, 1], X[2] - centroids[e, 2]
        if not math.sqrt(dx * dx + dy * dy + dz * dz) < mid_radius * h[e]:
            kind[p] = -1  # not special
            continue
        r = _distance(X, _mesh_vertices(points, tri, e)) / h[e]
        ratio[p] = r
        kind[p] = POLAR
        for level in range(levels + 1):  # the Gauss rule on 4^level sub-triangles, if close enough
            if r * 2.0**level >= near_distance:
                kind[p] = GAUSS + level
                break
    return kind, ratio


def classify(
    targets: Array, points: Array, triangles: NDArray, rows: NDArray, elements: NDArray, node: NDArray,
    diameters: Array, centroids: Array, mid_radius: float, near_distance: float, levels: int,
) -> tuple[NDArray, Array]:  # fmt: skip
    """Rule of each candidate pair and its ``D/h_e`` (0 where not computed).

    ``kind``: ``k`` in 0–2 (the target is node ``node`` = vertex k: Duffy), :data:`POLAR`,
    ``GAUSS + l`` (the mid rule on ``4^l`` sub-triangles: the smallest ``l ≤ levels`` with
    ``2^l D/h ≥ near_distance``), −1 (not special: ``|x − c_e| ≥ mid_radius h_e``).
    """
    return _classify(_f64(targets), _f64(points), _i64(triangles), _i64(rows), _i64(elements), _i64(node),
                     _f64(diameters), _f64(centroids), float(mid_radius), float(near_distance),
                     int(levels))  # fmt: skip


@njit(parallel=True, cache=True, fastmath=_FAST)
def _corrections(x, points, tri, rows, elements, kind, n_rad, n_ang, duffy_p, duffy_w, gauss_p, gauss_w,
                 gauss_n, gl_x, gl_w, y, index, W, r2min, order):  # fmt: skip
    P = rows.shape[0]
    M = np.empty((P, 3, 3, 3))
    for it in prange(order.shape[0]):
        p = order[it]
        if p < 0:
            continue
        X = _target(x, rows[p])
        e = elements[p]
        V = _mesh_vertices(points, tri, e)
        k = kind[p]
        if k < 3:
            a = _rule_pair(X, V, duffy_p[k, 0], duffy_p[k, 1], duffy_w)
        elif k == POLAR:
            nr, na = n_rad[p], n_ang[p]
            a = _polar_pair(X, V, gl_x[nr, :nr], gl_w[nr, :nr], gl_x[na, :na], gl_w[na, :na])
        else:
            level = k - GAUSS
            q = gauss_n[level]
            a = _rule_pair(X, V, gauss_p[level, 0, :q], gauss_p[level, 1, :q], gauss_w[level, :q])
        _store(M, p, a, _two_area(V), _surface_pair(X, e, y, index, W, r2min))
    return M


def corrections(
    targets: Array, points: Array, triangles: NDArray, rows: NDArray, elements: NDArray, kind: NDArray,
    polar_points: tuple[NDArray, NDArray], rules: dict, surface: tuple[Array, NDArray, Array],
    exclusion_radius: float,
) -> Array:  # fmt: skip
    """Accurate moments minus the surface rule's, per special pair, shape ``(P, 3, 3, 3)``.

    ``kind`` as :func:`classify` gives it (no −1); ``polar_points`` ``(n_radial, n_angular)`` per
    pair (used where ``kind == POLAR``); ``rules``: ``"duffy"`` (points ``(3, Q, 2)`` with the
    singular vertex 0, 1, 2, weights ``(Q,)``) and ``"gauss"`` (a list of (points, weights), one
    per subdivision level); ``surface``: ``(points, index, weights)`` of the surface rule.
    """
    n_rad, n_ang = (_i64(a) for a in polar_points)
    polar = kind == POLAR
    n_max = int(max(n_rad[polar].max(initial=1), n_ang[polar].max(initial=1)))
    gl_x, gl_w = _legendre_table(n_max)
    gauss_p, gauss_w, gauss_n = _padded(rules["gauss"])
    order = _balanced_order(kind, elements)
    return _corrections(
        _f64(targets), _f64(points), _i64(triangles), _i64(rows), _i64(elements), _i64(kind), n_rad, n_ang,
        _f64(np.swapaxes(rules["duffy"][0], 1, 2)), _f64(rules["duffy"][1]), gauss_p, gauss_w, gauss_n,
        gl_x, gl_w, _f64(surface[0]), _i64(surface[1]), _f64(surface[2]), float(exclusion_radius) ** 2, order,
    )  # fmt: skip


def _padded(rules: list[tuple[Array, Array]]) -> tuple[Array, Array, NDArray]:
    """Rules of different sizes as zero-padded arrays: points ``(L, 2, Q)``, weights ``(L, Q)``, sizes."""
    sizes = np.array([len(w) for _, w in rules], dtype=np.int64)
    points, weights = np.zeros((len(rules), 2, sizes.max())), np.zeros((len(rules), sizes.max()))
    for level, (pts, w) in enumerate(rules):
        points[level, :, : len(w)], weights[level, : len(w)] = pts.T, w
    return points, weights, sizes


def _balanced_order(kind: NDArray, elements: NDArray) -> NDArray:
    """Pairs sorted by rule and element (locality), then dealt out (:func:`_deal`)."""
    return _deal(np.lexsort((elements, kind)))


def _deal(ranked: NDArray) -> NDArray:
    """The loop order that deals ``ranked`` out like cards: numba splits a ``prange`` into one
    contiguous block per thread, and block t gets items t, t + T, t + 2T, … of ``ranked`` (the same
    mix of costly and cheap items for every thread); −1 pads the loop to a multiple of T."""
    T = max(1, numba.get_num_threads())
    per = -(-len(ranked) // T)
    padded = np.full(per * T, -1, dtype=np.int64)
    padded[: len(ranked)] = ranked
    return np.ascontiguousarray(padded.reshape(per, T).T.ravel())


@functools.cache
def _legendre_table(n_max: int) -> tuple[Array, Array]:
    """Gauss–Legendre nodes and weights on [−1, 1]: row n holds the n-point rule (zero-padded)."""
    x, w = np.zeros((n_max + 1, n_max)), np.zeros((n_max + 1, n_max))
    for n in range(1, n_max + 1):
        x[n, :n], w[n, :n] = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


@njit(cache=True)
def _point_forces(index, W, tri, f, S):
    F = np.zeros((S, 3))
    for e in range(index.shape[0]):
        for q in range(index.shape[1]):
            s = index[e, q]
            for k in range(3):
                w, j = W[e, q, k], tri[e, k]
                F[s, 0] += w * f[j, 0]
                F[s, 1] += w * f[j, 1]
                F[s, 2] += w * f[j, 2]
    return F


def point_forces(index: NDArray, weights: Array, triangles: NDArray, density: Array, n_points: int) -> Array:
    """``F_s = Σ_{(e, q): index[e, q] = s} Σ_k W_eqk f_t(e,k)``, shape ``(S, 3)`` (serial)."""
    return _point_forces(_i64(index), _f64(weights), _i64(triangles), _f64(density), int(n_points))


@njit(cache=True)
def _apply_corrections(rows, nodes, M, f, n):
    u = np.zeros((n, 3))
    for p in range(rows.shape[0]):
        i = rows[p]
        for k in range(3):
            j = nodes[p, k]
            for a in range(3):
                u[i, a] += M[p, k, a, 0] * f[j, 0] + M[p, k, a, 1] * f[j, 1] + M[p, k, a, 2] * f[j, 2]
    return u


def apply_corrections(rows: NDArray, nodes: NDArray, moments: Array, density: Array, n_targets: int) -> Array:
    """``u_i = Σ_{p: rows[p] = i} Σ_k M[p, k]·f[nodes[p, k]]``, shape ``(n, 3)`` (serial)."""
    return _apply_corrections(_i64(rows), _i64(nodes), _f64(moments), _f64(density), int(n_targets))


# ------------------------------------------------------------------------ pair search
@njit(parallel=True, cache=True)
def _ball_hits(x, lo, cell, dims, start, items, centres, radii, counts, offsets, out_i, count_only, order):
    for it in prange(order.shape[0]):
        e = order[it]
        if e < 0:
            continue
        r = radii[e]
        r2 = r * r
        a0 = max(math.floor((centres[e, 0] - r - lo[0]) / cell), 0)
        a1 = min(math.floor((centres[e, 0] + r - lo[0]) / cell), dims[0] - 1)
        b0 = max(math.floor((centres[e, 1] - r - lo[1]) / cell), 0)
        b1 = min(math.floor((centres[e, 1] + r - lo[1]) / cell), dims[1] - 1)
        c0 = max(math.floor((centres[e, 2] - r - lo[2]) / cell), 0)
        c1 = min(math.floor((centres[e, 2] + r - lo[2]) / cell), dims[2] - 1)
        n = 0
        for a in range(a0, a1 + 1):
            for b in range(b0, b1 + 1):
                for c in range(c0, c1 + 1):
                    cid = (a * dims[1] + b) * dims[2] + c
                    for t in range(start[cid], start[cid + 1]):
                        i = items[t]
                        dx, dy, dz = x[i, 0] - centres[e, 0], x[i, 1] - centres[e, 1], x[i, 2] - centres[e, 2]
                        if dx * dx + dy * dy + dz * dz < r2:
                            if not count_only:
                                out_i[offsets[e] + n] = i
                            n += 1
        counts[e] = n


def ball_pairs(targets: Array, centres: Array, radii: Array) -> tuple[NDArray, NDArray]:
    """Every (target i, ball e) with ``|x_i − c_e| < r_e``: ``(rows, balls)``, sorted by ball.

    A uniform grid of cells over the targets (cell size: the smallest radius, or larger so that
    there are at most four cells per target), the targets sorted into it, and for each ball a scan
    of the cells it overlaps.
    """
    x, c, r = _f64(targets), _f64(centres), _f64(radii)
    if len(x) == 0 or len(c) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    lo, hi = x.min(axis=0), x.max(axis=0)
    extent = np.maximum(hi - lo, 1e-300)
    cell = max(float(r.min()), float(np.prod(extent) / (4.0 * len(x))) ** (1 / 3), float(extent.max()) / 256)
    dims = np.minimum(np.floor(extent / cell).astype(np.int64) + 1, 256)
    k = np.minimum(((x - lo) / cell).astype(np.int64), dims - 1)
    cid = (k[:, 0] * dims[1] + k[:, 1]) * dims[2] + k[:, 2]
    items = np.argsort(cid, kind="stable").astype(np.int64)
    start = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    np.cumsum(np.bincount(cid, minlength=int(np.prod(dims))), out=start[1:])
    counts = np.zeros(len(c), dtype=np.int64)
    empty = np.zeros(0, dtype=np.int64)
    order = _deal(np.arange(len(c), dtype=np.int64))  # neighbouring balls to different threads
    _ball_hits(x, lo, cell, dims, start, items, c, r, counts, counts, empty, True, order)
    offsets = np.zeros(len(c), dtype=np.int64)
    np.cumsum(counts[:-1], out=offsets[1:])
    rows = np.empty(int(counts.sum()), dtype=np.int64)
    _ball_hits(x, lo, cell, dims, start, items, c, r, counts, offsets, rows, False, order)
    return rows, np.repeat(np.arange(len(c), dtype=np.int64), counts)
