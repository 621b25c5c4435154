"""Numba backend of the Stokes kernels and of the single-layer assembly loops.

Every public function here has the signature of its NumPy reference (``capsulekit.bem.kernels``
for the kernels, the ``_numpy_*`` functions of ``capsulekit.bem.operators`` for the assembly
loops) and is tested against it. The wrappers only normalise the arrays; the jitted loops run in
parallel over targets (or pairs), which own their rows of the output, so there are no races.
Compiled code is cached on disk (``cache=True``). Conventions as in ``kernels``: ``G = 0`` for
coincident points, no ``1/8πμ`` factor (Pozrikidis 1992, eq. 2.2.8; physics.md §3).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

_BETA_MIN = 1e-12  # as in quadrature.polar_sinh_rule


def _f64(a: ArrayLike) -> Array:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


@njit(cache=True, inline="always")
def _g6(rx, ry, rz):
    """The six independent components (xx, yy, zz, xy, xz, yz) of G(r); zeros at r = 0."""
    r2 = rx * rx + ry * ry + rz * rz
    if r2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / math.sqrt(r2)
    inv3 = inv * inv * inv
    return (inv + rx * rx * inv3, inv + ry * ry * inv3, inv + rz * rz * inv3,
            rx * ry * inv3, rx * rz * inv3, ry * rz * inv3)  # fmt: skip


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _add_moment(M, p, w, h0, h1, h2, gxx, gyy, gzz, gxy, gxz, gyz):
    """M[p, k] += w h_k G for the three hats."""
    for k in range(3):
        c = w * (h0 if k == 0 else (h1 if k == 1 else h2))
        M[p, k, 0, 0] += c * gxx
        M[p, k, 1, 1] += c * gyy
        M[p, k, 2, 2] += c * gzz
        M[p, k, 0, 1] += c * gxy
        M[p, k, 1, 0] += c * gxy
        M[p, k, 0, 2] += c * gxz
        M[p, k, 2, 0] += c * gxz
        M[p, k, 1, 2] += c * gyz
        M[p, k, 2, 1] += c * gyz


# ----------------------------------------------------------------------------------- kernels
@njit(parallel=True, cache=True)
def _stokeslet(x, y):
    out = np.zeros((x.shape[0], y.shape[0], 3, 3))
    for i in prange(x.shape[0]):
        for j in range(y.shape[0]):
            gxx, gyy, gzz, gxy, gxz, gyz = _g6(x[i, 0] - y[j, 0], x[i, 1] - y[j, 1], x[i, 2] - y[j, 2])
            out[i, j, 0, 0], out[i, j, 1, 1], out[i, j, 2, 2] = gxx, gyy, gzz
            out[i, j, 0, 1] = out[i, j, 1, 0] = gxy
            out[i, j, 0, 2] = out[i, j, 2, 0] = gxz
            out[i, j, 1, 2] = out[i, j, 2, 1] = gyz
    return out


@njit(parallel=True, cache=True)
def _stokeslet_sum(x, y, f):
    out = np.zeros((x.shape[0], 3))
    for i in prange(x.shape[0]):
        ux = uy = uz = 0.0
        for j in range(y.shape[0]):
            rx, ry, rz = x[i, 0] - y[j, 0], x[i, 1] - y[j, 1], x[i, 2] - y[j, 2]
            r2 = rx * rx + ry * ry + rz * rz
            if r2 == 0.0:
                continue
            inv = 1.0 / math.sqrt(r2)
            c = (rx * f[j, 0] + ry * f[j, 1] + rz * f[j, 2]) * inv * inv * inv
            ux += inv * f[j, 0] + c * rx
            uy += inv * f[j, 1] + c * ry
            uz += inv * f[j, 2] + c * rz
        out[i, 0], out[i, 1], out[i, 2] = ux, uy, uz
    return out


def stokeslet(x: ArrayLike, y: ArrayLike) -> Array:
    """Numba version of :func:`capsulekit.bem.kernels.stokeslet`: (n, 3), (m, 3) -> (n, m, 3, 3)."""
    return _stokeslet(np.atleast_2d(_f64(x)), np.atleast_2d(_f64(y)))


def stokeslet_sum(targets: ArrayLike, sources: ArrayLike, forces: ArrayLike) -> Array:
    """Numba version of :func:`capsulekit.bem.kernels.stokeslet_sum`: -> (n, 3)."""
    return _stokeslet_sum(
        np.atleast_2d(_f64(targets)), np.atleast_2d(_f64(sources)), np.atleast_2d(_f64(forces))
    )


# ---------------------------------------------------------------------------------- assembly
@njit(parallel=True, cache=True)
def _far_matrix(x, yq, wq, triangles, n_nodes, ptr, idx):
    n, m, nq = x.shape[0], yq.shape[0], yq.shape[1]
    out = np.zeros((n, 3, n_nodes, 3))
    for i in prange(n):
        acc = np.empty((3, 6))
        skip = ptr[i]
        for e in range(m):
            if skip < ptr[i + 1] and idx[skip] == e:  # a special pair, integrated elsewhere
                skip += 1
                continue
            acc[:, :] = 0.0
            for q in range(nq):
                g = _g6(x[i, 0] - yq[e, q, 0], x[i, 1] - yq[e, q, 1], x[i, 2] - yq[e, q, 2])
                for k in range(3):
                    w = wq[e, q, k]
                    for c in range(6):
                        acc[k, c] += w * g[c]
            for k in range(3):
                j = triangles[e, k]
                out[i, 0, j, 0] += acc[k, 0]
                out[i, 1, j, 1] += acc[k, 1]
                out[i, 2, j, 2] += acc[k, 2]
                out[i, 0, j, 1] += acc[k, 3]
                out[i, 1, j, 0] += acc[k, 3]
                out[i, 0, j, 2] += acc[k, 4]
                out[i, 2, j, 0] += acc[k, 4]
                out[i, 1, j, 2] += acc[k, 5]
                out[i, 2, j, 1] += acc[k, 5]
    return out


def far_matrix(
    targets: Array,
    quad_points: Array,
    quad_weights: Array,
    triangles: NDArray,
    n_nodes: int,
    excluded: tuple[NDArray, NDArray],
) -> Array:
    """Regular-rule single-layer matrix without prefactor, shape ``(n, 3, N, 3)``.

    ``quad_points`` ``(m, q, 3)`` and ``quad_weights`` ``(m, q, 3)`` (``2A w_q φ_k``) per element;
    the (target, element) pairs in ``excluded`` (CSR ``ptr, idx``, sorted per target) are skipped.
    """
    tri = np.ascontiguousarray(triangles, dtype=np.int64)
    ptr, idx = (np.ascontiguousarray(a, dtype=np.int64) for a in excluded)
    return _far_matrix(_f64(targets), _f64(quad_points), _f64(quad_weights), tri, int(n_nodes), ptr, idx)


@njit(parallel=True, cache=True)
def _far_apply(x, yq, fq, ptr, idx):
    n, m, nq = x.shape[0], yq.shape[0], yq.shape[1]
    out = np.zeros((n, 3))
    for i in prange(n):
        ux = uy = uz = 0.0
        skip = ptr[i]
        for e in range(m):
            if skip < ptr[i + 1] and idx[skip] == e:
                skip += 1
                continue
            for q in range(nq):
                gxx, gyy, gzz, gxy, gxz, gyz = _g6(
                    x[i, 0] - yq[e, q, 0], x[i, 1] - yq[e, q, 1], x[i, 2] - yq[e, q, 2]
                )
                fx, fy, fz = fq[e, q, 0], fq[e, q, 1], fq[e, q, 2]
                ux += gxx * fx + gxy * fy + gxz * fz
                uy += gxy * fx + gyy * fy + gyz * fz
                uz += gxz * fx + gyz * fy + gzz * fz
        out[i, 0], out[i, 1], out[i, 2] = ux, uy, uz
    return out


def far_apply(
    targets: Array, quad_points: Array, quad_forces: Array, excluded: tuple[NDArray, NDArray]
) -> Array:
    """``Σ_e Σ_q G(x_i − y_eq)·F_eq`` over the pairs not in ``excluded``, shape ``(n, 3)``."""
    ptr, idx = (np.ascontiguousarray(a, dtype=np.int64) for a in excluded)
    return _far_apply(_f64(targets), _f64(quad_points), _f64(quad_forces), ptr, idx)


@njit(parallel=True, cache=True)
def _pair_moments(x, v, rp, rw):
    P, Q = x.shape[0], rp.shape[1]
    stride = 0 if rp.shape[0] == 1 else 1  # one rule for all pairs, or one per pair
    M = np.zeros((P, 3, 3, 3))
    for p in prange(P):
        r = np.int64(p) * stride
        e1x, e1y, e1z = v[p, 1, 0] - v[p, 0, 0], v[p, 1, 1] - v[p, 0, 1], v[p, 1, 2] - v[p, 0, 2]
        e2x, e2y, e2z = v[p, 2, 0] - v[p, 0, 0], v[p, 2, 1] - v[p, 0, 1], v[p, 2, 2] - v[p, 0, 2]
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        two_area = math.sqrt(nx * nx + ny * ny + nz * nz)
        for q in range(Q):
            xi, eta = rp[r, q, 0], rp[r, q, 1]
            yx = v[p, 0, 0] + xi * e1x + eta * e2x
            yy = v[p, 0, 1] + xi * e1y + eta * e2y
            yz = v[p, 0, 2] + xi * e1z + eta * e2z
            gxx, gyy, gzz, gxy, gxz, gyz = _g6(x[p, 0] - yx, x[p, 1] - yy, x[p, 2] - yz)
            _add_moment(M, p, two_area * rw[r, q], 1.0 - xi - eta, xi, eta, gxx, gyy, gzz, gxy, gxz, gyz)
    return M


def pair_moments(targets: Array, vertices: Array, rule_points: Array, rule_weights: Array) -> Array:
    """``M[p, k] = ∫_{T_p} G(x_p − y) φ_k(y) dS_y`` by a given rule, shape ``(P, 3, 3, 3)``.

    ``rule_points`` ``(R, Q, 2)`` and ``rule_weights`` ``(R, Q)`` with ``R = 1`` (one rule for
    every pair) or ``R = P``.
    """
    return _pair_moments(_f64(targets), _f64(vertices), _f64(rule_points), _f64(rule_weights))


@njit(parallel=True, cache=True)
def _polar_moments(x, v, us, ws, ut, wt):
    P = x.shape[0]
    M = np.zeros((P, 3, 3, 3))
    for p in prange(P):
        e1 = v[p, 1] - v[p, 0]
        e2 = v[p, 2] - v[p, 0]
        nvec = np.cross(e1, e2)
        two_area = math.sqrt(_dot(nvec, nvec))
        nrm = nvec / two_area
        pp = x[p] - _dot(x[p] - v[p, 0], nrm) * nrm
        rp = pp - v[p, 0]
        lam = np.empty(3)
        lam[1] = _dot(np.cross(rp, e2), nvec) / (two_area * two_area)
        lam[2] = _dot(np.cross(e1, rp), nvec) / (two_area * two_area)
        lam[0] = 1.0 - lam[1] - lam[2]
        lq = lam.copy()
        if lam.min() < 0.0:  # nearest point on the boundary
            best = np.inf
            for k in range(3):
                a = v[p, k]
                ab = v[p, (k + 1) % 3] - a
                t = min(max(_dot(pp - a, ab) / _dot(ab, ab), 0.0), 1.0)
                dv = pp - a - t * ab
                dist = math.sqrt(_dot(dv, dv))
                if dist < best:
                    best = dist
                    lq[:] = 0.0
                    lq[k] = 1.0 - t
                    lq[(k + 1) % 3] = t
        q = lq[0] * v[p, 0] + lq[1] * v[p, 1] + lq[2] * v[p, 2]
        dq = x[p] - q
        D = math.sqrt(_dot(dq, dq))
        for k in range(3):
            sub = lq[(k + 2) % 3]
            if sub <= 0.0:
                continue
            a = v[p, k]
            ab = v[p, (k + 1) % 3] - a
            L = math.sqrt(_dot(ab, ab))
            h_e = sub * two_area / L
            t0 = _dot(q - a, ab) / (L * L)
            tau = t0 if 0.0 < t0 < 1.0 else 0.5
            for piece in range(2):
                ta = 0.0 if piece == 0 else tau
                tb = tau if piece == 0 else 1.0
                span = tb - ta
                tf = (t0 - ta) / span
                eps = max(math.sqrt(h_e * h_e + D * D) / (span * L), 1e-15)
                lo, hi = math.asinh(-tf / eps), math.asinh((1.0 - tf) / eps)
                for j in range(ut.shape[0]):
                    xi = lo + (hi - lo) * (ut[j] + 1.0) / 2.0
                    t = ta + span * (tf + eps * math.sinh(xi))
                    dt = span * eps * math.cosh(xi) * (hi - lo) / 2.0 * wt[j]
                    wx, wy, wz = a[0] - q[0] + t * ab[0], a[1] - q[1] + t * ab[1], a[2] - q[2] + t * ab[2]
                    beta = D / max(math.sqrt(wx * wx + wy * wy + wz * wz), 1e-300)
                    zmax = math.asinh(1.0 / beta) if beta > _BETA_MIN else 0.0
                    for i in range(us.shape[0]):
                        if beta > _BETA_MIN:
                            zeta = zmax * (us[i] + 1.0) / 2.0
                            s = beta * math.sinh(zeta)
                            ds = beta * math.cosh(zeta) * zmax / 2.0 * ws[i]
                        else:
                            s = (us[i] + 1.0) / 2.0
                            ds = ws[i] / 2.0
                        # reference coordinates of y = (1 − s) q + s [(1 − t) x_k + t x_k+1]
                        l1 = (1.0 - s) * lq[1] + s * ((1.0 - t) * (k == 1) + t * (k == 0))
                        l2 = (1.0 - s) * lq[2] + s * ((1.0 - t) * (k == 2) + t * (k == 1))
                        yx = v[p, 0, 0] + l1 * e1[0] + l2 * e2[0]
                        yy = v[p, 0, 1] + l1 * e1[1] + l2 * e2[1]
                        yz = v[p, 0, 2] + l1 * e1[2] + l2 * e2[2]
                        gxx, gyy, gzz, gxy, gxz, gyz = _g6(x[p, 0] - yx, x[p, 1] - yy, x[p, 2] - yz)
                        w = two_area * sub * dt * s * ds
                        _add_moment(M, p, w, 1.0 - l1 - l2, l1, l2, gxx, gyy, gzz, gxy, gxz, gyz)
    return M


def polar_moments(targets: Array, vertices: Array, *, n_radial: int = 8, n_angular: int = 8) -> Array:
    """Pair moments by :func:`capsulekit.bem.quadrature.polar_sinh_rule`, fused, ``(P, 3, 3, 3)``."""
    us, ws = np.polynomial.legendre.leggauss(n_radial)
    ut, wt = np.polynomial.legendre.leggauss(n_angular)
    return _polar_moments(_f64(targets), _f64(vertices), us, ws, ut, wt)
