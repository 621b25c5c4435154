"""Benchmark of the three single-layer applies a time step makes, against an earlier version.

What a channel time step calls (capsulekit/flow.py), three times per Runge–Kutta step:

- ``self``: ``single_layer_apply(capsule, q)``, the capsule on itself;
- ``c->w``: ``single_layer_apply(capsule, q, wall.points)``, the capsule on the wall nodes;
- ``w->c``: ``single_layer_apply(wall, phi, capsule.points)``, the wall on the capsule nodes.

The capsule is an icosphere of 642 or 2562 nodes with the volume of a sphere of radius
a/ℓ = 1.05, squeezed to an equatorial radius of 0.98 ℓ (a lubrication film of 0.02 ℓ at the walls
of the unit square channel) and stretched along z; the wall is
``SquareChannel().boundary_mesh()`` (1642 nodes, element size 0.2 ℓ). Smooth densities.

The baseline is the ``capsulekit.bem`` package of an earlier commit (``--baseline``, default the
first version of the operators), read from git and imported under another name, so that both run
in this process on the same machine. Timings are warm (numba compiled and cached), the best and the
median of ``--repeat`` calls. Also printed: the sphere identity error (uniform density on the
unit icosphere: S f0 = 2 f0 / 3) of each version, and the relative difference of the new applies
from the baseline's (the baseline's quadrature error is about 1e−7).

Run from the repository root (about 1 minute; the first run also compiles the baseline):

    python benchmarks/bem_apply.py
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

import capsulekit as ck
from capsulekit.bem import operators

REPO = Path(__file__).resolve().parents[1]
FIRST_VERSION = "feb1d55"  # "Stokes single-layer operators (numpy reference + numba), ..."


def load_baseline(ref: str):
    """``capsulekit.bem.operators`` of commit ``ref``, imported as ``capsulekit_bem_<sha>``.

    Every module of that commit's ``capsulekit/bem`` is copied, whatever the package's layout then.
    """
    sha = subprocess.run(
        ["git", "rev-parse", "--short", ref], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.strip()
    files = subprocess.run(
        ["git", "ls-tree", "--name-only", sha, "capsulekit/bem/"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    name = f"capsulekit_bem_{sha}"
    root = Path(os.environ.get("CAPSULEKIT_CACHE", Path.home() / ".cache" / "capsulekit")) / "bench"
    package = root / name
    package.mkdir(parents=True, exist_ok=True)
    for file in (Path(f).name for f in files if f.endswith(".py")):
        source = subprocess.run(
            ["git", "show", f"{sha}:capsulekit/bem/{file}"],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        source = source.replace("from capsulekit.bem import", f"from {name} import")
        source = source.replace("from capsulekit.bem.", f"from {name}.")
        path = package / file
        if not path.exists() or path.read_text() != source:  # unchanged files keep numba's cache
            path.write_text(source)
    sys.path.insert(0, str(root))
    return sha, importlib.import_module(f"{name}.operators")


def squeezed_capsule(level: int, radius: float = 1.05, gap: float = 0.02) -> ck.SurfaceMesh:
    mesh = ck.icosphere(level)
    p = mesh.points.copy()
    p[:, :2] *= 1.0 - gap
    p[:, 2] *= radius**3 / (1.0 - gap) ** 2  # the volume of the sphere of that radius
    return mesh.with_points(p)


def density(x: np.ndarray) -> np.ndarray:
    return np.c_[1 + x[:, 0] * x[:, 1], np.cos(x[:, 2]), x[:, 0] ** 2 - 0.5 * x[:, 2]]


def timed(call, repeat: int) -> tuple[float, float, np.ndarray]:
    result = call()  # warm
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times)), result


def sphere_error(apply, level: int) -> float:
    mesh = ck.icosphere(level)
    u = apply(mesh, np.tile([0.0, 0.0, 1.0], (mesh.n_points, 1)))
    return float(np.abs(u - [0.0, 0.0, 2.0 / 3.0]).max() / (2.0 / 3.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=FIRST_VERSION, help="git ref of the baseline bem package")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--levels", type=int, nargs="+", default=[3, 4])
    args = parser.parse_args()

    sha, old = load_baseline(args.baseline)
    print(f"{platform.machine()}, {os.cpu_count()} CPUs, numba {numba.__version__} ({numba.get_num_threads()} "
          f"threads), numpy {np.__version__}, python {platform.python_version()}")  # fmt: skip
    print(f"baseline: capsulekit.bem at {sha}; new: the working tree, {operators.SingleLayerQuadrature()}")
    wall = ck.SquareChannel().boundary_mesh()
    phi = density(wall.points) * np.exp(-(wall.points[:, 2:3] ** 2))
    print(f"wall: {wall.n_points} nodes, {wall.n_triangles} triangles; capsule a/ℓ = 1.05 at a 0.02 ℓ gap")
    print()
    header = f"{'apply':<6} {'nodes':>6} {'baseline best':>14} {'new best':>9} {'new median':>11} {'speed-up':>9} {'new − baseline':>15}"
    print(header)
    print("-" * len(header))
    for level in args.levels:
        capsule = squeezed_capsule(level)
        q = density(capsule.points)
        cases = {
            "self": (capsule, q, None),
            "c->w": (capsule, q, wall.points),
            "w->c": (wall, phi, capsule.points),
        }
        for name, (source, f, x) in cases.items():
            t_old, _, ref = timed(lambda s=source, f=f, x=x: old.single_layer_apply(s, f, x), args.repeat)
            t_new, t_med, new = timed(
                lambda s=source, f=f, x=x: operators.single_layer_apply(s, f, x), args.repeat
            )
            diff = np.abs(new - ref).max() / np.abs(ref).max()
            print(f"{name:<6} {capsule.n_points:>6} {t_old * 1e3:>11.1f} ms {t_new * 1e3:>6.1f} ms "
                  f"{t_med * 1e3:>8.1f} ms {t_old / t_new:>8.1f}x {diff:>15.1e}")  # fmt: skip
    print()
    print("sphere identity error, uniform density on the unit icosphere (relative to 2/3):")
    for level in args.levels:
        e_old = sphere_error(old.single_layer_apply, level)
        e_new = sphere_error(operators.single_layer_apply, level)
        print(f"  {ck.icosphere(level).n_points:>5} nodes: baseline {e_old:.4e}, new {e_new:.4e}")


if __name__ == "__main__":
    main()
