"""The channel-wall solve of the disturbance formulation (physics.md §3, paper eqs. 5 and 8).

With the capsule load q on C, the disturbance velocity is

    u_d(x) = (1/μ) ( −S_C[q](x) + S_B[φ](x) ),    S_X[f](x) = (1/8π) ∫_X G(x, y)·f(y) dS_y,

and the single-layer density φ on the closed channel boundary B (wall W and end sections S1, S2) is
chosen so that u_d = 0 on B:

    S_B[φ](x) = S_C[q](x),    x ∈ B.

The single layer on a closed surface has the normal as null vector (S_B[n] = 0 inside B and on it),
so the collocation matrix is singular up to discretisation error. It is deflated by a rank-one term,

    (S_BB + ν n̂ n̂ᵀ W) φ = r,

with n̂ the nodal normals and W the nodal areas: this fixes the normal flux ∫_B φ·n dS to
ν⁻¹ (n̂ᵀ r) ≈ 0 and leaves the velocity inside B unchanged (the tests check the independence of ν).
The matrix depends on B only, which never moves in the capsule frame: it is assembled and
LU-factored once, and the factorisation cached on disk keyed by a hash of the mesh and of the
quadrature settings. A cache file that does not match (stale key, wrong shape, corrupt bytes) is
detected by its stored checksum and rebuilt, never used.
"""

from __future__ import annotations

import hashlib
import logging
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from capsulekit.bem.mirror import MirrorSymmetry, mirror_symmetry
from capsulekit.bem.operators import SingleLayerQuadrature, single_layer_matrix
from capsulekit.geometry.mesh import Array, SurfaceMesh

log = logging.getLogger(__name__)

_FORMAT_VERSION = "wall-lu-2"


def default_cache_dir() -> Path:
    """``$CAPSULEKIT_CACHE`` if set, else ``~/.cache/capsulekit``."""
    return Path(os.environ.get("CAPSULEKIT_CACHE", Path.home() / ".cache" / "capsulekit"))


