"""Where one velocity evaluation spends its time, at the default resolution (charts issue, step 1).

One evaluation of :class:`capsulekit.flow.CapsuleFlow` at a steady-like shape is split into its
parts, each timed as the median of ``--repeat`` calls in the same process:

- ``membrane load``: fem elastic load (and bending when set), :meth:`CapsuleFlow.load`;
- ``self apply``: the capsule single layer on its own nodes, S_C[q](x_C) (mirror-reduced: on one node
  of each of the capsule's mirror orbits, a quarter);
- ``capsule→wall``: S_C[q] on the wall nodes (the right-hand side of the wall equation; with the
  mirror-reduced wall, on a quarter of them);
- ``wall solve``: the two triangular solves with the cached LU, :meth:`WallSolver.density`;
- ``wall→capsule``: S_B[φ] on the capsule nodes (mirror-reduced: a quarter of them);
- ``frame``: volume correction and the centroid velocity.

Both walls are profiled in one process, the full one (the baseline) and the one reduced to the
channel's mirror symmetries (:mod:`capsulekit.bem.mirror`), with their ratio and the largest difference
of their velocities. How long: the first run factors the default wall (5602 nodes, 16 806 unknowns, 2.3 GB, 2–3 minutes,
then cached under ``$CAPSULEKIT_CACHE``); the timing itself takes under a minute.

    python benchmarks/evaluation_profile.py                    # 2562 nodes, uniform 0.1ℓ wall
    python benchmarks/evaluation_profile.py --nodes 642 --json profile.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable

import numpy as np

import capsulekit as ck
from capsulekit.bem.operators import single_layer_apply
from capsulekit.simulation import Simulation


def median_time(call: Callable[[], object], repeat: int) -> float:
    """Median wall-clock seconds of ``repeat`` calls (after one warm-up call)."""
    call()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def profile(sim: Simulation, repeat: int = 5) -> dict:
    """Seconds per part of one velocity evaluation of ``sim`` at its initial shape (module docstring),
    and how far its velocity is from ``reference`` (another evaluation of the same shape)."""
    t0 = time.perf_counter()
    flow = sim.capsule_flow()
    setup = time.perf_counter() - t0
    wall = flow.wall
    assert wall is not None
    mesh = sim.initial_mesh()
    x = mesh.points
    q = flow.load(x)
    rhs = single_layer_apply(mesh, q, wall.targets)
    phi = wall.density(rhs)
    u = flow.lab_velocity(x)
    on = x[flow.symmetry.representatives] if flow.mirrored and flow.symmetry is not None else None
    parts = {
        "membrane load": lambda: flow.load(x),
        "self apply": lambda: single_layer_apply(mesh, q, on),
        "capsule→wall": lambda: single_layer_apply(mesh, q, wall.targets),
        "wall solve": lambda: wall.density(rhs),
        "wall→capsule": lambda: single_layer_apply(wall.mesh, phi, x if on is None else on),
        "frame": lambda: flow.to_frame(mesh, u),
    }
    seconds = {name: median_time(call, repeat) for name, call in parts.items()}
    total = median_time(lambda: flow(x), repeat)
    return {"nodes": sim.nodes, "wall_nodes": wall.mesh.n_points, "wall_unknowns": int(wall.lu.shape[0]),
            "mirror": wall.symmetry is not None, "velocity": flow(x).tolist(),
            "lu_bytes": int(wall.lu.nbytes), "setup_s": setup, "parts_s": seconds, "evaluation_s": total,
            "sum_of_parts_s": float(sum(seconds.values())), "machine": platform.processor() or platform.machine(),
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=2562)
    parser.add_argument("--size-ratio", type=float, default=1.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--wall-element-size", type=float, default=None)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    results = {}
    for mirror in (False, True):  # the full wall (the baseline) and the mirror-reduced one, same process
        sim = Simulation(law=ck.get_law("nh"), flow=ck.SquareChannel(), size_ratio=args.size_ratio,
                         capillary_number=0.05, nodes=args.nodes, wall_element_size=args.wall_element_size,
                         mirror_wall=mirror)
        result = results["mirror" if mirror else "full"] = profile(sim, args.repeat)
        print(f"{'mirror-reduced' if mirror else 'full'} wall: {result['wall_unknowns']} unknowns, LU "
              f"{result['lu_bytes'] / 1e9:.2f} GB, setup {result['setup_s']:.1f} s")
        for name, s in result["parts_s"].items():
            print(f"{name:>14}: {s:8.4f} s  ({100 * s / result['evaluation_s']:5.1f} %)")
        print(f"{'evaluation':>14}: {result['evaluation_s']:8.4f} s  (sum of parts {result['sum_of_parts_s']:.4f} s)")
    full, mirror = (np.array(results[k].pop("velocity")) for k in ("full", "mirror"))
    print(f"evaluation full / mirror: {results['full']['evaluation_s'] / results['mirror']['evaluation_s']:.2f}; "
          f"velocities differ by {np.abs(full - mirror).max() / np.abs(full).max():.2e} of the largest")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=2)


if __name__ == "__main__":
    main()