def mesh_key(mesh: SurfaceMesh, *extra: object) -> str:
    """SHA-256 of the mesh arrays and of ``extra`` settings (hex)."""
    h = hashlib.sha256(_FORMAT_VERSION.encode())
    h.update(np.ascontiguousarray(mesh.points).tobytes())
    h.update(np.ascontiguousarray(mesh.triangles).tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()


def _checksum(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class WallSolver:
    """LU factorisation of the deflated wall single-layer matrix, for one channel boundary mesh.

    Build it with :func:`wall_solver`. ``density(r)`` returns φ with S_B[φ] = r on B, r given at
    :attr:`targets`: every node of B, or with ``symmetry`` (:mod:`capsulekit.bem.mirror`) only one node
    of each mirror orbit, for a right-hand side with the channel's two mirror symmetries.
    """

    mesh: SurfaceMesh
    deflation: float
    lu: np.ndarray = field(repr=False)
    piv: np.ndarray = field(repr=False)
    symmetry: MirrorSymmetry | None = field(default=None, repr=False)

    @property
    def targets(self) -> Array:
        """The points where :meth:`density` needs the velocity: the nodes of B, or their mirror
        representatives."""
        if self.symmetry is None:
            return self.mesh.points
        return self.mesh.points[self.symmetry.representatives]

    def density(self, velocity: Array) -> Array:
        """Single-layer density φ (n_B, 3) whose velocity S_B[φ] equals ``velocity`` on B, given at
        :attr:`targets` (``(len(targets), 3)``)."""
        r = np.asarray(velocity, dtype=float)
        if self.symmetry is None:
            return lu_solve((self.lu, self.piv), r.reshape(-1), check_finite=False).reshape(-1, 3)
        reduced = lu_solve((self.lu, self.piv), self.symmetry.restrict(r), check_finite=False)
        return self.symmetry.expand(reduced)


def _assemble(mesh: SurfaceMesh, deflation: float, quadrature: SingleLayerQuadrature,
              symmetry: MirrorSymmetry | None = None) -> tuple[np.ndarray, np.ndarray]:
    n = mesh.vertex_normals
    w = (mesh.vertex_normals * mesh.vertex_areas[:, None]).reshape(-1)
    if symmetry is None:
        A = single_layer_matrix(mesh, quadrature=quadrature)
        A += deflation * np.outer(n.reshape(-1), w)
    else:  # the rows of the representatives, their columns folded over each orbit (bem/mirror.py)
        reps = symmetry.representatives
        rows = single_layer_matrix(mesh, mesh.points[reps], quadrature=quadrature)
        rows += deflation * np.outer(n[reps].reshape(-1), w)
        A = symmetry.reduce_columns(rows)[symmetry.free.reshape(-1)]
    return lu_factor(A, overwrite_a=True, check_finite=False)


def _load(path: Path, key: str, size: int) -> tuple[np.ndarray, np.ndarray] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key:
                log.warning("wall cache %s belongs to another mesh or settings; rebuilding", path)
                return None
            lu, piv = data["lu"], data["piv"]
            if lu.shape != (size, size) or piv.shape != (size,) or str(data["checksum"]) != _checksum(lu, piv):
                log.warning("wall cache %s is corrupt; rebuilding", path)
                return None
            return lu, piv
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        log.warning("wall cache %s unreadable (%s); rebuilding", path, err)
        return None


def wall_solver(mesh: SurfaceMesh, *, deflation: float = 1.0,
                quadrature: SingleLayerQuadrature | None = None,
                cache_dir: Path | str | None = None, use_cache: bool = True, mirror: bool = False) -> WallSolver:
    """Assemble and LU-factor the wall matrix of a channel boundary, or load it from the disk cache.

    Parameters
    ----------
    mesh
        Closed channel boundary B (outward normals), e.g. ``channel.boundary_mesh()``.
    deflation
        ν, weight of the rank-one deflation of the normal null vector (any positive value gives
        the same velocities; 1 is well scaled for S ~ h/μ entries).
    quadrature
        Single-layer quadrature of the wall matrix (part of the cache key); None: the defaults.
    cache_dir
        Folder of the factorisation cache (default :func:`default_cache_dir`).
    use_cache
        False to neither read nor write the cache.
    mirror
        Factor the wall equation reduced to the channel's two mirror symmetries
        (:mod:`capsulekit.bem.mirror`): for right-hand sides with those symmetries only, a sixteenth of
        the storage and of each solve. A mesh without them raises ``ValueError``.

    Notes
    -----
    Cost: assembly O(n_B²) kernel evaluations, LU (3 n_B)³/3 flops, storage (3 n_B)² doubles
    (2000 nodes: 290 MB). The cache file is written atomically (temporary name, then rename).
    """
    symmetry = mirror_symmetry(mesh) if mirror else None
    if mirror and symmetry is None:
        raise ValueError("the wall mesh is not symmetric under x -> -x and y -> -y: no mirror reduction")
    size = 3 * mesh.n_points if symmetry is None else symmetry.size
    quadrature = quadrature or SingleLayerQuadrature()
    key = mesh_key(mesh, deflation, quadrature, *(("mirror",) if mirror else ()))  # the full wall's key as before
    path = Path(cache_dir or default_cache_dir()) / f"wall-{key[:24]}.npz"
    if use_cache and path.exists():
        loaded = _load(path, key, size)
        if loaded is not None:
            log.info("wall factorisation loaded from %s", path)
            return WallSolver(mesh, deflation, *loaded, symmetry=symmetry)
    log.info("assembling and factoring the wall matrix (%d unknowns%s, %.2f GB; %s%s)", size,
             ", reduced to the channel's mirror symmetries" if symmetry is not None else "", 8 * size**2 / 1e9,
             "seconds to a minute" if symmetry is not None else "minutes for thousands of nodes",
             f", then cached in {path.parent}" if use_cache else "")
    lu, piv = _assemble(mesh, deflation, quadrature, symmetry)
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
        np.savez(tmp, key=key, lu=lu, piv=piv, checksum=_checksum(lu, piv))
        tmp.replace(path)
    return WallSolver(mesh, deflation, lu, piv, symmetry)
